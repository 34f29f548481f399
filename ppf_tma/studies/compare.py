"""Compare two runs of a study, wall times aside (``ppf-tma compare A B [--rtol R]``).

A study's numbers do not depend on where its chunks ran (this process, a local pool, a Dask
cluster, a resumed cache), but its wall times do: the fields named in :data:`TIMING_KEYS`
(``seconds``, ``filter_seconds``, ``ms_per_step``, ``seconds_per_500_runs``, ``workers``).  So
two ``results.json`` are compared as the bytes of :func:`numbers_json`, the results without
those fields (sorted keys, non-finite floats as null), and two ``report.md`` as the bytes of
the report regenerated from the results with every timing set to 0
(:func:`report_without_timings`): the report is a function of ``results.json`` alone, so
this is the report with its timing figures blanked.  A directory's ``report.md`` is also
checked to be the report of its own ``results.json``.

That byte identity holds on one CPU kind with one numpy/scipy/OpenBLAS build.  Between CPUs
(numpy and OpenBLAS dispatch other SIMD kernels on AVX2 than on AVX-512:
:mod:`ppf_tma.core.tolerance`) ``rtol`` > 0 compares the numbers instead
(:func:`tolerant_difference`): every integer, string and null equal, every float within
*rtol* (:data:`~ppf_tma.core.tolerance.STUDY_RTOL` by default on the command line), and the
reports are then only noted when they differ (a float within *rtol* of a rounding boundary
prints another last digit).  The NEES fields (:data:`ILL_CONDITIONED_KEYS`) are the exception:
a NEES is solved against a covariance that becomes numerically singular when a particle cloud
collapses, so its value carries that covariance's condition number times the rounding; above
:data:`NEES_LIMIT` (or null: singular) it only says "inconsistent", and two such values are
equal.  Measured between this machine's AVX-512 and AVX2 dispatch on a 112-cell study: every
float but the NEES within 2.4e-13, NEES below 1e6 within 2.1e-12, NEES of collapsed clouds
(1e17 to 1e43) up to 28 % apart or null on one side; every integer equal.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ppf_tma.core.scenario import Scenario
from ppf_tma.core.tolerance import STUDY_RTOL, relative_difference
from ppf_tma.studies.paper_report import report_markdown
from ppf_tma.studies.results_file import finite_json
from ppf_tma.studies.robust_report import study_markdown
from ppf_tma.studies.towed_report import towed_markdown

TIMING_KEYS = frozenset(
    {
        "seconds",
        "cpu_seconds",
        "filter_seconds",
        "ms_per_step",
        "seconds_per_500_runs",
        "workers",
    }
)
"""The fields of the results that are wall times (or the workers that made them)."""
ILL_CONDITIONED_KEYS = frozenset(
    {
        "nees_mean",
        "nees_median",
        "nees_ci",
        "nees_median_ci",
        "nees_converged_mean",
        "nees_converged_median",
        "nees_converged_ci",
    }
)
"""Fields whose value is not a well-conditioned function of the data (see the module doc)."""
NEES_LIMIT = 1e6
"""A NEES beyond this (a 4-state estimate's expected NEES is 4) only says "inconsistent"."""


def without_timings(value: Any) -> Any:
    """*value* with every :data:`TIMING_KEYS` field removed, at any depth.

    :param value: nested dicts, lists and scalars.
    """
    if isinstance(value, dict):
        return {k: without_timings(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list | tuple):
        return [without_timings(v) for v in value]
    return value


def zero_timings(value: Any) -> Any:
    """*value* with every :data:`TIMING_KEYS` field set to 0, at any depth.

    :param value: nested dicts, lists and scalars.
    """
    if isinstance(value, dict):
        return {k: 0 if k in TIMING_KEYS else zero_timings(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [zero_timings(v) for v in value]
    return value


def numbers_json(results: dict[str, Any]) -> bytes:
    """The bytes two runs of the same study must share: the results without wall times.

    :param results: a ``results.json``'s content.
    """
    text = json.dumps(
        finite_json(without_timings(results)), indent=1, sort_keys=True, allow_nan=False
    )
    return (text + "\n").encode()


def kind(results: dict[str, Any]) -> str:
    """``towed``, ``study``, ``paper`` or ``montecarlo``: which command wrote *results*.

    :param results: a ``results.json``'s content.
    """
    if "design" in results and "rule" in results:
        return "towed"
    if "geometries" in results:
        return "study"
    return "paper" if "paper_table1" in results else "montecarlo"


def report_text(results: dict[str, Any], scenario: Scenario | None = None) -> str | None:
    """The ``report.md`` of *results* (None for ``montecarlo``, which writes none).

    :param results: a ``results.json``'s content.
    :param scenario: the paper report's scenario (required for ``paper`` results).
    """
    what = kind(results)
    if what == "towed":
        return towed_markdown(results)
    if what == "study":
        return study_markdown(results)
    if what == "paper":
        if scenario is None:
            raise ValueError("a paper report needs its scenario")
        return report_markdown(scenario, results)
    return None


def report_without_timings(
    results: dict[str, Any], scenario: Scenario | None = None
) -> str | None:
    """The report of *results* with every timing set to 0 (see the module doc).

    :param results: a ``results.json``'s content.
    :param scenario: the paper report's scenario.
    """
    return report_text(zero_timings(results), scenario)


def first_difference(a: Any, b: Any, path: str = "") -> str | None:
    """Where two JSON values first differ (``cells[3].rms_m[7]: 1.5 != 1.25``), or None.

    :param a: one value.
    :param b: the other.
    :param path: the path of *a* and *b* so far.
    """
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            if key not in a or key not in b:
                return f"{path}.{key}: only in {'the second' if key in b else 'the first'}"
            found = first_difference(a[key], b[key], f"{path}.{key}")
            if found:
                return found
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: {len(a)} items != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            found = first_difference(x, y, f"{path}[{i}]")
            if found:
                return found
        return None
    return None if a == b and type(a) is type(b) else f"{path}: {a!r} != {b!r}"


def results_path(path: Path) -> Path:
    """*path*, or its ``results.json`` when it is a directory.

    :param path: a results file or an output directory.
    """
    return path / "results.json" if path.is_dir() else path


@dataclass
class Comparison:
    """What :func:`compare` found.

    :param problems: one line per difference beyond the tolerance (empty: the outputs agree).
    :param notes: what differs within the tolerance.
    """

    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


@dataclass
class _Walk:
    """The state of :func:`tolerant_difference`: the first difference beyond *rtol* and the
    largest float difference within it."""

    rtol: float
    problem: str | None = None
    floats_differing: int = 0
    largest: float = 0.0
    largest_at: str = ""

    def numbers(
        self, a: list[Any], b: list[Any], path: str, key: str, scalar: bool = False
    ) -> None:
        """Two equally long lists of numbers (or nulls) at *path*, compared as one array:
        nulls and integers equal, floats within :attr:`rtol`."""
        if key in ILL_CONDITIONED_KEYS:
            a, b = self._beyond_limit(a, b, path)
            if self.problem:
                return
        shown = (a[0], b[0]) if scalar else (a, b)
        for x, y in zip(a, b, strict=True):
            if type(x) is not type(y) or (isinstance(x, int) and x != y):
                self.problem = f"{path}: {shown[0]!r} != {shown[1]!r}"
                return
        floats = [[math.nan if v is None else float(v) for v in values] for values in (a, b)]
        diff = relative_difference(floats[0], floats[1])
        if diff > self.rtol:
            self.problem = f"{path}: {shown[0]!r} != {shown[1]!r} (relative difference {diff:.2g})"
            return
        changed = sum(1 for x, y in zip(a, b, strict=True) if x != y)
        self.floats_differing += changed
        if changed and diff >= self.largest:
            self.largest, self.largest_at = diff, path

    def _beyond_limit(self, a: list[Any], b: list[Any], path: str) -> tuple[list[Any], list[Any]]:
        """Replace a pair of NEES values both beyond :data:`NEES_LIMIT` (or null) by nulls."""
        out_a, out_b = [], []
        for x, y in zip(a, b, strict=True):
            far = [v is None or abs(v) > NEES_LIMIT for v in (x, y)]
            if all(far):
                x = y = None
            elif any(far):
                self.problem = f"{path}: {x!r} != {y!r} (a NEES beyond {NEES_LIMIT:g} and one not)"
            out_a.append(x)
            out_b.append(y)
        return out_a, out_b


def _is_numbers(value: Any) -> bool:
    return isinstance(value, list) and all(
        v is None or (isinstance(v, int | float) and not isinstance(v, bool)) for v in value
    )


def tolerant_difference(a: Any, b: Any, rtol: float) -> _Walk:
    """Compare two results (without their timings) the way :data:`rtol` asks (module doc).

    :param a: one results value (nested dicts, lists and scalars, non-finite floats as null).
    :param b: the other.
    :param rtol: the relative tolerance of the floats.
    :returns: the walk: its ``problem`` is the first difference beyond *rtol* (None: none).
    """
    walk = _Walk(rtol)
    _visit(walk, a, b, "", "")
    return walk


def _visit(walk: _Walk, a: Any, b: Any, path: str, key: str) -> None:
    if walk.problem:
        return
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                walk.problem = f"{path}.{k}: only in {'the second' if k in b else 'the first'}"
                return
            _visit(walk, a[k], b[k], f"{path}.{k}", k)
        return
    if _is_numbers(a) and _is_numbers(b) and len(a) == len(b):
        walk.numbers(a, b, path, key)
        return
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            walk.problem = f"{path}: {len(a)} items != {len(b)}"
            return
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _visit(walk, x, y, f"{path}[{i}]", key)
        return
    if _is_numbers([a]) and _is_numbers([b]):
        walk.numbers([a], [b], path, key, scalar=True)
        return
    if a != b or type(a) is not type(b):
        walk.problem = f"{path}: {a!r} != {b!r}"


def compare(
    first: Path, second: Path, scenario: Scenario | None = None, rtol: float = 0.0
) -> Comparison:
    """Compare two outputs (results files or output directories).

    :param first: one output.
    :param second: the other.
    :param scenario: the paper report's scenario.
    :param rtol: 0: the numbers and reports byte for byte (the same CPU kind and build);
        above 0: the numbers within this relative tolerance (between CPUs, module doc).
    :returns: the problems (empty when the outputs agree) and notes.
    """
    loaded = [json.loads(results_path(p).read_text()) for p in (first, second)]
    numbers = [finite_json(without_timings(r)) for r in loaded]
    out = Comparison()
    walk = tolerant_difference(numbers[0], numbers[1], max(rtol, 0.0))
    if rtol > 0:
        if walk.problem:
            out.problems.append(f"results differ beyond --rtol {rtol:g} at {walk.problem}")
        elif walk.floats_differing:
            out.notes.append(
                f"{walk.floats_differing} floats differ, the largest by {walk.largest:.2g} "
                f"(relative) at {walk.largest_at}: within --rtol {rtol:g}"
            )
    elif numbers_json(loaded[0]) != numbers_json(loaded[1]):
        out.problems.append(f"results differ at {first_difference(numbers[0], numbers[1])}")
        across = tolerant_difference(numbers[0], numbers[1], STUDY_RTOL)
        if across.problem is None:
            out.notes.append(
                f"every integer is equal and every float within {across.largest:.2g} "
                f"(relative): what two CPU kinds give (AVX2, AVX-512); --rtol compares that way"
            )
    for path, results in zip((first, second), loaded, strict=True):
        report = path / "report.md"
        if path.is_dir() and report.exists() and kind(results) != "montecarlo":
            if report.read_text() != report_text(results, scenario):
                out.problems.append(f"{report} is not the report of its results.json")
    texts = [report_without_timings(r, scenario) for r in loaded]
    if texts[0] != texts[1]:
        if rtol > 0:
            lines = [t.splitlines() if t else [] for t in texts]
            changed = sum(1 for x, y in zip(*lines, strict=False) if x != y)
            out.notes.append(
                f"the reports differ in {changed} line(s) (timings aside): printed digits of "
                "floats within --rtol of a rounding boundary, or of a NEES beyond "
                f"{NEES_LIMIT:g}"
            )
        else:
            out.problems.append("the reports differ (timings aside)")
    return out


def compare_outputs(first: Path, second: Path, scenario: Scenario | None = None) -> list[str]:
    """Compare two outputs byte for byte (:func:`compare` with ``rtol`` 0); the problems.

    :param first: one output.
    :param second: the other.
    :param scenario: the paper report's scenario.
    :returns: one line per difference; empty when the numbers and reports are identical.
    """
    return compare(first, second, scenario).problems
