"""Outputs of ``bag track``: the per-scan table, the summary, CSV, JSON and the plot."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ppf_tma.bag.offline import OfflineRun, Scan

CSV_COLUMNS = (
    "time_s", "contact_id", "filter", "scans", "valid", "status",
    "x_m", "vx_mps", "y_m", "vy_mps", "range_m", "bearing_deg", "course_deg", "speed_mps",
    "true_x_m", "true_vx_mps", "true_y_m", "true_vy_mps", "true_range_m", "error_m",
)


def _deg(rad: float) -> float:
    return math.degrees(rad) % 360.0


def _true_range(scan: Scan) -> float | None:
    if scan.truth is None:
        return None
    own = scan.output.ownship
    return float(math.hypot(scan.truth[0] - own[0], scan.truth[2] - own[2]))


def _true_course_speed(scan: Scan) -> tuple[float, float] | None:
    if scan.truth is None:
        return None
    vx, vy = scan.truth[1], scan.truth[3]
    return _deg(math.atan2(vx, vy)), math.hypot(vx, vy)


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
        "true_x_m": truth[0] if truth else None,
        "true_vx_mps": truth[1] if truth else None,
        "true_y_m": truth[2] if truth else None,
        "true_vy_mps": truth[3] if truth else None,
        "true_range_m": _true_range(scan),
        "error_m": scan.error_m,
    }


def _opt(value: float | None, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def table(result: OfflineRun) -> str:
    """A line per estimate: estimated vs true range, course and speed, and the error."""
    head = (f"{'t [s]':>8} {'contact':<10} {'scan':>4} {'range est/true [m]':>19} "
            f"{'course est/true':>16} {'speed est/true':>15} {'error [m]':>9}")
    lines = [head]
    t0 = min((s.output.time_s for s in result.scans), default=0.0)
    for s in result.scans:
        o = s.output
        cs = _true_course_speed(s)
        lines.append(
            f"{o.time_s - t0:8.1f} {o.contact_id:<10} {o.scans:4d} "
            f"{o.range_m:9.0f}/{_opt(_true_range(s), '<9.0f')} "
            f"{_deg(o.course_rad):7.1f}/{_opt(cs[0] if cs else None, '<8.1f')} "
            f"{o.speed_mps:6.2f}/{_opt(cs[1] if cs else None, '<8.2f')} "
            f"{_opt(s.error_m, '9.0f')}"
        )
    return "\n".join(lines)


def final_errors(result: OfflineRun) -> dict[str, float]:
    """Contact -> position error of its last estimate (contacts with truth only)."""
    last: dict[str, Scan] = {}
    for s in result.scans:
        last[s.output.contact_id] = s
    return {c: e for c, s in last.items() if (e := s.error_m) is not None}


def summary_dict(result: OfflineRun) -> dict[str, Any]:
    """The summary numbers of a run."""
    errors = [e for s in result.scans if (e := s.error_m) is not None]
    cfg = result.config
    return {
        "filter": cfg.filter,
        "particles": cfg.particles,
        "seed": cfg.seed,
        "odometry_messages": result.odometry,
        "bearing_messages": result.bearings,
        "estimates": len(result.scans),
        "dropped": dict(result.rejections),
        "contacts": sorted({s.output.contact_id for s in result.scans}),
        "final_error_m": final_errors(result),
        "rms_error_m": float(np.sqrt(np.mean(np.square(errors)))) if errors else None,
        "elapsed_s": result.elapsed_s,
        "scans_per_s": result.scans_per_s,
    }


def summary(result: OfflineRun) -> str:
    """The summary as text lines."""
    d = summary_dict(result)
    dropped = ", ".join(f"{k} {n}" for k, n in d["dropped"].items()) or "none"
    lines = [
        f"{d['filter']} N={d['particles']} seed={d['seed']}: {d['estimates']} estimates from "
        f"{d['bearing_messages']} bearings and {d['odometry_messages']} odometry messages "
        f"(dropped: {dropped}) in {d['elapsed_s']:.2f} s ({d['scans_per_s']:.1f} scans/s)",
    ]
    for cid, err in d["final_error_m"].items():
        verdict = "DIVERGED (> 1 km)" if err > 1000.0 else "ok"
        lines.append(f"contact {cid}: final position error {err:.0f} m ({verdict})")
    if d["rms_error_m"] is not None:
        lines.append(f"RMS position error over all estimates: {d['rms_error_m']:.0f} m")
    return "\n".join(lines)


def write_csv(result: OfflineRun, path: Path) -> None:
    """One row per estimate, columns :data:`CSV_COLUMNS` (empty = no truth)."""
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        for s in result.scans:
            writer.writerow({k: ("" if v is None else v) for k, v in row(s).items()})


def write_json(result: OfflineRun, path: Path, source: Path) -> None:
    """``{"bag", "config", "summary", "estimates": [row, …]}`` (row as in the CSV)."""
    from dataclasses import asdict

    data = {
        "bag": str(source),
        "config": asdict(result.config),
        "summary": summary_dict(result),
        "estimates": [row(s) for s in result.scans],
    }
    path.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n", encoding="utf-8")


def plot(result: OfflineRun, path: Path) -> None:
    """Top-down view (ownship, truth, estimates) and, with truth, the error per scan."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    has_truth = any(s.truth is not None for s in result.scans)
    fig, axes = plt.subplots(1, 2 if has_truth else 1, figsize=(12 if has_truth else 6, 5))
    ax = axes[0] if has_truth else axes
    if result.ownship:
        own = np.asarray(result.ownship)
        ax.plot(own[:, 1] / 1e3, own[:, 2] / 1e3, "b-", label="ownship")
    for k, cid in enumerate(sorted({s.output.contact_id for s in result.scans})):
        color = f"C{(k + 1) % 10}"
        scans = [s for s in result.scans if s.output.contact_id == cid]
        est = np.asarray([s.output.state for s in scans])
        ax.plot(est[:, 0] / 1e3, est[:, 2] / 1e3, ".--", color=color, label=f"{cid} estimate")
        truth = np.asarray([st for _, st in result.truth.get(cid, [])])
        if truth.size:
            ax.plot(truth[:, 0] / 1e3, truth[:, 2] / 1e3, "-", color=color, lw=2,
                    label=f"{cid} truth")
        if has_truth:
            t = [s.output.time_s - scans[0].output.time_s for s in scans]
            err = [np.nan if s.error_m is None else s.error_m for s in scans]
            axes[1].plot(t, err, ".-", color=color, label=cid)
    ax.set_xlabel("east (km)")
    ax.set_ylabel("north (km)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    cfg = result.config
    ax.set_title(f"{cfg.filter.upper()} N = {cfg.particles}: truth vs estimate")
    if has_truth:
        axes[1].set_xlabel("time since first bearing (s)")
        axes[1].set_ylabel("position error (m)")
        axes[1].set_yscale("log")
        axes[1].grid(True, which="both", alpha=0.3)
        axes[1].legend(loc="best", fontsize=8)
        axes[1].set_title("position error per scan")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
