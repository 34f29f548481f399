"""Study subcommands of ``ppf-tma``: paper, study, compare (no ROS)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from ppf_tma.argtypes import (
    add_rtol_option,
    list_of,
    nonnegative_float,
    nonnegative_int,
    positive_float,
    positive_int,
)
from ppf_tma.command_options import (
    add_cluster_options,
    add_filter_settings_options,
    add_scenario_options,
    backend,
    filter_choices,
    filter_name,
    init_scans_type,
    load_scenario_of,
)
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.scenario import TARGET_MOTIONS
from ppf_tma.core.tolerance import STUDY_RTOL
from ppf_tma.interface.default_tracker import DEFAULT_FILTER
from ppf_tma.studies.advice_conditions import PRIOR_MODES as ADVICE_PRIOR_MODES
from ppf_tma.studies.advice_report import write_advice_outputs
from ppf_tma.studies.advice_study import DEFAULT_GEOMETRIES as ADVICE_GEOMETRIES
from ppf_tma.studies.advice_study import DEFAULT_RUNS as ADVICE_RUNS
from ppf_tma.studies.advice_study import DEFAULT_SEED as ADVICE_SEED
from ppf_tma.studies.advice_study import run_advice_study
from ppf_tma.studies.compare import NEES_LIMIT, TIMING_KEYS, compare
from ppf_tma.studies.paper import run_paper_study, write_paper_outputs
from ppf_tma.studies.quality_study import DEFAULT_GEOMETRIES as QUALITY_GEOMETRIES
from ppf_tma.studies.quality_study import DEFAULT_RUNS as QUALITY_RUNS
from ppf_tma.studies.quality_study import DEFAULT_SEED as QUALITY_SEED
from ppf_tma.studies.quality_study import run_quality_study, write_quality_outputs
from ppf_tma.studies.robust import run_robust_study, write_study_outputs
from ppf_tma.studies.robust_grid import (
    DEFAULT_GEOMETRIES,
    DEFAULT_RUNS,
    DEFAULT_SEED,
    FILTER_NAMES,
    NOISES,
    OPTIONAL_NOISES,
    PARTICLES,
)
from ppf_tma.studies.towed_report import write_towed_outputs
from ppf_tma.studies.towed_study import DEFAULT_GEOMETRIES as TOWED_GEOMETRIES
from ppf_tma.studies.towed_study import DEFAULT_NOISES as TOWED_NOISES
from ppf_tma.studies.towed_study import DEFAULT_RUNS as TOWED_RUNS
from ppf_tma.studies.towed_study import DEFAULT_SEED as TOWED_SEED
from ppf_tma.studies.towed_study import NOISES as NOISES_OF_TOWED
from ppf_tma.studies.towed_study import TURNS_DEG, run_towed_study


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
    _add_report_only(p, figures=True)
    p.set_defaults(handler=cmd_paper)

    _register_study(sub)
    _register_quality_study(sub)
    _register_advice_study(sub)
    _register_towed_study(sub)

    p = sub.add_parser(
        "compare",
        help="check that two runs of a study, montecarlo or paper gave the same numbers and "
        "reports (wall times aside)",
        description="Compare two outputs byte for byte without their wall-time fields ("
        + ", ".join(sorted(TIMING_KEYS))
        + "); reports are compared regenerated with every timing set to 0.  Byte identity "
        "holds on one CPU kind with one numpy/OpenBLAS build; between CPUs (AVX2, AVX-512) "
        "use --rtol.  Exit 0 when they agree, 1 when not.",
    )
    add_scenario_options(p)
    p.add_argument("first", type=Path, help="a results JSON file or an output directory")
    p.add_argument("second", type=Path, help="the other one")
    add_rtol_option(
        p,
        STUDY_RTOL,
        "compare the numbers, not the bytes: integers, strings and nulls equal, floats "
        f"within R relative (default R: {STUDY_RTOL:g}), a NEES beyond {NEES_LIMIT:g} only as "
        "beyond it; reports that differ are then noted, not failed (default: byte for byte)",
    )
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


def _add_report_only(p: argparse.ArgumentParser, figures: bool) -> None:
    """A study's ``--report-only``: its report written again from ``OUT/results.json``.

    :param p: the study's parser.
    :param figures: the study draws figures too (they are drawn again).
    """
    what = "report.md and the figures" if figures else "report.md"
    p.add_argument(
        "--report-only",
        action="store_true",
        help=f"rewrite {what} from OUT/results.json without running",
    )


def _add_size(
    p: argparse.ArgumentParser,
    runs: int,
    runs_per: str,
    geometries: int,
    besides: str = "the paper's",
    seed: bool = True,
) -> None:
    """A study's size: ``--runs`` (per cell, geometry or start), ``--geometries`` (the random
    ones, >= 0) and, with *seed*, ``--geometry-seed``.

    :param p: the study's parser.
    :param runs: the study's runs per *runs_per*.
    :param runs_per: what a run count is of (the help text).
    :param geometries: the study's number of random geometries.
    :param besides: what the study runs besides them (the help text).
    :param seed: also take ``--geometry-seed``.
    """
    p.add_argument("--runs", type=positive_int, default=runs, help=f"runs per {runs_per}")
    p.add_argument(
        "--geometries",
        type=nonnegative_int,
        default=geometries,
        help=f"random geometries besides {besides} (presets.toml [geometries])",
    )
    if seed:
        p.add_argument("--geometry-seed", type=int, default=None, help="seed of the geometries")


def _register_study(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "study",
        help="robust-TMA study: every filter under every noise on the paper's and random "
        "geometries, with a report",
    )
    _add_size(p, DEFAULT_RUNS, "cell", DEFAULT_GEOMETRIES)
    p.add_argument(
        "--target-motions",
        type=list_of(target_motion),
        default=None,
        help="run only the random geometries whose target moves so, comma-separated: "
        f"{', '.join(TARGET_MOTIONS)} (default: every geometry; the paper's scenario always "
        "runs; a geometry keeps its runs whatever the selection)",
    )
    p.add_argument(
        "--target-turn-rate",
        type=positive_float,
        default=None,
        metavar="DEG_S",
        help="the turning geometries' target turn rate, deg/s (default: presets.toml's "
        "target_turn_rate_deg_s, 0.5); the same seeds draw the same numbers, but a geometry "
        "whose bound then exceeds its limit is drawn again, so the turning geometries differ",
    )
    p.add_argument(
        "--filters",
        type=list_of(filter_name),
        default=list(FILTER_NAMES),
        help=f"comma-separated: {filter_choices()} (default: {','.join(FILTER_NAMES)})",
    )
    add_filter_settings_options(p, gate_list=True)
    p.add_argument(
        "--noise",
        type=list_of(str),
        default=list(NOISES),
        help=", ".join(NOISES)
        + " (the default: all of them); also "
        + ", ".join(OPTIONAL_NOISES)
        + " (a towed array's cone angles, the left/right ambiguity resolved by each "
        "geometry's ownship turn)",
    )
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
    _add_report_only(p, figures=True)
    p.set_defaults(handler=cmd_study)


def cmd_study(args: argparse.Namespace) -> int:
    """``ppf-tma study``."""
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
                gate_sigmas=args.gate_sigma,
                filter_settings=_changed_settings(args),
                init_scans=args.init_scans,
                target_motions=args.target_motions,
                target_turn_rate_deg_s=args.target_turn_rate,
            )
    report = write_study_outputs(results, args.out, write_results=not args.report_only)
    print(f"{len(results['cells'])} cells x {results['runs']} runs in {results['seconds']:.0f} s")
    print(f"wrote {report}")
    return 0


def target_motion(text: str) -> str:
    """One of :data:`~ppf_tma.core.scenario.TARGET_MOTIONS` (``--target-motions``)."""
    if text not in TARGET_MOTIONS:
        raise argparse.ArgumentTypeError(
            f"expected one of {', '.join(TARGET_MOTIONS)}, got {text!r}"
        )
    return text


def _changed_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The filter settings of the study's options that differ from the cells' defaults (so a
    default study's results stay as they were)."""
    defaults = CellSpec("ekf", 0)
    given = {
        "likelihood_nu": args.likelihood_nu,
        "gate_max_consecutive": args.gate_max_consecutive,
        "gate_guard": args.gate_guard,
    }
    return {k: v for k, v in given.items() if getattr(defaults, k) != v}


