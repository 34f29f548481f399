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

from ppf_tma.argtypes import (
    list_of,
    nonnegative_float,
    nonnegative_int,
    positive_float,
    positive_int,
)
from ppf_tma.core.chunk_cache import ChunkCache
from ppf_tma.core.executors import Executor, make_executor
from ppf_tma.core.filters import FILTERS
from ppf_tma.core.filters.config import GATE_GUARD, GATE_GUARDS, GATE_MAX_CONSECUTIVE, LIKELIHOODS
from ppf_tma.core.initiation import MAX_INIT_SCANS
from ppf_tma.core.montecarlo import CellSpec
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.scenario import Scenario
from ppf_tma.core.spelling import SPELLING_HELP
from ppf_tma.interface.default_tracker import DEFAULT_FILTER, default_cell
from ppf_tma.studies.robust_grid import filter_spelling


def filter_choices() -> str:
    """The ``--filter``/``--filters`` help: every filter of :data:`FILTERS`, the
    ``+likelihood`` spelling with every likelihood of :data:`LIKELIHOODS`, the per-filter
    options (:data:`~ppf_tma.core.spelling.SPELLING_HELP`) and ``default``."""
    return (
        f"{', '.join(FILTERS)}; add +LIKELIHOOD ({', '.join(LIKELIHOODS)}) for the "
        "particle filters' likelihood or the Kalman filters' robust update, e.g. "
        f"ppf+student-t, ekf+huber; {SPELLING_HELP}; or {DEFAULT_FILTER}, the tracker's "
        "shipped configuration"
    )


def filter_name(text: str) -> str:
    """A filter spelling (:mod:`ppf_tma.core.spelling`): ``ekf``, ``ppf``, ``pf+student-t``,
    ``rpekf+huber``, ``ukf+student-t:gate=4:init=5``; or ``default``, the tracker node's
    default configuration."""
    try:
        filter_spelling(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text.strip()


def cell_spec(
    filter_text: str,
    particles: int,
    nu: float,
    variant: str,
    outlier_fraction: float = 0.0,
    detection_probability: float = 1.0,
    init_scans: int = 1,
    bearings: str = "true",
    **filter_settings: Any,
) -> CellSpec:
    """The Monte Carlo cell of one filter spelling (particles only for the particle
    filters; the spelling's options win over *variant*, *init_scans* and *filter_settings*);
    the ``default`` filter is the tracker's shipped configuration, whatever *particles*,
    *variant*, *init_scans* and *filter_settings* say.

    :param bearings: what the filter is given (:data:`~ppf_tma.core.cells.BEARING_KINDS`).
    :param filter_settings: other :class:`CellSpec` fields (``likelihood_nu``,
        ``gate_sigma``, ``gate_max_consecutive``, ``gate_guard``).
    """
    spelling = filter_spelling(filter_text)
    if spelling is None:
        return default_cell(
            nu=nu,
            outlier_fraction=outlier_fraction,
            detection_probability=detection_probability,
            bearings=bearings,
        )
    return spelling.cell(
        particles,
        nu=nu,
        ppf_variant=variant,
        outlier_fraction=outlier_fraction,
        detection_probability=detection_probability,
        init_scans=init_scans,
        bearings=bearings,
        **filter_settings,
    )


def add_filter_settings_options(parser: argparse.ArgumentParser, gate_list: bool = False) -> None:
    """``--likelihood-nu``, ``--gate-sigma`` (a list with *gate_list*: one cell per value),
    ``--gate-max-consecutive`` and ``--gate-guard``.

    :param parser: the subcommand's parser.
    :param gate_list: ``--gate-sigma`` takes comma-separated values.
    """
    parser.add_argument(
        "--likelihood-nu",
        type=positive_float,
        default=3.0,
        help="degrees of freedom of the student-t likelihood (default 3)",
    )
    parser.add_argument(
        "--gate-sigma",
        type=list_of(nonnegative_float) if gate_list else nonnegative_float,
        default=[0.0] if gate_list else 0.0,
        metavar="G" + (",..." if gate_list else ""),
        help="Kalman filters' innovation gate in sigmas: a bearing beyond it is predicted "
        "across like a missed detection (0: off, the default)"
        + ("; several values give one Kalman cell each, e.g. 0,4" if gate_list else ""),
    )
    parser.add_argument(
        "--gate-max-consecutive",
        type=nonnegative_int,
        default=GATE_MAX_CONSECUTIVE,
        metavar="K",
        help="gated bearings in a row after which the lock-out guard takes one that agrees "
        f"with the last gated one (0: a hard gate; default {GATE_MAX_CONSECUTIVE})",
    )
    parser.add_argument(
        "--gate-guard",
        choices=GATE_GUARDS,
        default=GATE_GUARD,
        help=f"how the guard takes it: restart the track from it or inflate the covariance "
        f"onto the gate (default {GATE_GUARD})",
    )


def filter_settings(args: argparse.Namespace, gate_sigma: float | None = None) -> dict[str, Any]:
    """The :class:`CellSpec` fields of :func:`add_filter_settings_options`.

    :param args: the parsed options.
    :param gate_sigma: the gate (default: ``args.gate_sigma``, a number).
    """
    return {
        "likelihood_nu": args.likelihood_nu,
        "gate_sigma": args.gate_sigma if gate_sigma is None else gate_sigma,
        "gate_max_consecutive": args.gate_max_consecutive,
        "gate_guard": args.gate_guard,
    }


BEARINGS_HELP = (
    "what the filter is given: true bearings, a towed array's cone angles about the "
    "ownship's heading with their left/right ambiguity (conical: two mirror hypotheses, "
    "resolved by the ownship's turns), or the same cone angles with the side known "
    "(conical-known)"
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
