"""Figures of the paper reproduction (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt

from ppf_tma.core.scenario import Scenario


def plot_scenario(scenario: Scenario, path: str | Path) -> Path:
    """Top-down view of the scenario (paper Fig. 2a): ownship and target tracks, in km.

    :param scenario: the scenario.
    :param path: PNG file to write.
    :returns: the path written.
    """
    times = np.linspace(scenario.scan_times[0], scenario.scan_times[-1], 400)
    own = scenario.ownship.state(times) / 1000.0
    tgt = scenario.target.state(times) / 1000.0
    scans_own = scenario.ownship.state(scenario.scan_times) / 1000.0
    scans_tgt = scenario.target.state(scenario.scan_times) / 1000.0
    fig, ax = plt.subplots(figsize=(6, 5))
    for k in range(0, scenario.scans, 6):
        ax.plot(
            [scans_own[k, 0], scans_tgt[k, 0]],
            [scans_own[k, 2], scans_tgt[k, 2]],
            color="0.85",
            lw=0.6,
            zorder=0,
        )
    ax.plot(own[:, 0], own[:, 2], "b-", label="ownship")
    ax.plot(tgt[:, 0], tgt[:, 2], "r-", label="target")
    ax.plot(own[0, 0], own[0, 2], "bo")
    ax.plot(tgt[0, 0], tgt[0, 2], "ro")
    ax.set_xlabel("east (km)")
    ax.set_ylabel("north (km)")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    ax.set_title(
        f"Scenario '{scenario.name}': {scenario.scans} bearings every "
        f"{scenario.scan_interval_s:g} s (grey: lines of sight)"
    )
    return _save(fig, path)


def plot_rms(
    times_s: npt.ArrayLike,
    curves: Mapping[str, Sequence[float]],
    crlb_m: Sequence[float] | None,
    path: str | Path,
    title: str = "RMS position error",
) -> Path:
    """RMS position error per scan of several filters against the CRLB (paper Fig. 2b).

    :param times_s: scan times.
    :param curves: label → RMS error per scan (metres).
    :param crlb_m: the bound per scan, or None.
    :param path: PNG file to write.
    :param title: figure title.
    :returns: the path written.
    """
    t_min = np.asarray(times_s, dtype=np.float64) / 60.0
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, values in curves.items():
        ax.semilogy(t_min, values, label=label)
    if crlb_m is not None:
        ax.semilogy(t_min, crlb_m, "k--", label="CRLB")
    ax.set_xlabel("time (min)")
    ax.set_ylabel("RMS position error (m)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best")
    ax.set_title(title)
    return _save(fig, path)


def _save(fig: plt.Figure, path: str | Path) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
