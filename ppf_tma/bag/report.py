"""Outputs of ``bag track``: the per-scan lines, the summary, CSV, JSON and the plot.

The lines, the verdicts and the plot are those of the live demo
(:mod:`ppf_tma.interface.track_summary`, :func:`ppf_tma.studies.figures.plot_tracks`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ppf_tma.bag.offline import OfflineRun, Scan
from ppf_tma.core.advice_legs import LegRequest
from ppf_tma.core.cells import PARTICLE_FILTERS
from ppf_tma.core.quality import QUALITY_NAMES
from ppf_tma.core.tracking.advice_inputs import advise_tracker, ownship_now
from ppf_tma.interface.default_tracker import tracker_label
from ppf_tma.interface.track_summary import rms_error_m, scan_line, summarize, summary_lines
from ppf_tma.studies.operator_plot import PlotInputs, operator_plot
from ppf_tma.studies.results_file import finite_json, write_finite_json

DIVERGENCE_M = 1000.0
"""The verdict's threshold: the paper's divergence (final position error > 1 km)."""

CSV_COLUMNS = (
    "time_s",
    "contact_id",
    "filter",
    "scans",
    "leg",
    "valid",
    "status",
    "x_m",
    "vx_mps",
    "y_m",
    "vy_mps",
    "range_m",
    "bearing_deg",
    "course_deg",
    "speed_mps",
    "quality",
    "range_sigma_m",
    "course_sigma_deg",
    "speed_sigma_mps",
    "bearing_rate_residual_rad_s",
    "ambiguity_resolved",
    "mirror_x_m",
    "mirror_y_m",
    "true_x_m",
    "true_vx_mps",
    "true_y_m",
    "true_vy_mps",
    "true_range_m",
    "error_m",
)


def _deg(rad: float) -> float:
    return math.degrees(rad) % 360.0


def row(scan: Scan) -> dict[str, Any]:
    """One estimate as a flat dict (the CSV row and the JSON entry).

    :param scan: the estimate.
    """
    o = scan.output
    truth = scan.truth
    return {
        "time_s": o.time_s,
        "contact_id": o.contact_id,
        "filter": o.filter,
        "scans": o.scans,
        "leg": o.leg,
        "valid": o.valid,
        "status": o.status,
        "x_m": float(o.state[0]),
        "vx_mps": float(o.state[1]),
        "y_m": float(o.state[2]),
        "vy_mps": float(o.state[3]),
        "range_m": o.range_m,
        "bearing_deg": _deg(o.bearing_rad),
        "course_deg": _deg(o.course_rad),
        "speed_mps": o.speed_mps,
        "quality": QUALITY_NAMES[o.quality],
        "range_sigma_m": o.range_sigma_m,
        "course_sigma_deg": math.degrees(o.course_sigma_rad),
        "speed_sigma_mps": o.speed_sigma_mps,
        "bearing_rate_residual_rad_s": o.bearing_rate_residual_rad_s,
        "ambiguity_resolved": o.ambiguity_resolved,
        "mirror_x_m": None if o.mirror_state is None else float(o.mirror_state[0]),
        "mirror_y_m": None if o.mirror_state is None else float(o.mirror_state[2]),
        "true_x_m": truth[0] if truth else None,
        "true_vx_mps": truth[1] if truth else None,
        "true_y_m": truth[2] if truth else None,
        "true_vy_mps": truth[3] if truth else None,
        "true_range_m": scan.row.true_range_m,
        "error_m": scan.error_m,
    }


def table(result: OfflineRun) -> str:
    """A line per estimate: estimated against true range, course and speed, and the error."""
    t0 = min((s.output.time_s for s in result.scans), default=0.0)
    return "\n".join(scan_line(s.row, t0) for s in result.scans)


def final_errors(result: OfflineRun) -> dict[str, float]:
    """Contact -> position error of its last estimate (contacts with truth only)."""
    rows = [s.row for s in result.scans]
    return {
        cid: c.final_error_m
        for cid, c in summarize(rows, DIVERGENCE_M).items()
        if c.final_error_m is not None
    }


def summary_dict(result: OfflineRun) -> dict[str, Any]:
    """The summary numbers of a run."""
    cfg = result.config
    return {
        "filter": cfg.filter,
        "label": tracker_label(cfg),
        "likelihood": cfg.likelihood,
        "gate_sigma": cfg.gate_sigma,
        "particles": cfg.particles,
        "seed": cfg.seed,
        "odometry_messages": result.odometry,
        "fix_messages": result.fixes,
        "datum": None if result.geo is None else result.geo.datum.spelled(),
        "bearing_messages": result.bearings,
        "estimates": len(result.scans),
        "init_scans": cfg.init_scans,
        "tentative_bearings": result.tentative_bearings,
        "dropped": dict(result.rejections),
        "contacts": sorted({s.output.contact_id for s in result.scans}),
        "legs": {s.output.contact_id: s.output.leg for s in result.scans},
        "final_error_m": final_errors(result),
        "rms_error_m": rms_error_m([s.row for s in result.scans]),
        "elapsed_s": result.elapsed_s,
        "scans_per_s": result.scans_per_s,
    }


def summary(result: OfflineRun) -> str:
    """The summary as text lines."""
    d = summary_dict(result)
    dropped = ", ".join(f"{k} {n}" for k, n in d["dropped"].items()) or "none"
    name = d["label"]
    if d["filter"] in PARTICLE_FILTERS:
        name += f" N={d['particles']}"
    ownship = f"{d['odometry_messages']} odometry messages"
    if d["fix_messages"]:
        ownship = f"{ownship} and {d['fix_messages']} fixes (datum {d['datum']})"
    head = (
        f"{name} seed={d['seed']}: {d['estimates']} estimates from "
        f"{d['bearing_messages']} bearings and {ownship} "
        f"(dropped: {dropped}) in {d['elapsed_s']:.2f} s ({d['scans_per_s']:.1f} scans/s)"
    )
    if d["init_scans"] > 1:
        head += (
            f"; tracks initiated from {d['init_scans']} bearings, "
            f"{d['tentative_bearings']} bearing(s) of tentative contacts not published"
        )
    changed = {cid: leg for cid, leg in d["legs"].items() if leg}
    if changed:
        head += "; leg changes: " + ", ".join(
            f"{cid} {leg}" for cid, leg in sorted(changed.items())
        )
    return "\n".join([head, *summary_lines([s.row for s in result.scans], DIVERGENCE_M)])


def write_csv(result: OfflineRun, path: Path) -> None:
    """One row per estimate, columns :data:`CSV_COLUMNS` (empty = no truth, or no number: a
    sigma or residual not known yet is empty, as the JSON's null, never ``nan``)."""
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        for s in result.scans:
            values = finite_json(row(s))
            writer.writerow({k: ("" if v is None else v) for k, v in values.items()})


def write_json(result: OfflineRun, path: Path, source: Path) -> None:
    """``{"bag", "config", "summary", "estimates": [row, …]}`` (row as in the CSV); a value
    that is not a finite number (NaN, ±inf) is written as ``null``, so the file is strict
    JSON."""
    data = {
        "bag": str(source),
        "config": asdict(result.config),
        "summary": summary_dict(result),
        "estimates": [row(s) for s in result.scans],
    }
    write_finite_json(path, data)


def plot_inputs(
    result: OfflineRun,
    advice_from: OfflineRun | None = None,
    request: LegRequest | None = None,
) -> PlotInputs:
    """What the operator's plot of a run shows: its estimates, ownship and truth, and the leg
    advice asked of *advice_from*'s tracker.

    :param result: the run.
    :param advice_from: the run whose tracker the advice is asked of (a run stopped at the
        advice's time; default: *result*, at its end).
    :param request: what to advise on (default: :class:`~ppf_tma.core.advice_legs.LegRequest`'s
        defaults).
    """
    cfg = result.config
    advice, start = None, None
    tracker = (advice_from or result).tracker
    if tracker is not None:
        try:
            advice = advise_tracker(tracker, request)
            start = ownship_now(tracker, advice.time_s)
        except ValueError:  # no odometry, or no contact to advise on: no advice drawn
            advice = None
    name = tracker_label(cfg)
    return PlotInputs(
        outputs=[s.output for s in result.scans],
        ownship=result.ownship,
        truth=result.truth,
        advice=advice,
        advice_ownship=start,
        sigma_rad=math.radians(cfg.bearing_sigma_deg),
        title=f"{name}: {len(result.scans)} estimates of {result.bearings} bearings",
    )


def plot(
    result: OfflineRun,
    path: Path,
    advice_from: OfflineRun | None = None,
    request: LegRequest | None = None,
) -> Path:
    """The operator's plot (:mod:`ppf_tma.studies.operator_plot`): the tactical picture with
    the leg advice, the numbers, the bearing residuals and the range sigmas over time.

    :param result: the run.
    :param path: the PNG.
    :param advice_from: as :func:`plot_inputs`'.
    :param request: as :func:`plot_inputs`'.
    """
    return operator_plot(plot_inputs(result, advice_from, request), path)
