"""Compare two runs of a study byte for byte, wall times aside (``ppf-tma compare A B``).

A study's numbers do not depend on where its chunks ran (this process, a local pool, a Dask
cluster, a resumed cache), but its wall times do: the fields named in :data:`TIMING_KEYS`
(``seconds``, ``filter_seconds``, ``ms_per_step``, ``seconds_per_500_runs``, ``workers``).  So
two ``results.json`` are compared as the bytes of :func:`numbers_json`, the results without
those fields (sorted keys, non-finite floats as null), and two ``report.md`` as the bytes of
the report regenerated from the results with every timing set to 0
(:func:`report_without_timings`): the report is a function of ``results.json`` alone, so
this is the report with its timing figures blanked.  A directory's ``report.md`` is also
checked to be the report of its own ``results.json``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ppf_tma.core.scenario import Scenario
from ppf_tma.studies.paper_report import report_markdown
from ppf_tma.studies.robust import finite_json
from ppf_tma.studies.robust_report import study_markdown

TIMING_KEYS = frozenset(
    {"seconds", "filter_seconds", "ms_per_step", "seconds_per_500_runs", "workers"}
)
"""The fields of the results that are wall times (or the workers that made them)."""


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
    """``study``, ``paper`` or ``montecarlo``: which command wrote *results*.

    :param results: a ``results.json``'s content.
    """
    if "geometries" in results:
        return "study"
    return "paper" if "paper_table1" in results else "montecarlo"


def report_text(results: dict[str, Any], scenario: Scenario | None = None) -> str | None:
    """The ``report.md`` of *results* (None for ``montecarlo``, which writes none).

    :param results: a ``results.json``'s content.
    :param scenario: the paper report's scenario (required for ``paper`` results).
    """
    what = kind(results)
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


def compare_outputs(first: Path, second: Path, scenario: Scenario | None = None) -> list[str]:
    """Compare two outputs (results files or output directories); the differences found.

    :param first: one output.
    :param second: the other.
    :param scenario: the paper report's scenario.
    :returns: one line per difference; empty when the numbers and reports are identical.
    """
    loaded = [json.loads(results_path(p).read_text()) for p in (first, second)]
    problems = []
    if numbers_json(loaded[0]) != numbers_json(loaded[1]):
        where = first_difference(
            finite_json(without_timings(loaded[0])), finite_json(without_timings(loaded[1]))
        )
        problems.append(f"results differ at {where}")
    for path, results in zip((first, second), loaded, strict=True):
        report = path / "report.md"
        if path.is_dir() and report.exists() and kind(results) != "montecarlo":
            if report.read_text() != report_text(results, scenario):
                problems.append(f"{report} is not the report of its results.json")
    texts = [report_without_timings(r, scenario) for r in loaded]
    if texts[0] != texts[1]:
        problems.append("the reports differ (timings aside)")
    return problems
