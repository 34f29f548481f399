"""``ppf-tma demo``: the live ROS 2 demo (sim and tracker processes over loopback DDS).

It starts ``sim`` and ``tracker`` through ``tracking.launch.xml`` (with ``--filters a,b``:
``sim.launch.xml`` and one ``tracker.launch.xml`` per filter, each tracker in the namespace
``/<filter>`` on the same bearings), listens with the probe, prints a line per scan and a
summary (:mod:`ppf_tma.interface.track_summary`), and plots the tracks.  With ``--advised``
the sim flies the leg the tracker's ``~/advise_leg`` ranks best from ``--advise-at-s``
(``ownship_mode: advised``), and the demo says which.  ``--preset`` picks
the scenario (``manoeuvre60``: a contact that turns mid-track).  Each option is one
entry of the sim's or the trackers' parameter dict; :mod:`ppf_tma.launch.launch_files` passes
it as a launch argument or in a copy of the params file.  The nodes' logs and params files are
in ``<out>/launch``.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import time
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from ppf_tma.core.crlb import scenario_bound
from ppf_tma.core.filters import FILTERS
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import Simulation
from ppf_tma.interface.default_tracker import DEFAULT_FILTER, default_tracker_config
from ppf_tma.interface.simulated_advice import flown_ownship
from ppf_tma.interface.track_summary import (
    State,
    TrackRow,
    row_from_record,
    scan_line,
    summarize,
    summary_lines,
)
from ppf_tma.launch.nodes import RunRecords, run_scenario
from ppf_tma.launch.procs import pick_domain_id, ros_env
from ppf_tma.studies.figures import plot_tracks

DEMO_PARTICLES = 5000
"""Particles of a named filter's tracker without ``--particles``."""


class ScanPrinter:
    """Prints what the probe hears once the truth at an estimate's stamp is known: one line
    per estimate for one filter, one line per scan with every filter side by side for several.

    :param filters: the filters of the run (their estimates of one scan share a line).
    """

    def __init__(self, filters: Sequence[str] = ("ppf",)) -> None:
        self.filters = list(filters)
        self.truth: dict[tuple[str, int], State] = {}
        self.pending: list[dict[str, Any]] = []
        self.origin_s: float | None = None
        self.rows: list[TrackRow] = []
        self._scan: dict[tuple[str, int], dict[str, TrackRow]] = {}

    @staticmethod
    def _key(contact_id: str, time_s: float) -> tuple[str, int]:
        return contact_id, round(time_s * 1000)

    def __call__(self, kind: str, record: dict[str, Any]) -> None:
        """Take one probe record."""
        if self.origin_s is None and kind in ("TRUTH", "EST", "BRG"):
            self.origin_s = record["time_s"]
        if kind == "TRUTH":
            s = record["state"]
            self.truth[self._key(record["contact_id"], record["time_s"])] = (
                float(s[0]),
                float(s[1]),
                float(s[2]),
                float(s[3]),
            )
        elif kind == "EST":
            self.pending.append(record)
        still = []
        for est in self.pending:
            truth = self.truth.get(self._key(est["contact_id"], est["time_s"]))
            if truth is None:
                still.append(est)
            else:
                self._take(row_from_record(est, truth))
        self.pending = still

    def _take(self, row: TrackRow) -> None:
        self.rows.append(row)
        origin = self.origin_s or row.time_s
        if len(self.filters) <= 1:
            print(scan_line(row, origin), flush=True)
            return
        scan = self._scan.setdefault(self._key(row.contact_id, row.time_s), {})
        scan[row.filter] = row
        if set(self.filters) <= set(scan):
            print(side_by_side_line([scan[f] for f in self.filters], origin), flush=True)

    def flush(self) -> None:
        """Print the scans some filter never answered (at the end of a run)."""
        if len(self.filters) <= 1:
            return
        origin = self.origin_s or 0.0
        for scan in self._scan.values():
            if not set(self.filters) <= set(scan):
                print(side_by_side_line(list(scan.values()), origin) + "  (incomplete)")