def _register_quality_study(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "quality-study",
        help="what the solution-quality states mean: each state's actual range errors against "
        "its sigma, on the paper's and random geometries (docs/quality)",
    )
    _add_size(p, QUALITY_RUNS, "geometry", QUALITY_GEOMETRIES, seed=False)
    p.add_argument("--seed", type=int, default=QUALITY_SEED, help="study seed")
    p.add_argument("--out", type=Path, default=Path("out/quality"))
    p.set_defaults(handler=cmd_quality_study)


def cmd_quality_study(args: argparse.Namespace) -> int:
    """``ppf-tma quality-study``."""
    results = run_quality_study(args.runs, args.geometries, args.seed)
    report = write_quality_outputs(results, args.out)
    print(f"{results['geometries']} geometries x {args.runs} runs in {results['seconds']:.0f} s")
    print(f"wrote {report}")
    return 0


def _register_advice_study(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "advise-study",
        help="leg advice validated: fly every candidate leg on the paper's start and random "
        "geometries, the advised leg's final RMS against the best and the median (docs/advice)",
    )
    _add_size(p, ADVICE_RUNS, "start", ADVICE_GEOMETRIES, besides="the paper's start")
    p.add_argument("--seed", type=int, default=ADVICE_SEED, help="study seed")
    p.add_argument("--workers", type=positive_int, default=1, help="processes (default 1)")
    p.add_argument(
        "--prior",
        choices=ADVICE_PRIOR_MODES,
        default=ADVICE_PRIOR_MODES[0],
        help="each run's prior range: drawn per run about the truth (default), or fixed, the "
        "scenario's one prior on every run (the study before the draw)",
    )
    p.add_argument(
        "--no-late-turn",
        dest="late_turn",
        action="store_false",
        help="skip the condition whose target turns after the advice",
    )
    p.add_argument("--out", type=Path, default=Path("out/advice"))
    p.set_defaults(handler=cmd_advice_study)


