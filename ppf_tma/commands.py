"""Core subcommands of ``ppf-tma``: scenario, run, montecarlo, paper, bench, params (no ROS)."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ppf_tma.argtypes import float_or_inf, list_of, positive_int
from ppf_tma.core.chunk_cache import ChunkCache
from ppf_tma.core.crlb import scenario_bound
from ppf_tma.core.executors import Executor, make_executor
from ppf_tma.core.filters import FILTERS
from ppf_tma.core.montecarlo import CellSpec, run_study
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.progress import Progress
from ppf_tma.core.scenario import Scenario
from ppf_tma.core.sim_config import NOISES as NOISE_MODELS
from ppf_tma.interface.params import SCHEMAS, params_markdown, params_yaml, replace_table
from ppf_tma.studies.bench import bench_table, run_bench
from ppf_tma.studies.compare import TIMING_KEYS, compare_outputs
from ppf_tma.studies.figures import plot_rms, plot_scenario
from ppf_tma.studies.paper import run_paper_study, write_paper_outputs
from ppf_tma.studies.robust import run_robust_study, write_study_outputs
from ppf_tma.studies.robust_grid import (
    DEFAULT_GEOMETRIES,
    DEFAULT_RUNS,
    DEFAULT_SEED,
    FILTER_NAMES,
    NOISES,
    PARTICLES,
    parse_filter,
)
from ppf_tma.studies.scenario_text import describe_scenario
from ppf_tma.studies.tables import divergence_table

REPO_ROOT = Path(__file__).resolve().parents[1]


def _filter_name(text: str) -> str:
    """A filter, optionally with a likelihood: ``ekf``, ``ppf``, ``pf+student-t``."""
    name = text.partition("+")[0]
    if name not in FILTERS:
        raise argparse.ArgumentTypeError(
            f"filter must be one of {', '.join(FILTERS)} (pf and ppf may add +student-t), "
            f"got {text!r}"
        )
    try:
        parse_filter(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _fraction(text: str) -> float:
    value = float_or_inf(text) if text.strip() not in ("0", "0.0") else 0.0
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text!r}")
    return value


def _spec(
    filter_text: str,
    particles: int,
    nu: float,
    variant: str,
    outlier_fraction: float = 0.0,
    detection_probability: float = 1.0,
) -> CellSpec:
    name, likelihood = parse_filter(filter_text)
    return CellSpec(
        name,
        particles if name in ("pf", "ppf") else 0,
        nu,
        variant,
        likelihood=likelihood,
        outlier_fraction=outlier_fraction,
        detection_probability=detection_probability,
    )


def _add_scenario_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="paper", help="scenario preset (default: paper)")
    parser.add_argument(
        "--presets-file",
        type=Path,
        default=None,
        help="TOML file of presets (default: the package's)",
    )


def _add_cluster_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="run the chunks on this dask.distributed scheduler, e.g. "
        "tcp://scheduler.example.org:8786 (default: a local process pool)",
    )
    parser.add_argument(
        "--cache",
        metavar="DIR",
        type=Path,
        default=None,
        help="keep every finished chunk in DIR and reuse the ones there: a killed study "
        "rerun with the same options computes only what is missing",
    )


@contextmanager
def _backend(args: argparse.Namespace) -> Iterator[tuple[Executor, ChunkCache | None]]:
    """The executor (local pool or Dask) and the chunk cache the options ask for; logs the
    cluster on entry and what the cache did on exit."""
    with make_executor(args.workers, args.scheduler) as executor:
        if args.scheduler is not None:
            print(f"ppf-tma {args.command}: {executor.describe()}", file=sys.stderr)
        cache = ChunkCache(args.cache) if args.cache is not None else None
        try:
            yield executor, cache
        finally:
            if cache is not None:
                print(
                    f"ppf-tma {args.command}: cache {args.cache}: {cache.stats.text()}",
                    file=sys.stderr,
                )


def _add_study_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, default=1, help="study seed (default: 1)")
    parser.add_argument(
        "--workers", type=positive_int, default=None, help="worker processes (default: all cores)"
    )
    _add_cluster_options(parser)
    parser.add_argument(
        "--chunk-runs",
        type=positive_int,
        default=None,
        help="runs batched per chunk (default: by a 256 MB budget)",
    )
    parser.add_argument(
        "--ppf-variant",
        default="default",
        help="PPF variant: default, map, transition, max_entropy_init, alg1 "
        "(alg1 = literal Algorithm 1)",
    )


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the core subcommands.

    :param sub: the ``ppf-tma`` subparsers.
    """
    p = sub.add_parser("scenario", help="print a scenario preset; plot its top-down view")
    _add_scenario_options(p)
    p.add_argument("--plot", type=Path, help="write the top-down view (paper Fig. 2a) as PNG")
    p.set_defaults(handler=cmd_scenario)

    p = sub.add_parser("run", help="run a filter on simulated bearings")
    _add_scenario_options(p)
    _add_study_options(p)
    p.add_argument("--filter", type=_filter_name, default="ppf")
    p.add_argument("--particles", type=positive_int, default=5000)
    p.add_argument("--noise", choices=NOISE_MODELS, default="gaussian")
    p.add_argument(
        "--nu",
        type=float_or_inf,
        default=3.0,
        help="Student-t degrees of freedom (with --noise student-t)",
    )
    p.add_argument(
        "--outlier-fraction",
        type=_fraction,
        default=0.05,
        help="spurious bearings, uniform on the circle (with --noise contaminated)",
    )
    p.add_argument(
        "--detection-probability",
        type=_fraction,
        default=1.0,
        help="probability that a scan has a bearing (default 1)",
    )
    p.add_argument("--runs", type=positive_int, default=1)
    p.add_argument("--json", type=Path, help="write the per-scan results as JSON")
    p.set_defaults(handler=cmd_run)

    p = sub.add_parser("montecarlo", help="divergence and RMS study over filters, N and nu")
    _add_scenario_options(p)
    _add_study_options(p)
    p.add_argument("--filters", type=list_of(_filter_name), default=["ppf", "pf"])
    p.add_argument("--particles", type=list_of(positive_int), default=[2000, 5000])
    p.add_argument("--nu", type=list_of(float_or_inf), default=[3.0, 5.0, 8.0, math.inf])
    p.add_argument(
        "--outlier-fraction",
        type=list_of(_fraction),
        default=[0.0],
        help="fractions of spurious bearings (Gaussian core), e.g. 0,0.05,0.1",
    )
    p.add_argument(
        "--detection-probability",
        type=list_of(_fraction),
        default=[1.0],
        help="detection probabilities, e.g. 1,0.8",
    )
    p.add_argument("--runs", type=positive_int, default=500)
    p.add_argument("--json", type=Path, help="write the results as JSON")
    p.add_argument("--plot", type=Path, help="plot the RMS error of every cell (PNG)")
    p.set_defaults(handler=cmd_montecarlo)

    p = sub.add_parser("paper", help="reproduce the paper's Table 1 and Fig. 2 with a report")
    _add_scenario_options(p)
    p.add_argument("--runs", type=positive_int, default=500)
    p.add_argument("--out", type=Path, default=Path("out/paper"))
    p.add_argument("--seed", type=int, default=2019)
    p.add_argument("--workers", type=positive_int, default=None)
    _add_cluster_options(p)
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

    p = sub.add_parser("bench", help="ms per filter step against a plain-numpy bootstrap PF")
    p.add_argument("--particles", type=list_of(positive_int), default=[2000, 5000, 10000, 20000])
    p.add_argument("--repeats", type=positive_int, default=9)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path)
    p.set_defaults(handler=cmd_bench)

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
    _add_scenario_options(p)
    p.add_argument("first", type=Path, help="a results JSON file or an output directory")
    p.add_argument("second", type=Path, help="the other one")
    p.set_defaults(handler=cmd_compare)

    p = sub.add_parser(
        "params", help="print a node's parameters (YAML or Markdown), or rewrite the shipped files"
    )
    p.add_argument("node", nargs="?", choices=sorted(SCHEMAS), help="tracker or sim")
    p.add_argument("--format", choices=("yaml", "markdown"), default="yaml")
    p.add_argument(
        "--write",
        action="store_true",
        help="rewrite config/*.yaml and the README's parameter tables from the schemas",
    )
    p.set_defaults(handler=cmd_params)


