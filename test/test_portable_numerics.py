"""What a result guarantees across CPUs (:mod:`ppf_tma.core.tolerance`), checked for real.

A Monte Carlo grid with every kind of filter (the particle filters' ``exp``/``log``, the Kalman
filters' LAPACK) is run in two processes, one with this CPU's SIMD kernels and one with those
of a CPU without AVX-512 (:func:`~ppf_tma.core.cpu_dispatch.env_without_avx512`), and
``ppf-tma compare --rtol`` must find the same integers and the floats within
:data:`~ppf_tma.core.tolerance.STUDY_RTOL`.  The comparison rules themselves (scale, NaN, NEES
beyond its limit, nulls, integers) are checked on small made-up results, and
``ppf-tma bag compare`` on the sample bags.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ppf_tma.cli import main
from ppf_tma.core.cpu_dispatch import dispatch_signature, env_without_avx512
from ppf_tma.core.tolerance import (
    STUDY_RTOL,
    close,
    relative_difference,
    scale,
    ulp_distance,
)
from ppf_tma.studies.compare import NEES_LIMIT, compare

BAGS = Path(__file__).resolve().parents[1] / "bags"
GRID = [
    "montecarlo",
    "--filters",
    "ppf,pf+student-t,ekf,mpekf,rpekf,ukf",
    "--particles",
    "300",
    "--nu",
    "3,inf",
    "--runs",
    "8",
    "--seed",
    "5",
    "--workers",
    "1",
]


def test_scale_and_ulp() -> None:
    assert scale(0.5, 0.25) == 1.0 and scale([3.0, -7.0], [1.0, 2.0]) == 7.0
    assert scale([math.inf, 2.0], [math.nan, 3.0]) == 3.0
    one_ulp = np.nextafter(1.5, 2.0)
    assert relative_difference(1.5, one_ulp) == pytest.approx((one_ulp - 1.5) / 1.5)
    assert ulp_distance(1.5, one_ulp) == 1.0
    # a zero computed as 4e-16 beside a 2.3 is 2 ulp of the array, not 4e18 ulp from 0.0
    assert ulp_distance([2.3, 0.0], [2.3, 4.44e-16]) == pytest.approx(1.0, abs=1.0)
    assert relative_difference([math.nan, math.inf], [math.nan, math.inf]) == 0.0
    assert relative_difference([math.inf], [-math.inf]) == math.inf
    assert relative_difference([1.0], [math.nan]) == math.inf
    assert close(1e4, 1e4 * (1 + 1e-13), 1e-12) and not close(1.0, 1.0 + 1e-11, 1e-12)
    with pytest.raises(ValueError, match="shapes differ"):
        relative_difference([1.0, 2.0], [1.0])


def _write(path: Path, cells: list[dict[str, Any]]) -> Path:
    path.write_text(json.dumps({"cells": cells, "crlb_m": [3504.3, 168.2], "seed": 1}))
    return path


CELL = {
    "filter": "pf",
    "runs": 100,
    "divergence_pct": 5.0,
    "final_rms_m": 1460.8312546745778,
    "rms_m": [3504.0, 0.25, 90.0],
    "nees_mean": 3.5,
    "nees_ci": [2.9, 4.1],
    "seconds": 1.0,
}


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        ({}, None),
        ({"final_rms_m": 1460.8312546745774, "seconds": 9.0}, None),  # 2 ulp, and a timing
        ({"rms_m": [3504.0, 0.25 + 1e-11, 90.0]}, None),  # small beside the list's 3504
        ({"final_rms_m": 1460.8312}, "final_rms_m: 1460.8312546745778 != 1460.8312"),
        ({"runs": 99}, ".cells[0].runs: 100 != 99"),
        ({"filter": "ppf"}, ".cells[0].filter: 'pf' != 'ppf'"),
        ({"nees_mean": None}, ".cells[0].nees_mean"),
        ({"rms_m": [3504.0, None, 90.0]}, ".cells[0].rms_m"),
        ({"rms_m": [3504.0, 0.25]}, "3 items != 2"),
    ],
)
def test_rtol_compares_numbers(
    tmp_path: Path, change: dict[str, Any], problem: str | None
) -> None:
    first = _write(tmp_path / "a.json", [CELL])
    second = _write(tmp_path / "b.json", [{**CELL, **change}])
    found = compare(first, second, rtol=STUDY_RTOL)
    if problem is None:
        assert found.problems == []
    else:
        assert len(found.problems) == 1 and problem in found.problems[0], found.problems
    exact = compare(first, second)
    assert (exact.problems == []) == (not {k for k in change if k != "seconds"})


def test_a_nees_beyond_its_limit_only_says_inconsistent(tmp_path: Path) -> None:
    collapsed = {**CELL, "nees_mean": 4.7e22, "nees_ci": [3.1e5, 1.4e23]}
    first = _write(tmp_path / "a.json", [collapsed])
    other = {**collapsed, "nees_mean": 4.5e22, "nees_ci": [3.1e5 * (1 + 1e-13), None]}
    assert compare(first, _write(tmp_path / "b.json", [other]), rtol=STUDY_RTOL).problems == []
    below = {**collapsed, "nees_mean": 0.5 * NEES_LIMIT}
    found = compare(first, _write(tmp_path / "c.json", [below]), rtol=STUDY_RTOL)
    assert found.problems and "a NEES beyond 1e+06 and one not" in found.problems[0]


def test_the_exact_comparison_says_when_the_difference_is_a_cpu_kinds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    first = _write(tmp_path / "a.json", [CELL])
    second = _write(tmp_path / "b.json", [{**CELL, "final_rms_m": 1460.8312546745774}])
    assert main(["compare", str(first), str(second)]) == 1
    out = capsys.readouterr().out
    assert "results differ at .cells[0].final_rms_m" in out
    assert "what two CPU kinds give (AVX2, AVX-512); --rtol compares that way" in out
    assert main(["compare", str(first), str(second), "--rtol"]) == 0
    out = capsys.readouterr().out
    assert "1 floats differ, the largest by 3.1e-16 (relative) at .cells[0].final_rms_m" in out
    assert "the same numbers within --rtol 1e-09" in out
    assert main(["compare", str(first), str(second), "--rtol", "1e-17"]) == 1


def _grid(out: Path, env: dict[str, str]) -> str:
    """Run :data:`GRID` in a process of its own under *env*; its dispatch signature."""
    code = (
        "import sys; from ppf_tma.cli import main; "
        "from ppf_tma.core.cpu_dispatch import dispatch_signature as s; "
        "status = main(sys.argv[1:]); print(s()); sys.exit(status)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, *GRID, "--json", str(out)],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines()[-1]


def test_a_grid_agrees_within_rtol_with_the_kernels_of_a_cpu_without_avx512(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    env = env_without_avx512()
    if not env:
        pytest.skip("this CPU has no AVX-512: there is no other kernel set to run here")
    here, there = tmp_path / "here.json", tmp_path / "there.json"
    assert _grid(here, {}) == dispatch_signature()
    assert _grid(there, env) != dispatch_signature()
    found = compare(here, there, rtol=STUDY_RTOL)
    assert found.problems == [], found.problems
    cells = [json.loads(p.read_text())["cells"] for p in (here, there)]
    for a, b in zip(*cells, strict=True):  # the divergence counts are equal
        assert a["divergence_pct"] == b["divergence_pct"], (a["filter"], a["nu"])
    print(found.notes)


def test_bag_compare_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    same = BAGS / "paper_gaussian"
    assert main(["bag", "compare", str(same), str(same)]) == 0
    assert "the same 3940 messages byte for byte (0 with other bytes)" in capsys.readouterr().out
    other = BAGS / "paper_student_t3"
    assert main(["bag", "compare", str(same), str(other), "--rtol"]) == 1
    out = capsys.readouterr().out
    assert "/bearing bearing: 49 floats differ" in out
    assert "beyond --rtol 1e-12" in out
    track = BAGS / "paper_gaussian_track"
    assert main(["bag", "compare", str(same), str(track)]) == 1
    assert "topics differ" in capsys.readouterr().out
    assert main(["bag", "compare", str(same), str(tmp_path / "none")]) == 2
