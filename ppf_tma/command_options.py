"""Options and helpers the ``ppf-tma`` subcommands share: filter names, fractions, the
scenario, the executor and chunk cache of a study, JSON output."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ppf_tma.argtypes import positive_int
from ppf_tma.core.chunk_cache import ChunkCache
from ppf_tma.core.executors import Executor, make_executor
from ppf_tma.core.filters import FILTERS
from ppf_tma.core.initiation import MAX_INIT_SCANS
from ppf_tma.core.montecarlo import CellSpec
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.scenario import Scenario
from ppf_tma.interface.default_tracker import DEFAULT_FILTER, default_cell
from ppf_tma.studies.robust_grid import parse_filter


def filter_name(text: str) -> str:
    """A filter, optionally with a likelihood: ``ekf``, ``ppf``, ``pf+student-t``; or
    ``default``, the tracker node's default configuration."""
    if text == DEFAULT_FILTER:
        return text
    name = text.partition("+")[0]
    if name not in FILTERS:
        raise argparse.ArgumentTypeError(
            f"filter must be one of {', '.join(FILTERS)} (pf and ppf may add +student-t) or "
            f"{DEFAULT_FILTER}, "
            f"got {text!r}"
        )
    try:
        parse_filter(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def cell_spec(
    filter_text: str,
    particles: int,
    nu: float,
    variant: str,
    outlier_fraction: float = 0.0,
    detection_probability: float = 1.0,
    init_scans: int = 1,
) -> CellSpec:
    """The Monte Carlo cell of one filter (particles only for the particle filters); the
    ``default`` filter is the tracker's shipped configuration, whatever *particles*,
    *variant* and *init_scans* say."""
    if filter_text == DEFAULT_FILTER:
        return default_cell(
            nu=nu,
            outlier_fraction=outlier_fraction,
            detection_probability=detection_probability,
        )
    name, likelihood = parse_filter(filter_text)
    return CellSpec(
        name,
        particles if name in ("pf", "ppf") else 0,
        nu,
        variant,
        likelihood=likelihood,
        outlier_fraction=outlier_fraction,
        detection_probability=detection_probability,
        init_scans=init_scans,
    )


def init_scans_type(text: str) -> int:
    """``--init-scans``: an integer in ``[1, MAX_INIT_SCANS]``."""
    value = positive_int(text)
    if value > MAX_INIT_SCANS:
        raise argparse.ArgumentTypeError(f"must be <= {MAX_INIT_SCANS}, got {text!r}")
    return value


INIT_SCANS_HELP = (
    "initiate each track from its first M bearings: the prior is centred on a bearing they "
    "agree on and a bearing they reject is predicted across (1: the first bearing alone)"
)


def add_scenario_options(parser: argparse.ArgumentParser) -> None:
    """``--preset`` and ``--presets-file``."""
    parser.add_argument("--preset", default="paper", help="scenario preset (default: paper)")
    parser.add_argument(
        "--presets-file",
        type=Path,
        default=None,
        help="TOML file of presets (default: the package's)",
    )


def add_cluster_options(parser: argparse.ArgumentParser) -> None:
    """``--scheduler`` and ``--cache``."""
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
def backend(args: argparse.Namespace) -> Iterator[tuple[Executor, ChunkCache | None]]:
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


def add_study_options(parser: argparse.ArgumentParser) -> None:
    """Seed, workers, cluster, chunking and PPF variant of ``run`` and ``montecarlo``."""
    parser.add_argument("--seed", type=int, default=1, help="study seed (default: 1)")
    parser.add_argument(
        "--workers", type=positive_int, default=None, help="worker processes (default: all cores)"
    )
    add_cluster_options(parser)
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


def load_scenario_of(args: argparse.Namespace) -> Scenario:
    """The scenario of ``--preset`` and ``--presets-file``."""
    return load_scenario(args.preset, args.presets_file)


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as indented JSON and say so."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {path}")
