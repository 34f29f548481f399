"""Figures: the scenario, RMS against the CRLB, tracks against the truth (matplotlib, Agg)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt

from ppf_tma.core.scenario import Scenario
from ppf_tma.interface.track_summary import TrackRow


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


def plot_tracks(
    rows: Sequence[TrackRow],
    path: str | Path,
    title: str,
    ownship_xy: npt.ArrayLike | None = None,
    truth_xy: Mapping[str, npt.ArrayLike] | None = None,
    crlb: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
) -> Path:
    """Top-down view of the tracks and, with truth, the position error against time.

    One track per contact and filter; the top-down view marks each track's last estimate
    with its 2-sigma position ellipse (when the rows carry covariances).  The error panel
    draws the CRLB when given.

    :param rows: the estimates (with truth where known).
    :param path: PNG file to write.
    :param title: title of the top-down view.
    :param ownship_xy: ``(M, 2)`` ownship positions (east, north), m, or None.
    :param truth_xy: contact -> ``(K, 2)`` true positions, m (default: the rows' truth).
    :param crlb: ``(times since the first bearing, s; RMS position bound, m)``, or None.
    :returns: the path written.
    """
    has_truth = any(r.truth is not None for r in rows)
    fig, axes = plt.subplots(1, 2 if has_truth else 1, figsize=(12 if has_truth else 6, 5))
    ax = axes[0] if has_truth else axes
    if ownship_xy is not None:
        own = np.asarray(ownship_xy, dtype=np.float64) / 1e3
        ax.plot(own[:, 0], own[:, 1], "k-", label="ownship")
    tracks = list(dict.fromkeys((r.contact_id, r.filter) for r in rows))
    several = len({f for _, f in tracks}) > 1
    drawn_truth: set[str] = set()
    t0 = min((r.time_s for r in rows), default=0.0)
    for k, (cid, flt) in enumerate(tracks):
        color = f"C{k % 10}"
        name = f"{cid} {flt}" if several else cid
        mine = [r for r in rows if (r.contact_id, r.filter) == (cid, flt)]
        est = np.asarray([r.state for r in mine]) / 1e3
        ax.plot(est[:, 0], est[:, 2], ".--", color=color, ms=4, label=f"{name} estimate")
        _ellipse(ax, mine[-1], color)
        if cid not in drawn_truth:
            drawn_truth.add(cid)
            _truth_track(ax, cid, mine, truth_xy)
        if has_truth:
            err = [np.nan if r.error_m is None else r.error_m for r in mine]
            axes[1].plot([r.time_s - t0 for r in mine], err, ".-", color=color, label=name)
    ax.set_xlabel("east (km)")
    ax.set_ylabel("north (km)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)
    if has_truth:
        if crlb is not None:
            axes[1].plot(np.asarray(crlb[0]), np.asarray(crlb[1]), "k--", label="CRLB")
        axes[1].set_xlabel("time since first bearing (s)")
        axes[1].set_ylabel("position error (m)")
        axes[1].set_yscale("log")
        axes[1].grid(True, which="both", alpha=0.3)
        axes[1].legend(loc="best", fontsize=8)
        axes[1].set_title("position error per scan")
    return _save(fig, path)


def _truth_track(
    ax: plt.Axes, cid: str, rows: Sequence[TrackRow], truth_xy: Mapping[str, npt.ArrayLike] | None
) -> None:
    if truth_xy is not None and cid in truth_xy:
        truth = np.asarray(truth_xy[cid], dtype=np.float64).reshape(-1, 2) / 1e3
    else:
        truth = np.asarray([(r.truth[0], r.truth[2]) for r in rows if r.truth]) / 1e3
    if truth.size:
        ax.plot(truth[:, 0], truth[:, 1], "-", color="0.4", lw=2, label=f"{cid} truth")


def _ellipse(ax: plt.Axes, row: TrackRow, color: str, sigmas: float = 2.0) -> None:
    """The 2-sigma ellipse of a row's position covariance, in km."""
    cov = row.position_covariance
    if cov is None or not np.isfinite(cov).all():
        return
    values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
    angles = np.linspace(0.0, 2.0 * np.pi, 100)
    circle = np.stack([np.cos(angles), np.sin(angles)])
    points = vectors @ (sigmas * np.sqrt(np.maximum(values, 0.0))[:, None] * circle)
    ax.plot(
        (row.state[0] + points[0]) / 1e3, (row.state[2] + points[1]) / 1e3, "-", color=color, lw=1
    )


def plot_divergence_by_noise(
    noises: Sequence[str],
    panels: Mapping[str, Mapping[str, Sequence[tuple[float, float, float]]]],
    path: str | Path,
) -> Path:
    """Divergence (%) of every filter against the noise condition, one panel per pool.

    :param noises: the noise conditions (x axis, in order).
    :param panels: panel title -> filter -> ``(pct, ci_low, ci_high)`` per noise condition.
    :param path: PNG file to write.
    :returns: the path written.
    """
    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 5), sharey=True)
    axes_list = np.atleast_1d(axes)
    x = np.arange(len(noises))
    for ax, (title, filters) in zip(axes_list, panels.items(), strict=True):
        width = 0.8 / max(len(filters), 1)
        for k, (name, values) in enumerate(filters.items()):
            pct = np.array([v[0] for v in values])
            err = np.array(
                [[max(v[0] - v[1], 0.0) for v in values], [max(v[2] - v[0], 0.0) for v in values]]
            )
            offset = (k - (len(filters) - 1) / 2) * width
            style = "-" if name.startswith("ppf") else "--"
            ax.errorbar(
                x + offset, pct, yerr=err, fmt="o" + style, ms=3, lw=1, capsize=2, label=name
            )
        ax.set_xticks(x, noises, rotation=30, ha="right")
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("bearing noise")
    axes_list[0].set_ylabel("divergent runs (%), 95 % Wilson interval")
    axes_list[-1].legend(loc="upper left", fontsize=7, ncol=2)
    return _save(fig, path)