def side_by_side_line(rows: Sequence[TrackRow], origin_s: float) -> str:
    """One scan of one contact as every filter estimated it.

    :param rows: the filters' estimates of the scan (same contact and stamp).
    :param origin_s: the stamp printed as t = 0.
    """
    first = rows[0]
    true_range = first.true_range_m
    head = (
        f"{first.contact_id:>8} t={first.time_s - origin_s:6.0f} s  true range "
        f"{'-' if true_range is None else f'{true_range / 1e3:6.2f}'} km"
    )
    parts = [
        f"{r.filter:>6} {r.range_m / 1e3:6.2f} km err "
        f"{'-' if r.error_m is None else f'{r.error_m:6.0f}'} m"
        for r in rows
    ]
    return head + " | " + " | ".join(parts)


def _bearing_counts(records: RunRecords) -> dict[str, int]:
    counts: dict[str, int] = {}
    for b in records.bearings:
        counts[b["contact_id"]] = counts.get(b["contact_id"], 0) + 1
    return counts


def run_demo(args: argparse.Namespace) -> int:
    """``ppf-tma demo``: see the module doc.

    :param args: parsed arguments (:func:`ppf_tma.launch.commands.register`).
    :returns: 0 when every contact ends within the divergence threshold, else 1.
    """
    contacts = [c.strip() for c in args.contacts.split(",") if c.strip()]
    scenario = load_scenario(args.preset, args.presets_file)
    domain = args.domain_id if args.domain_id is not None else pick_domain_id()
    args.out.mkdir(parents=True, exist_ok=True)
    env = ros_env(domain, log_dir=args.out / "ros_log")
    sim_params: dict[str, Any] = {
        "time_scale": float(args.time_scale),
        "noise": args.noise,
        "nu": float(args.nu),
        "outlier_fraction": float(args.outlier_fraction),
        "detection_probability": float(args.detection_probability),
        "seed": int(args.seed),
        "contacts": contacts,
        "preset": args.preset,
        "presets_file": str(Path(args.presets_file).resolve()) if args.presets_file else "",
    }
    if args.bearing_reference != "true_north":
        sim_params["bearing_reference"] = args.bearing_reference
    filters = _filters(args)
    if args.advised:
        sim_params.update(ownship_mode="advised", advise_at_s=float(args.advise_at_s))
        if len(filters) > 1:  # tracker NAME in namespace /NAME: the first one advises
            sim_params["advice_service"] = f"/{filters[0]}/{filters[0]}/advise_leg"
    trackers = {f: _tracker_overrides(f, args) for f in filters}
    names = _printed_names(filters)
    duration = float(scenario.scan_times[-1]) / args.time_scale
    print(
        f"demo: ROS domain {domain} (loopback only); sim {sim_params}, trackers "
        f"{trackers} (parameter overrides of the shipped tracker.yaml); about {duration:.0f} s",
        flush=True,
    )
    printer = ScanPrinter(names)
    started = time.monotonic()
    records = run_scenario(
        env,
        sim_params,
        trackers if len(filters) > 1 else {"tracker": trackers[filters[0]]},
        timeout_s=duration + 60.0,
        on_record=printer,
        echo=args.echo,
        namespaced=len(filters) > 1,
        log_dir=args.out / "launch",
    )
    printer.flush()
    wall = time.monotonic() - started
    threshold = scenario.divergence_threshold_m
    bearings = _bearing_counts(records)
    print(f"\nsummary ({wall:.1f} s wall, node exit codes {records.codes}):")
    verdicts: dict[str, dict[str, Any]] = {}
    for flt in names:
        rows = [r for r in printer.rows if r.filter == flt]
        summary = summarize(rows, threshold)
        verdicts[flt] = {cid: asdict(s) for cid, s in summary.items()}
        for line in summary_lines(rows, threshold):
            cid = line.split(":")[0].removeprefix("contact ")
            extra = f" for {bearings[cid]} bearings" if cid in bearings else ""
            print(f"  [{flt}] {line}{extra}")
    ownship = scenario.ownship
    if args.advised:
        leg = advised_leg(records.outputs.get("sim", ""))
        if leg is None:
            print("  the sim flew no advised leg (its output has no 'advised leg' line)")
        else:
            course_deg, rate_deg_s, how = leg
            print(
                f"  advised leg from {args.advise_at_s:g} s: course {course_deg:.0f} deg, turn "
                f"{rate_deg_s:+.2f} deg/s ({how})"
            )
            simulation = Simulation(
                SimConfig(
                    preset=sim_params["preset"],
                    presets_file=sim_params["presets_file"],
                    ownship_mode="advised",
                    advise_at_s=float(args.advise_at_s),
                )
            )
            ownship = flown_ownship(simulation, math.radians(course_deg), math.radians(rate_deg_s))
    if printer.rows:
        own = ownship.state(np.linspace(0.0, float(scenario.scan_times[-1]), 400))
        plot = plot_tracks(
            printer.rows,
            args.out / "tracks.png",
            f"ppf_tma live demo (ROS 2): {', '.join(filters)}",
            ownship_xy=own[:, [0, 2]],
            crlb=(scenario.scan_times, scenario_bound(replace(scenario, ownship=ownship))),
        )
        print(f"plot: {plot}")
    (args.out / "demo.json").write_text(
        json.dumps(
            {
                "summary": verdicts,
                "bearings": bearings,
                "rows": [asdict(r) for r in printer.rows],
                "codes": records.codes,
            },
            indent=1,
        )
    )
    if not printer.rows:
        print("demo: no estimate received; node output:\n" + "\n".join(records.outputs.values()))
        return 1
    diverged = [v["diverged"] for per_filter in verdicts.values() for v in per_filter.values()]
    return 1 if any(diverged) else 0


