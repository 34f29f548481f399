"""The operator's plot (``ppf-tma plot BAG``, ``bag track --plot``): the tactical picture and
how far to trust it, on one page.

* **Top left, the plot** (east/north, km): the ownship's track (its position now a
  triangle pointing along its course), every bearing as a faint line of sight from where
  the ownship was, each contact's estimates with a 2-sigma position ellipse every few scans
  and at the last one (coloured by the solution's quality: red unobservable, amber
  converging, green solid, :data:`ppf_tma.interface.markers.QUALITY_COLORS`), its speed
  leader (10 minutes), the truth when the bag has it, and the leg advice: the candidate legs
  from the ownship's position at the advice (a square; thin), the advised one (thick,
  labelled).
* **Top right, the numbers**: each contact's range, course and speed with their sigmas and
  quality, and the best legs of the advice with their predicted range sigma.
* **Below, over time**: the bearing residuals (the measured bearing minus the estimate's,
  degrees, with the bearings' 2-sigma band: a solution that explains its bearings stays in
  it), and each contact's range sigma with its quality (and, with truth, the actual range
  error: a sigma that tells the truth is above it about two times in three).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt
from matplotlib.figure import Figure

from ppf_tma.core.advice import Advice
from ppf_tma.core.advice_legs import OwnshipNow, ownship_states
from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.models import KNOT_MPS, wrap_angle
from ppf_tma.core.quality import QUALITY_NAMES
from ppf_tma.core.tracking import TrackOutput
from ppf_tma.interface.conversions import enu_directions_from_bearings
from ppf_tma.interface.markers import QUALITY_COLORS

State = tuple[float, float, float, float]

ELLIPSE_EVERY = 6
"""A faint 2-sigma ellipse every this many estimates of a contact (and the last, bold)."""
SPEED_LEADER_S = 600.0
"""The speed leader's span, s."""
ADVICE_SHOWN = 5
"""Legs of the advice listed in the numbers panel."""


@dataclass(frozen=True)
class PlotInputs:
    """What the plot shows.

    :param outputs: the tracker's estimates, in time order.
    :param ownship: ``(time_s, east_m, north_m)`` of the ownship (its odometry).
    :param truth: contact -> ``(time_s, [x, vx, y, vy])`` true states (may be empty).
    :param advice: the leg advice to draw (None: none).
    :param advice_ownship: the ownship the advice started from (its legs are drawn from it).
    :param sigma_rad: the bearings' 1-sigma (the residual panel's band), rad.
    :param title: the title.
    """

    outputs: Sequence[TrackOutput]
    ownship: Sequence[tuple[float, float, float]]
    truth: Mapping[str, Sequence[tuple[float, State]]] = field(default_factory=dict)
    advice: Advice | None = None
    advice_ownship: OwnshipNow | None = None
    sigma_rad: float = math.radians(1.0)
    title: str = "ppf_tma"


CONTACT_COLORS = ("C0", "C4", "C5", "C6", "C9", "C8", "C7", "C1")
"""Contacts' colours: none of the quality colours' red, amber and green."""
ADVICE_COLOR = "k"
"""The advised leg: the ownship's own colour, dashed (its future)."""


def _color(index: int) -> str:
    return CONTACT_COLORS[index % len(CONTACT_COLORS)]


def _km(values: npt.ArrayLike) -> FloatArray:
    return np.asarray(values, dtype=np.float64) / 1e3


def _ellipse(ax: plt.Axes, out: TrackOutput, width: float, alpha: float) -> None:
    cov = np.asarray(out.covariance, dtype=np.float64)[np.ix_([0, 2], [0, 2])]
    if not np.isfinite(cov).all():
        return
    values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
    t = np.linspace(0.0, 2.0 * np.pi, 73)
    pts = vectors @ (
        2.0 * np.sqrt(np.maximum(values, 0.0))[:, None] * np.stack([np.cos(t), np.sin(t)])
    )
    ax.plot(
        _km(out.state[0] + pts[0]),
        _km(out.state[2] + pts[1]),
        "-",
        color=QUALITY_COLORS[out.quality],
        lw=width,
        alpha=alpha,
    )


