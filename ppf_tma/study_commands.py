"""Study subcommands of ``ppf-tma``: paper, study, compare (no ROS)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ppf_tma.argtypes import list_of, positive_int
from ppf_tma.command_options import (
    add_cluster_options,
    add_scenario_options,
    backend,
    init_scans_type,
    load_scenario_of,
)
from ppf_tma.studies.compare import TIMING_KEYS, compare_outputs
from ppf_tma.studies.paper import run_paper_study, write_paper_outputs
from ppf_tma.studies.robust import run_robust_study, write_study_outputs
from ppf_tma.studies.robust_grid import (
    DEFAULT_GEOMETRIES,
    DEFAULT_RUNS,
    DEFAULT_SEED,
    FILTER_NAMES,
    NOISES,
    PARTICLES,
)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the study subcommands.

    :param sub: the ``ppf-tma`` subparsers.
    """
    p = sub.add_parser("paper", help="reproduce the paper's Table 1 and Fig. 2 with a report")
    add_scenario_options(p)
    p.add_argument("--runs", type=positive_int, default=500)
    p.add_argument("--out", type=Path, default=Path("out/paper"))
    p.add_argument("--seed", type=int, default=2019)
    p.add_argument("--workers", type=positive_int, default=None)
    add_cluster_options(p)
    p.add_argument(
        "--no-ablation",
        action="store_true",
        help="skip the study of the literal Algorithm 1 options",
    )
    p.add_argument(
        "--no-baselines",
        action="store_true",
        help="skip the Kalman and Student-t baselines on Table 1's grid",
    )
    p.add_argument(
        "--report-only",
        action="store_true",
        help="rewrite report.md and the figures from OUT/results.json without running",
    )
    p.set_defaults(handler=cmd_paper)

    _register_study(sub)

    p = sub.add_parser(
        "compare",
        help="check that two runs of a study, montecarlo or paper gave the same numbers and "
        "reports (wall times aside)",
        description="Compare two outputs byte for byte without their wall-time fields ("
        + ", ".join(sorted(TIMING_KEYS))
        + "); reports are compared regenerated with every timing set to 0.  Exit 0 when "
        "identical, 1 when not.",
    )
    add_scenario_options(p)
    p.add_argument("first", type=Path, help="a results JSON file or an output directory")
    p.add_argument("second", type=Path, help="the other one")
    p.set_defaults(handler=cmd_compare)


def cmd_paper(args: argparse.Namespace) -> int:
    """``ppf-tma paper``."""
    scenario = load_scenario_of(args)
    results_path = args.out / "results.json"
    if args.report_only:
        results = json.loads(results_path.read_text())
    else:
        with backend(args) as (executor, cache):
            results = run_paper_study(
                scenario,
                args.runs,
                args.seed,
                ablation=not args.no_ablation,
                baselines=not args.no_baselines,
                executor=executor,
                cache=cache,
            )
    report = write_paper_outputs(scenario, results, args.out, write_results=not args.report_only)
    print(f"wrote {report}")
    return 0


def _register_study(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "study",
        help="robust-TMA study: every filter under every noise on the paper's and random "
        "geometries, with a report",
    )
    p.add_argument("--runs", type=positive_int, default=DEFAULT_RUNS, help="runs per cell")
    p.add_argument(
        "--geometries",
        type=int,
        default=DEFAULT_GEOMETRIES,
        help="random geometries besides the paper's (presets.toml [geometries])",
    )
    p.add_argument("--geometry-seed", type=int, default=None, help="seed of the geometries")
    p.add_argument(
        "--filters", type=list_of(str), default=list(FILTER_NAMES), help="e.g. ppf,pf+student-t"
    )
    p.add_argument("--noise", type=list_of(str), default=list(NOISES), help=", ".join(NOISES))
    p.add_argument("--particles", type=list_of(positive_int), default=list(PARTICLES))
    p.add_argument(
        "--init-scans",
        type=list_of(init_scans_type),
        default=[1],
        help="initiation windows of every filter, e.g. 1,3 (one cell each; see run --init-scans)",
    )
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="study seed")
    p.add_argument("--workers", type=positive_int, default=None)
    add_cluster_options(p)
    p.add_argument("--chunk-runs", type=positive_int, default=None)
    p.add_argument("--out", type=Path, default=Path("out/study"))
    p.add_argument(
        "--report-only",
        action="store_true",
        help="rewrite report.md and the figures from OUT/results.json without running",
    )
    p.set_defaults(handler=cmd_study)


def cmd_study(args: argparse.Namespace) -> int:
    """``ppf-tma study``."""
    if args.geometries < 0:
        raise ValueError(f"--geometries must be >= 0, got {args.geometries}")
    if args.report_only:
        results = json.loads((args.out / "results.json").read_text())
    else:
        with backend(args) as (executor, cache):
            results = run_robust_study(
                runs=args.runs,
                geometries=args.geometries,
                seed=args.seed,
                filters=args.filters,
                noises=args.noise,
                particles=args.particles,
                chunk_runs=args.chunk_runs,
                geometry_seed=args.geometry_seed,
                executor=executor,
                cache=cache,
                init_scans=args.init_scans,
            )
    report = write_study_outputs(results, args.out, write_results=not args.report_only)
    print(f"{len(results['cells'])} cells x {results['runs']} runs in {results['seconds']:.0f} s")
    print(f"wrote {report}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """``ppf-tma compare``: 0 when two outputs hold the same numbers and reports."""
    problems = compare_outputs(args.first, args.second, load_scenario_of(args))
    for line in problems:
        print(f"ppf-tma compare: {line}")
    if not problems:
        print(f"{args.first} and {args.second}: identical numbers and reports (wall times aside)")
    return 1 if problems else 0