ADVISED_LEG = re.compile(
    r"advised leg at [\d.]+ s: course (?P<course>[\d.]+) deg, turn (?P<rate>[-+][\d.]+) deg/s "
    r"\((?P<how>[^)]*)\)"
)
"""The sim's log line of the leg it flies (``ppf_tma.ros.sim_node``)."""


def advised_leg(sim_output: str) -> tuple[float, float, str] | None:
    """``(course_deg, turn_rate_deg_s, whose advice)`` of the leg the sim's output says it
    flew, or None.

    :param sim_output: the sim node's output.
    """
    match = ADVISED_LEG.search(sim_output)
    if match is None:
        return None
    return float(match["course"]), float(match["rate"]), match["how"]


def _filters(args: argparse.Namespace) -> list[str]:
    """``--filters a,b`` (one tracker each, namespaced), else ``--filter``."""
    filters = list(dict.fromkeys(args.filters or [args.filter]))
    unknown = [f for f in filters if f not in FILTERS and f != DEFAULT_FILTER]
    if unknown:
        raise ValueError(
            f"--filters: unknown {unknown}; choose from {', '.join(FILTERS)}, {DEFAULT_FILTER}"
        )
    return filters


def _tracker_overrides(name: str, args: argparse.Namespace) -> dict[str, Any]:
    """The parameter overrides of one tracker: none for ``default`` (but the options given)."""
    overrides: dict[str, Any] = {}
    if name != DEFAULT_FILTER:
        overrides = {"filter": name, "particles": int(args.particles or DEMO_PARTICLES)}
    elif args.particles is not None:
        overrides["particles"] = int(args.particles)
    given = {
        "init_scans": getattr(args, "init_scans", None),
        "likelihood": getattr(args, "likelihood", None),
        "likelihood_nu": getattr(args, "likelihood_nu", None),
        "gate_sigma": getattr(args, "gate_sigma", None),
    }
    overrides.update({k: v for k, v in given.items() if v is not None})
    return overrides


def _printed_names(filters: Sequence[str]) -> list[str]:
    """The filter each tracker names in its estimates (``default``: the shipped one's).

    :raises ValueError: when two trackers would run the same filter.
    """
    names = [default_tracker_config().filter if f == DEFAULT_FILTER else f for f in filters]
    if len(set(names)) < len(names):
        raise ValueError(
            f"--filters {','.join(filters)}: {DEFAULT_FILTER} runs "
            f"{default_tracker_config().filter}, listed as well; drop one"
        )
    return names