def cmd_advice_study(args: argparse.Namespace) -> int:
    """``ppf-tma advise-study``."""
    results = run_advice_study(
        args.runs,
        args.geometries,
        args.seed,
        args.workers,
        args.geometry_seed,
        args.prior,
        args.late_turn,
    )
    report = write_advice_outputs(results, args.out)
    default = results["summary"][results["default_variant"]]
    paper = results["paper"]["advised"][results["default_variant"]]
    print(
        f"paper's start: advised {paper['over_best']:.2f} x best, {paper['over_median']:.2f} x "
        f"median; geometries meeting both goals: {default['meets_both']['count']} of "
        f"{default['geometries']} ({default['attainable']} attainable)"
    )
    late = results.get("late_turn")
    if late:
        turned = late["summary"][results["default_variant"]]
        print(
            f"target turning after the advice: {turned['meets_both']['count']} of "
            f"{turned['geometries']} geometries meet both goals"
        )
    print(f"{results['geometries'] + 1} starts x {args.runs} runs in {results['seconds']:.0f} s")
    print(f"wrote {report}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """``ppf-tma compare``: 0 when two outputs hold the same numbers and reports."""
    found = compare(args.first, args.second, load_scenario_of(args), args.rtol)
    for line in found.problems:
        print(f"ppf-tma compare: {line}")
    for line in found.notes:
        print(f"ppf-tma compare: note: {line}")
    if not found.problems:
        agree = (
            "identical numbers and reports"
            if args.rtol == 0
            else f"the same numbers within --rtol {args.rtol:g}"
        )
        print(f"{args.first} and {args.second}: {agree} (wall times aside)")
    return 1 if found.problems else 0


def _register_towed_study(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "towed-study",
        help="towed arrays: the correct-side rate and the scans to resolution of the "
        "left/right ambiguity against the ownship's turn size, the final RMS against the "
        "side-known bound and the paired divergence (docs/towed)",
    )
    p.add_argument(
        "--geometries", type=positive_int, default=TOWED_GEOMETRIES, help="per turn size"
    )
    p.add_argument("--runs", type=positive_int, default=TOWED_RUNS, help="runs per geometry")
    p.add_argument("--seed", type=int, default=TOWED_SEED, help="study seed")
    p.add_argument(
        "--turns",
        type=list_of(nonnegative_float),
        default=list(TURNS_DEG),
        metavar="DEG,...",
        help="turn sizes, degrees (0: a straight leg; default "
        + ",".join(f"{t:g}" for t in TURNS_DEG)
        + ")",
    )
    p.add_argument(
        "--filter",
        default=DEFAULT_FILTER,
        help="the tracker's filter: default (as shipped) or a spelling, e.g. ekf+student-t:gate=4",
    )
    p.add_argument(
        "--noises",
        type=list_of(towed_noise),
        default=list(TOWED_NOISES),
        metavar="NOISE,...",
        help=f"noise conditions: {', '.join(NOISES_OF_TOWED)} (default {','.join(TOWED_NOISES)})",
    )
    p.add_argument("--workers", type=positive_int, default=1, help="worker processes")
    p.add_argument("--out", type=Path, default=Path("out/towed"))
    _add_report_only(p, figures=False)
    p.set_defaults(handler=cmd_towed_study)


def towed_noise(text: str) -> str:
    """One of the towed study's noise conditions (``--noises``)."""
    if text not in NOISES_OF_TOWED:
        raise argparse.ArgumentTypeError(
            f"expected one of {', '.join(NOISES_OF_TOWED)}, got {text!r}"
        )
    return text


def cmd_towed_study(args: argparse.Namespace) -> int:
    """``ppf-tma towed-study``."""
    if args.report_only:
        results = json.loads((args.out / "results.json").read_text())
    else:
        results = run_towed_study(
            args.geometries,
            args.runs,
            args.seed,
            args.turns,
            args.filter,
            args.workers,
            args.noises,
        )
    report = write_towed_outputs(results, args.out)
    print(
        f"{len(results['cells'])} cells (noises x turn sizes) x {results['geometries']} "
        f"geometries x {results['runs']} runs in {results['seconds']:.0f} s"
    )
    print(f"wrote {report}")
    return 0