def _load(args: argparse.Namespace) -> Scenario:
    return load_scenario(args.preset, args.presets_file)


def _write_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {path}")


def cmd_scenario(args: argparse.Namespace) -> int:
    """``ppf-tma scenario``."""
    scenario = _load(args)
    print(describe_scenario(scenario))
    bound = scenario_bound(scenario)
    print(
        f"CRLB (RMS position, Gaussian sigma): first {bound[0]:.0f} m, "
        f"max {bound.max():.0f} m, final {bound[-1]:.0f} m"
    )
    if args.plot:
        print(f"wrote {plot_scenario(scenario, args.plot)}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """``ppf-tma run``: one run in detail, or a batch of runs summarised."""
    scenario = _load(args)
    nu = args.nu if args.noise == "student-t" else math.inf
    outliers = args.outlier_fraction if args.noise == "contaminated" else 0.0
    spec = _spec(
        args.filter, args.particles, nu, args.ppf_variant, outliers, args.detection_probability
    )
    start = time.perf_counter()
    with _backend(args) as (executor, cache):
        (result,) = run_study(
            scenario,
            [spec],
            args.runs,
            args.seed,
            chunk_runs=args.chunk_runs,
            executor=executor,
            cache=cache,
        )
    elapsed = time.perf_counter() - start
    bound = scenario_bound(scenario)
    rms = result.rms_m
    noise = spec.noise_label.replace("ν", "nu").replace(" ", "_").replace("_nu", " nu")
    print(f"{spec.label} N={spec.particles} noise={noise} runs={args.runs} seed={args.seed}")
    print(f"{'t (s)':>7} {'RMS err (m)':>12} {'CRLB (m)':>9}")
    for k in range(0, scenario.scans, 4 if scenario.scans > 20 else 1):
        print(f"{scenario.scan_times[k]:7.0f} {rms[k]:12.1f} {bound[k]:9.1f}")
    if (scenario.scans - 1) % 4:
        print(f"{scenario.scan_times[-1]:7.0f} {rms[-1]:12.1f} {bound[-1]:9.1f}")
    summary = result.summary()
    print(
        f"final RMS error {summary['final_rms_m']:.1f} m (CRLB {bound[-1]:.1f} m), "
        f"MAP particle {summary['map_final_rms_m']:.1f} m; diverged "
        f"{int(result.diverged.sum())}/{result.runs} ({result.divergence_pct:.1f} %); "
        f"{elapsed:.2f} s"
    )
    if args.json:
        _write_json(
            args.json,
            {
                "cells": [summary],
                "crlb_m": bound.tolist(),
                "scenario": scenario.summary(),
                "seed": args.seed,
            },
        )
    return 0


def cmd_montecarlo(args: argparse.Namespace) -> int:
    """``ppf-tma montecarlo``."""
    scenario = _load(args)
    specs = [
        _spec(f, n, nu, args.ppf_variant, eps, pd)
        for f in args.filters
        for n in args.particles
        for nu in args.nu
        for eps in args.outlier_fraction
        for pd in args.detection_probability
        if eps == 0.0 or math.isinf(nu)
    ]
    progress = Progress(len(specs) * args.runs)
    start = time.perf_counter()
    with _backend(args) as (executor, cache):
        results = run_study(
            scenario,
            specs,
            args.runs,
            args.seed,
            chunk_runs=args.chunk_runs,
            progress=progress.advance,
            executor=executor,
            cache=cache,
        )
    elapsed = time.perf_counter() - start
    print(divergence_table([r.summary() for r in results]))
    print(f"\n{len(specs)} cells x {args.runs} runs in {elapsed:.1f} s")
    bound = scenario_bound(scenario)
    if args.json:
        _write_json(
            args.json,
            {
                "cells": [r.summary() for r in results],
                "crlb_m": bound.tolist(),
                "scenario": scenario.summary(),
                "seed": args.seed,
                "seconds": elapsed,
            },
        )
    if args.plot:
        curves = {
            f"{r.spec.label} N={r.spec.particles} {r.spec.noise_label}": r.rms_m.tolist()
            for r in results
        }
        print(f"wrote {plot_rms(scenario.scan_times, curves, bound.tolist(), args.plot)}")
    return 0


def cmd_paper(args: argparse.Namespace) -> int:
    """``ppf-tma paper``."""
    scenario = _load(args)
    results_path = args.out / "results.json"
    if args.report_only:
        results = json.loads(results_path.read_text())
    else:
        with _backend(args) as (executor, cache):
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


def cmd_bench(args: argparse.Namespace) -> int:
    """``ppf-tma bench``."""
    rows = run_bench(args.particles, args.repeats, args.seed)
    print(bench_table(rows))
    if args.json:
        _write_json(
            args.json, {"rows": rows, "python": sys.version.split()[0], "numpy": np.__version__}
        )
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
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="study seed")
    p.add_argument("--workers", type=positive_int, default=None)
    _add_cluster_options(p)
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
        with _backend(args) as (executor, cache):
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
            )
    report = write_study_outputs(results, args.out, write_results=not args.report_only)
    print(f"{len(results['cells'])} cells x {results['runs']} runs in {results['seconds']:.0f} s")
    print(f"wrote {report}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """``ppf-tma compare``: 0 when two outputs hold the same numbers and reports."""
    problems = compare_outputs(args.first, args.second, _load(args))
    for line in problems:
        print(f"ppf-tma compare: {line}")
    if not problems:
        print(f"{args.first} and {args.second}: identical numbers and reports (wall times aside)")
    return 1 if problems else 0


def cmd_params(args: argparse.Namespace) -> int:
    """``ppf-tma params``: the generated parameter file or table of a node, or ``--write``."""
    if args.write:
        readme = REPO_ROOT / "README.md"
        text = readme.read_text()
        for name, schema in SCHEMAS.items():
            path = REPO_ROOT / "config" / f"{name}.yaml"
            path.write_text(params_yaml(schema))
            print(f"wrote {path}")
            text = replace_table(text, schema)
        readme.write_text(text)
        print(f"wrote {readme}")
        return 0
    if args.node is None:
        raise ValueError("name a node (tracker or sim), or give --write")
    schema = SCHEMAS[args.node]
    print(params_yaml(schema) if args.format == "yaml" else params_markdown(schema))
    return 0