def _picture(ax: plt.Axes, inputs: PlotInputs, contacts: list[str]) -> None:
    own = np.asarray(inputs.ownship, dtype=np.float64).reshape(-1, 3)
    if own.size:
        ax.plot(_km(own[:, 1]), _km(own[:, 2]), "-", color="k", lw=1.5, label="ownship")
    for k, cid in enumerate(contacts):
        mine = [o for o in inputs.outputs if o.contact_id == cid and o.valid]
        if not mine:
            continue
        color = _color(k)
        for o in mine:  # the lines of sight
            if not math.isfinite(o.measured_bearing_rad):
                continue
            east, north = enu_directions_from_bearings(o.measured_bearing_rad).tolist()
            length = 1.25 * o.range_m
            ax.plot(
                _km([o.ownship[0], o.ownship[0] + length * east]),
                _km([o.ownship[2], o.ownship[2] + length * north]),
                "-",
                color=color,
                lw=0.5,
                alpha=0.2,
            )
        samples = inputs.truth.get(cid, ())
        if samples:
            truth = np.asarray([s for _, s in samples], dtype=np.float64)
            ax.plot(_km(truth[:, 0]), _km(truth[:, 2]), "-", color="0.45", lw=2.5, alpha=0.6)
        est = np.asarray([o.state for o in mine])
        ax.plot(_km(est[:, 0]), _km(est[:, 2]), ".", color=color, ms=3, label=f"{cid} estimates")
        shown = mine[::ELLIPSE_EVERY]
        for i, o in enumerate(shown):  # older ones fainter
            _ellipse(ax, o, 0.8, 0.15 + 0.45 * (i + 1) / len(shown))
        last = mine[-1]
        _ellipse(ax, last, 2.0, 1.0)
        x, vx, y, vy = (float(v) for v in last.state)
        ax.plot(_km(x), _km(y), "o", color=color, ms=7, mec="k")
        ax.annotate(
            "",
            xy=(_km(x + SPEED_LEADER_S * vx), _km(y + SPEED_LEADER_S * vy)),
            xytext=(_km(x), _km(y)),
            arrowprops={"arrowstyle": "->", "color": color, "lw": 1.5},
        )
        ax.annotate(
            cid, (_km(x), _km(y)), textcoords="offset points", xytext=(10, -14), color=color
        )
    if own.size:
        heading = (
            math.atan2(own[-1, 1] - own[-2, 1], own[-1, 2] - own[-2, 2]) if len(own) > 1 else 0.0
        )
        ax.plot(
            _km(own[-1, 1]),
            _km(own[-1, 2]),
            marker=(3, 0, -math.degrees(heading)),
            color="k",
            ms=11,
            ls="",
        )
    _advice_legs(ax, inputs)
    if inputs.truth:
        ax.plot([], [], "-", color="0.45", lw=2.5, alpha=0.6, label="truth")
    for code, name in enumerate(QUALITY_NAMES):
        ax.plot([], [], "-", color=QUALITY_COLORS[code], lw=2, label=f"2\u03c3 ellipse: {name}")
    ax.set_xlabel("east (km)")
    ax.set_ylabel("north (km)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7, framealpha=0.85)


def _advice_legs(ax: plt.Axes, inputs: PlotInputs) -> None:
    advice, start = inputs.advice, inputs.advice_ownship
    if advice is None or start is None:
        return
    times = np.linspace(start.time_s, advice.end_s, 120)
    legs = [c.leg for c in advice.candidates]
    paths = ownship_states(start, legs, times)
    for path in paths[1:]:
        ax.plot(_km(path[:, 0]), _km(path[:, 2]), "--", color="0.55", lw=0.7, alpha=0.7)
    best = paths[0]
    ax.plot(
        _km(best[:, 0]), _km(best[:, 2]), "--", color=ADVICE_COLOR, lw=2.2, label="advised leg"
    )
    ax.plot(_km(start.state[0]), _km(start.state[2]), "s", color="w", ms=6, mec=ADVICE_COLOR)
    best_leg = advice.best
    ax.annotate(
        f"advised {best_leg.leg.course_deg:03.0f}\u00b0\n\u03c3R {best_leg.range_sigma_m:.0f} m",
        (_km(best[-1, 0]), _km(best[-1, 2])),
        textcoords="offset points",
        xytext=(5, -12),
        color=ADVICE_COLOR,
        fontsize=8,
    )


def _numbers(ax: plt.Axes, inputs: PlotInputs, contacts: list[str], t0: float) -> None:
    ax.axis("off")
    lines = []
    for cid in contacts:
        mine = [o for o in inputs.outputs if o.contact_id == cid]
        if not mine:
            continue
        o = mine[-1]
        course = math.degrees(o.course_rad) % 360.0
        lines += [
            f"{cid} ({o.filter}, {o.scans} bearings, t = {(o.time_s - t0) / 60.0:.0f} min)",
            f"  {QUALITY_NAMES[o.quality].upper()}",
            f"  range {o.range_m / 1e3:6.2f} \u00b1 {o.range_sigma_m / 1e3:.2f} km",
            f"  course {course:5.0f} \u00b1 {math.degrees(o.course_sigma_rad):.0f}\u00b0",
            f"  speed {o.speed_mps / KNOT_MPS:5.1f} \u00b1 {o.speed_sigma_mps / KNOT_MPS:.1f} kn",
            f"  bearing-rate residual "
            f"{math.degrees(o.bearing_rate_residual_rad_s) * 60:+.3f}\u00b0/min",
            "",
        ]
    advice = inputs.advice
    if advice is not None:
        lines.append(
            f"leg advice at t = {(advice.time_s - t0) / 60.0:.0f} min "
            f"(to {(advice.end_s - t0) / 60.0:.0f} min):"
        )
        for rank, c in enumerate(advice.candidates[:ADVICE_SHOWN], 1):
            rate = c.leg.turn_rate_deg_s
            side = "hold" if rate == 0 else ("stbd" if rate > 0 else "port")
            close = "  too close" if c.too_close else ""
            lines.append(
                f"  {rank}. {c.leg.course_deg:03.0f}\u00b0 {side:4}  "
                f"\u03c3R {c.range_sigma_m:6.0f} m{close}"
            )
        worst = advice.candidates[-1]
        lines.append(
            f"  worst {worst.leg.course_deg:03.0f}\u00b0  \u03c3R {worst.range_sigma_m:.0f} m"
        )
    ax.text(
        0.0,
        1.0,
        "\n".join(lines),
        va="top",
        ha="left",
        family="monospace",
        fontsize=8.5,
        transform=ax.transAxes,
    )


def _residuals(ax: plt.Axes, inputs: PlotInputs, contacts: list[str], t0: float) -> None:
    band = 2.0 * math.degrees(inputs.sigma_rad)
    ax.axhspan(-band, band, color="0.9", label="2\u03c3 of a bearing")
    for k, cid in enumerate(contacts):
        mine = [o for o in inputs.outputs if o.contact_id == cid and o.valid]
        mine = [o for o in mine if math.isfinite(o.measured_bearing_rad)]
        if not mine:
            continue
        t = (np.array([o.time_s for o in mine]) - t0) / 60.0
        residual = np.degrees(
            wrap_angle(np.array([o.measured_bearing_rad - o.bearing_rad for o in mine]))
        )
        ax.plot(t, residual, ".-", color=_color(k), lw=0.8, ms=4, label=cid)
    ax.set_ylabel("bearing residual (deg)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=7, ncol=4)


def _range_sigma(ax: plt.Axes, inputs: PlotInputs, contacts: list[str], t0: float) -> None:
    for k, cid in enumerate(contacts):
        mine = [o for o in inputs.outputs if o.contact_id == cid and o.valid]
        if not mine:
            continue
        t = (np.array([o.time_s for o in mine]) - t0) / 60.0
        sigma = np.array([o.range_sigma_m for o in mine]) / 1e3
        ax.plot(t, sigma, "-", color=_color(k), lw=1, label=f"{cid} range \u03c3")
        colors = [QUALITY_COLORS[o.quality] for o in mine]
        ax.scatter(t, sigma, c=colors, s=14, zorder=3, edgecolors="none")
        samples = inputs.truth.get(cid, ())
        if samples:
            times = np.array([s for s, _ in samples])
            states = np.array([s for _, s in samples], dtype=np.float64)
            errors = []
            for o in mine:
                i = int(np.argmin(np.abs(times - o.time_s)))
                if abs(times[i] - o.time_s) > 1e-3:
                    errors.append(math.nan)
                    continue
                true_range = math.hypot(states[i, 0] - o.ownship[0], states[i, 2] - o.ownship[2])
                errors.append(abs(o.range_m - true_range) / 1e3)
            ax.plot(t, errors, "x", color=_color(k), ms=4, label=f"{cid} |range error|")
    ax.set_yscale("log")
    low, high = ax.get_ylim()
    ax.set_ylim(max(low, 0.01), high)  # range errors below 10 m are luck, not information
    ax.set_xlabel("time since the first bearing (min)")
    ax.set_ylabel("km")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper right", fontsize=7, ncol=2)


def operator_figure(inputs: PlotInputs) -> Figure:
    """The plot of the module doc as a figure (its axes: the picture, the numbers, the
    residuals, the range sigmas; close it with :func:`matplotlib.pyplot.close`).

    :param inputs: what to show.
    """
    contacts = list(dict.fromkeys(o.contact_id for o in inputs.outputs))
    t0 = min((o.time_s for o in inputs.outputs), default=0.0)
    fig = plt.figure(figsize=(13, 11))
    grid = fig.add_gridspec(4, 3, height_ratios=[1.6, 1.6, 1.0, 1.0], hspace=0.35, wspace=0.25)
    top = fig.add_subplot(grid[0:2, 0:2])
    _picture(top, inputs, contacts)
    top.set_title(inputs.title)
    _numbers(fig.add_subplot(grid[0:2, 2]), inputs, contacts, t0)
    residuals = fig.add_subplot(grid[2, :])
    _residuals(residuals, inputs, contacts, t0)
    sigma = fig.add_subplot(grid[3, :], sharex=residuals)
    _range_sigma(sigma, inputs, contacts, t0)
    if inputs.advice is not None:
        for ax in (residuals, sigma):
            ax.axvline((inputs.advice.time_s - t0) / 60.0, color=ADVICE_COLOR, ls=":", lw=1.2)
        sigma.annotate(
            "advice",
            ((inputs.advice.time_s - t0) / 60.0, 1.0),
            xycoords=("data", "axes fraction"),
            textcoords="offset points",
            xytext=(3, -10),
            color=ADVICE_COLOR,
            fontsize=8,
        )
    return fig


def operator_plot(inputs: PlotInputs, path: str | Path) -> Path:
    """Draw the plot of the module doc into a PNG (:func:`operator_figure`).

    :param inputs: what to show.
    :param path: the PNG.
    :returns: the path written.
    """
    fig = operator_figure(inputs)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        fig.savefig(out, dpi=100, bbox_inches="tight")
    finally:
        plt.close(fig)
    return out
