"""Core subcommands of ``ppf-tma``: scenario, run, montecarlo, bench, params, and ``advise``
(:mod:`ppf_tma.advice_commands`), all without ROS."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from ppf_tma.advice_commands import register_advise
from ppf_tma.argtypes import (
    float_or_inf,
    list_of,
    positive_int,
    unit_fraction,
)
from ppf_tma.command_options import (
    BEARINGS_HELP,
    INIT_SCANS_HELP,
    add_filter_settings_options,
    add_scenario_options,
    add_study_options,
    backend,
    cell_spec,
    filter_choices,
    filter_name,
    filter_settings,
    init_scans_type,
    load_scenario_of,
    write_json,
)
from ppf_tma.core.advice_legs import CRITERIA
from ppf_tma.core.cells import BEARING_KINDS, GATED_FILTERS, PARTICLE_FILTERS
from ppf_tma.core.crlb import noise_bound, scenario_bound
from ppf_tma.core.models import GAUSSIAN_NOISE, BearingNoise
from ppf_tma.core.montecarlo import run_study
from ppf_tma.core.progress import Progress
from ppf_tma.core.sim_config import NOISES as NOISE_MODELS
from ppf_tma.interface.default_tracker import DEFAULT_FILTER
from ppf_tma.interface.params import (
    PARAMS_DOC,
    SCHEMAS,
    params_markdown,
    params_yaml,
    replace_table,
)
from ppf_tma.studies.advice_bench import advice_bench_table, run_advice_bench
from ppf_tma.studies.bench import bench_table, run_bench
from ppf_tma.studies.figures import plot_rms, plot_scenario
from ppf_tma.studies.robust_grid import filter_spelling
from ppf_tma.studies.scenario_text import describe_scenario
from ppf_tma.studies.tables import divergence_table, gated_table, nees_table

REPO_ROOT = Path(__file__).resolve().parents[1]


def bearing_kind(text: str) -> str:
    """One entry of ``--bearings``.

    :param text: the entry.
    """
    if text not in BEARING_KINDS:
        raise argparse.ArgumentTypeError(
            f"bearings must be one of {', '.join(BEARING_KINDS)}, got {text!r}"
        )
    return text


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the core subcommands.

    :param sub: the ``ppf-tma`` subparsers.
    """
    p = sub.add_parser("scenario", help="print a scenario preset; plot its top-down view")
    add_scenario_options(p)
    p.add_argument("--plot", type=Path, help="write the top-down view (paper Fig. 2a) as PNG")
    p.set_defaults(handler=cmd_scenario)

    p = sub.add_parser("run", help="run a filter on simulated bearings")
    add_scenario_options(p)
    add_study_options(p)
    p.add_argument(
        "--filter",
        type=filter_name,
        default=DEFAULT_FILTER,
        help=f"{filter_choices()} (default: default, the tracker as shipped)",
    )
    p.add_argument("--particles", type=positive_int, default=5000)
    add_filter_settings_options(p)
    p.add_argument("--noise", choices=NOISE_MODELS, default=GAUSSIAN_NOISE)
    p.add_argument(
        "--nu",
        type=float_or_inf,
        default=3.0,
        help="Student-t degrees of freedom (with --noise student-t)",
    )
    p.add_argument(
        "--outlier-fraction",
        type=unit_fraction,
        default=0.05,
        help="spurious bearings, uniform on the circle (with --noise contaminated)",
    )
    p.add_argument(
        "--detection-probability",
        type=unit_fraction,
        default=1.0,
        help="probability that a scan has a bearing (default 1)",
    )
    p.add_argument("--init-scans", type=init_scans_type, default=1, help=INIT_SCANS_HELP)
    p.add_argument("--bearings", choices=BEARING_KINDS, default="true", help=BEARINGS_HELP)
    p.add_argument("--runs", type=positive_int, default=1)
    p.add_argument("--json", type=Path, help="write the per-scan results as JSON")
    p.set_defaults(handler=cmd_run)

    p = sub.add_parser("montecarlo", help="divergence and RMS study over filters, N and nu")
    add_scenario_options(p)
    add_study_options(p)
    p.add_argument(
        "--filters",
        type=list_of(filter_name),
        default=["ppf", "pf"],
        help=f"comma-separated: {filter_choices()} (default: ppf,pf)",
    )
    p.add_argument(
        "--particles",
        type=list_of(positive_int),
        default=[2000, 5000],
        help="particle counts of the particle filters (the Kalman filters run once per noise)",
    )
    add_filter_settings_options(p, gate_list=True)
    p.add_argument("--nu", type=list_of(float_or_inf), default=[3.0, 5.0, 8.0, math.inf])
    p.add_argument(
        "--outlier-fraction",
        type=list_of(unit_fraction),
        default=[0.0],
        help="fractions of spurious bearings (Gaussian core), e.g. 0,0.05,0.1",
    )
    p.add_argument(
        "--detection-probability",
        type=list_of(unit_fraction),
        default=[1.0],
        help="detection probabilities, e.g. 1,0.8",
    )
    p.add_argument(
        "--init-scans",
        type=list_of(init_scans_type),
        default=[1],
        help="initiation windows, e.g. 1,3 (see run --init-scans)",
    )
    p.add_argument(
        "--bearings",
        type=list_of(bearing_kind),
        default=["true"],
        help=f"comma-separated, one cell each: {', '.join(BEARING_KINDS)}; {BEARINGS_HELP}",
    )
    p.add_argument("--runs", type=positive_int, default=500)
    p.add_argument("--json", type=Path, help="write the results as JSON")
    p.add_argument("--plot", type=Path, help="plot the RMS error of every cell (PNG)")
    p.set_defaults(handler=cmd_montecarlo)

    register_advise(sub)

    p = sub.add_parser("bench", help="ms per filter step against a plain-numpy bootstrap PF")
    p.add_argument("--particles", type=list_of(positive_int), default=[2000, 5000, 10000, 20000])
    p.add_argument(
        "--advice",
        action="store_true",
        help="time one leg advice (--contacts x --courses) against the CRLB recursion instead",
    )
    p.add_argument(
        "--contacts",
        type=list_of(positive_int),
        default=[1, 3, 10],
        help="contacts of each advice (with --advice; default 1,3,10)",
    )
    p.add_argument(
        "--courses",
        type=list_of(positive_int),
        default=[12, 36],
        help="courses of the grid (with --advice; default 12,36)",
    )
    p.add_argument(
        "--criterion",
        choices=CRITERIA,
        default=CRITERIA[0],
        help=f"the advice's criterion (with --advice; default {CRITERIA[0]})",
    )
    p.add_argument("--repeats", type=positive_int, default=9)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path)
    p.set_defaults(handler=cmd_bench)

    p = sub.add_parser(
        "params", help="print a node's parameters (YAML or Markdown), or rewrite the shipped files"
    )
    p.add_argument("node", nargs="?", choices=sorted(SCHEMAS), help="tracker or sim")
    p.add_argument("--format", choices=("yaml", "markdown"), default="yaml")
    p.add_argument(
        "--write",
        action="store_true",
        help="rewrite config/*.yaml and the parameter tables of docs/ros.md from the schemas",
    )
    p.set_defaults(handler=cmd_params)


def cmd_scenario(args: argparse.Namespace) -> int:
    """``ppf-tma scenario``."""
    scenario = load_scenario_of(args)
    print(describe_scenario(scenario))
    bound = scenario_bound(scenario)
    print(
        f"CRLB (RMS position, Gaussian sigma): first {bound[0]:.0f} m, "
        f"max {bound.max():.0f} m, final {bound[-1]:.0f} m"
    )
    others = {
        "student-t ν=3": BearingNoise(scenario.bearing_sigma_rad, 3.0),
        "5 % spurious": BearingNoise(scenario.bearing_sigma_rad, math.inf, 0.05),
        "10 % spurious": BearingNoise(scenario.bearing_sigma_rad, math.inf, 0.10),
        "pd 0.8": BearingNoise(scenario.bearing_sigma_rad, math.inf, 0.0, 0.8),
    }
    finals = ", ".join(f"{k} {noise_bound(scenario, n)[-1]:.0f} m" for k, n in others.items())
    print(f"final CRLB of other noises: {finals}")
    if args.plot:
        print(f"wrote {plot_scenario(scenario, args.plot)}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """``ppf-tma run``: one run in detail, or a batch of runs summarised."""
    scenario = load_scenario_of(args)
    bearing_noise = BearingNoise.named(
        args.noise, scenario.bearing_sigma_rad, args.nu, args.outlier_fraction
    )
    spec = cell_spec(
        args.filter,
        args.particles,
        bearing_noise.nu,
        args.ppf_variant,
        bearing_noise.outlier_fraction,
        args.detection_probability,
        args.init_scans,
        args.bearings,
        **filter_settings(args),
    )
    start = time.perf_counter()
    with backend(args) as (executor, cache):
        (result,) = run_study(
            scenario,
            [spec],
            args.runs,
            args.seed,
            chunk_runs=args.chunk_runs,
            with_nees=True,
            executor=executor,
            cache=cache,
        )
    elapsed = time.perf_counter() - start
    bound = scenario_bound(scenario)  # Gaussian sigma (the results' top-level crlb_m)
    noise_crlb = result.crlb_m if result.crlb_m is not None else bound
    rms = result.rms_m
    noise = spec.noise_label.replace("ν", "nu").replace(" ", "_").replace("_nu", " nu")
    count = f" N={spec.particles}" if spec.is_particle_filter else ""
    print(f"{spec.label}{count} noise={noise} runs={args.runs} seed={args.seed}")
    print(f"{'t (s)':>7} {'RMS err (m)':>12} {'CRLB (m)':>9} {'Gaussian CRLB (m)':>18}")
    rows = list(range(0, scenario.scans, 4 if scenario.scans > 20 else 1))
    if rows[-1] != scenario.scans - 1:
        rows.append(scenario.scans - 1)
    for k in rows:
        print(
            f"{scenario.scan_times[k]:7.0f} {rms[k]:12.1f} {noise_crlb[k]:9.1f} {bound[k]:18.1f}"
        )
    summary = {**result.summary(), **result.nees_summary()}
    print(
        f"final RMS error {summary['final_rms_m']:.1f} m (CRLB of the noise "
        f"{noise_crlb[-1]:.1f} m, Gaussian {bound[-1]:.1f} m), "
        + (f"MAP particle {summary['map_final_rms_m']:.1f} m; " if spec.is_particle_filter else "")
        + "diverged "
        f"{int(result.diverged.sum())}/{result.runs} ({result.divergence_pct:.1f} %); "
        + (f"gated {result.gated_total} bearings; " if spec.gates else "")
        + (
            f"NEES over the last third mean {summary['nees_mean']:.3g}, median "
            f"{summary['nees_median']:.3g}; "
            if summary["nees_mean"] is not None
            else ""
        )
        + f"{elapsed:.2f} s"
    )
    if args.json:
        write_json(
            args.json,
            {
                "cells": [summary],
                "crlb_m": bound.tolist(),
                "scenario": scenario.summary(),
                "seed": args.seed,
            },
        )
    return 0


def _cell_options(text: str, args: argparse.Namespace) -> list[tuple[float, int, int]]:
    """The (gate, particles, init_scans) of a ``--filters`` entry's cells: the command's
    lists, or the entry's own value where its spelling gives one (``default``: one cell)."""
    spelling = filter_spelling(text)
    if spelling is None:
        return [(0.0, 0, 1)]
    name = spelling.filter
    gates = spelling.values("gate_sigma", args.gate_sigma if name in GATED_FILTERS else [0.0])
    counts = args.particles if name in PARTICLE_FILTERS else [0]
    windows = spelling.values("init_scans", args.init_scans)
    return [(float(g), n, m) for g in gates for n in counts for m in windows]


def cmd_montecarlo(args: argparse.Namespace) -> int:
    """``ppf-tma montecarlo``."""
    scenario = load_scenario_of(args)
    specs = list(
        dict.fromkeys(  # one Kalman cell per condition, whatever the particle counts
            cell_spec(f, n, nu, args.ppf_variant, eps, pd, m, b, **filter_settings(args, gate))
            for f in args.filters
            for gate, n, m in _cell_options(f, args)
            for nu in args.nu
            for eps in args.outlier_fraction
            for pd in args.detection_probability
            for b in args.bearings
            if eps == 0.0 or math.isinf(nu)
        )
    )  # a default cell ignores the particles, gates and windows
    progress = Progress(len(specs) * args.runs)
    start = time.perf_counter()
    with backend(args) as (executor, cache):
        results = run_study(
            scenario,
            specs,
            args.runs,
            args.seed,
            chunk_runs=args.chunk_runs,
            progress=progress.advance,
            with_nees=True,
            executor=executor,
            cache=cache,
        )
    elapsed = time.perf_counter() - start
    summaries = [{**r.summary(), **r.nees_summary()} for r in results]
    print(divergence_table(summaries))
    for table in (gated_table(summaries), nees_table(summaries)):
        if table:
            print("\n" + table)
    print(f"\n{len(specs)} cells x {args.runs} runs in {elapsed:.1f} s")
    bound = scenario_bound(scenario)
    if args.json:
        write_json(
            args.json,
            {
                "cells": [r.summary(detail=True) for r in results],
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


def cmd_bench(args: argparse.Namespace) -> int:
    """``ppf-tma bench``."""
    if args.advice:
        rows = run_advice_bench(
            args.contacts, args.courses, repeats=max(args.repeats, 5), criterion=args.criterion
        )
        print(advice_bench_table(rows))
    else:
        rows = run_bench(args.particles, args.repeats, args.seed)
        print(bench_table(rows))
    if args.json:
        write_json(
            args.json, {"rows": rows, "python": sys.version.split()[0], "numpy": np.__version__}
        )
    return 0


def cmd_params(args: argparse.Namespace) -> int:
    """``ppf-tma params``: the generated parameter file or table of a node, or ``--write``."""
    if args.write:
        doc = REPO_ROOT / PARAMS_DOC
        text = doc.read_text()
        for name, schema in SCHEMAS.items():
            path = REPO_ROOT / "config" / f"{name}.yaml"
            path.write_text(params_yaml(schema))
            print(f"wrote {path}")
            text = replace_table(text, schema)
        doc.write_text(text)
        print(f"wrote {doc}")
        return 0
    if args.node is None:
        raise ValueError("name a node (tracker or sim), or give --write")
    schema = SCHEMAS[args.node]
    print(params_yaml(schema) if args.format == "yaml" else params_markdown(schema))
    return 0
