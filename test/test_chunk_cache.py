"""The chunk cache: keys, checked files, reuse in run_cells, and the code version."""

from __future__ import annotations

import dataclasses
import logging
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ppf_tma.core import code_version as cv
from ppf_tma.core.cell_results import ChunkOutput
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.chunk_cache import ChunkCache, chunk_key
from ppf_tma.core.executors import LocalExecutor, make_executor
from ppf_tma.core.montecarlo import StudyCell, run_cells
from ppf_tma.core.presets import load_scenario

PAPER = load_scenario("paper")
EKF = CellSpec("ekf", 0)


def _output(rows: int = 2, scans: int = 3) -> ChunkOutput:
    rng = np.random.default_rng(0)
    nees = rng.random((rows, scans))
    nees[0, 0] = np.nan
    return ChunkOutput(rng.random((rows, scans)), rng.random((rows, scans)), nees, 0.5, 1.5)


def test_the_key_changes_with_every_input_and_only_with_them() -> None:
    base = chunk_key(PAPER, EKF, 1, (0, 1), True)
    assert base == chunk_key(PAPER, CellSpec("ekf", 0), 1, (0, 1), True)
    others = [
        chunk_key(dataclasses.replace(PAPER, bearing_sigma_deg=1.5), EKF, 1, (0, 1), True),
        chunk_key(PAPER, CellSpec("ukf", 0), 1, (0, 1), True),
        chunk_key(PAPER, CellSpec("ekf", 0, run_offset=5), 1, (0, 1), True),
        chunk_key(PAPER, EKF, 2, (0, 1), True),
        chunk_key(PAPER, EKF, 1, (0, 2), True),
        chunk_key(PAPER, EKF, 1, (0, 1), False),
        chunk_key(PAPER, EKF, 1, (0, 1), True, version="0.1.0+other"),
    ]
    assert len({base, *others}) == 1 + len(others)


def test_a_saved_chunk_reads_back_bit_for_bit(tmp_path: Path) -> None:
    cache = ChunkCache(tmp_path / "cache")
    out = _output()
    path = cache.save("k" * 64, out)
    assert path.name.startswith("k" * 64 + ".") and path.suffix == ".npz"
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary left
    back = cache.load("k" * 64, (2, 3))
    assert back is not None
    for name in ("errors_m", "map_errors_m", "nees"):
        np.testing.assert_array_equal(getattr(back, name), getattr(out, name))
        assert getattr(back, name).tobytes() == getattr(out, name).tobytes()
    assert (back.filter_seconds, back.seconds) == (0.5, 1.5)
    assert cache.load("m" * 64, (2, 3)) is None
    assert (cache.stats.reused, cache.stats.computed, cache.stats.corrupt) == (1, 1, 0)


def _flip_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[:-100])


@pytest.mark.parametrize("damage", [_flip_byte, _truncate], ids=["flipped", "truncated"])
def test_a_damaged_file_is_logged_deleted_and_not_trusted(
    tmp_path: Path, damage: object, caplog: pytest.LogCaptureFixture
) -> None:
    cache = ChunkCache(tmp_path)
    path = cache.save("a" * 64, _output())
    damage(path)  # type: ignore[operator]
    with caplog.at_level(logging.WARNING, logger="ppf_tma.core.chunk_cache"):
        assert cache.load("a" * 64, (2, 3)) is None
    assert "is corrupt" in caplog.text and path.name in caplog.text
    assert not path.exists() and cache.stats.corrupt == 1


def test_a_file_with_a_good_checksum_but_the_wrong_content_is_refused(tmp_path: Path) -> None:
    cache = ChunkCache(tmp_path)
    other = cache.save("b" * 64, _output())
    moved = tmp_path / other.name.replace("b" * 64, "c" * 64)
    other.rename(moved)  # another chunk's file under this key
    assert cache.load("c" * 64, (2, 3)) is None
    cache.save("d" * 64, _output(rows=3))
    assert cache.load("d" * 64, (2, 3)) is None  # arrays of the wrong shape
    assert cache.stats.corrupt == 2 and not list(tmp_path.glob("*.npz"))


def test_run_cells_reuses_the_cache_and_gives_the_same_numbers(tmp_path: Path) -> None:
    cells = [StudyCell(PAPER, EKF), StudyCell(PAPER, CellSpec("pf", 50, 3.0))]
    plain = run_cells(cells, 4, 7, executor=LocalExecutor(1), chunk_runs=2, with_nees=True)
    first = ChunkCache(tmp_path)
    run_cells(cells, 4, 7, executor=LocalExecutor(1), chunk_runs=2, with_nees=True, cache=first)
    assert (first.stats.reused, first.stats.computed) == (0, 4)
    assert len(list(tmp_path.glob("*.npz"))) == 4
    second = ChunkCache(tmp_path)
    again = run_cells(
        cells, 4, 7, executor=LocalExecutor(1), chunk_runs=2, with_nees=True, cache=second
    )
    assert (second.stats.reused, second.stats.computed) == (4, 0)
    for a, b in zip(plain, again, strict=True):
        assert a.errors_m.tobytes() == b.errors_m.tobytes()
        assert a.map_errors_m.tobytes() == b.map_errors_m.tobytes()
        assert a.nees is not None and b.nees is not None
        assert a.nees.tobytes() == b.nees.tobytes()
        assert {**a.summary(), "seconds": 0} == {**b.summary(), "seconds": 0}


def test_the_code_version_covers_the_filters(tmp_path: Path) -> None:
    hashed = {p.relative_to(cv.CORE_DIR).as_posix() for p in cv.hashed_sources()}
    assert {"montecarlo.py", "runs.py", "cells.py", "filters/ppf.py", "filters/ekf.py"} <= hashed
    assert not {"executors.py", "chunk_cache.py", "progress.py"} & hashed
    assert not any(name.startswith("tracking/") for name in hashed)
    copy = tmp_path / "core"
    shutil.copytree(cv.CORE_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert cv.source_digest(copy) == cv.source_digest()
    ppf = copy / "filters" / "ppf.py"
    ppf.write_text(ppf.read_text() + "\n# a change\n")
    assert cv.source_digest(copy) != cv.source_digest()
    (copy / "progress.py").write_text("# not hashed\n")
    tracker = next((copy / "tracking").glob("*.py"))
    tracker.write_text("# not hashed\n")
    ppf.write_text((cv.CORE_DIR / "filters" / "ppf.py").read_text())
    assert cv.source_digest(copy) == cv.source_digest()
    assert cv.code_version().startswith("0.1.0+")


def test_the_monte_carlo_runner_imports_no_unhashed_module_that_computes() -> None:
    code = (
        "import sys, ppf_tma.core.montecarlo, ppf_tma.core.geometries;"
        "print('\\n'.join(sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    ).stdout.split()
    assert "ppf_tma.core.filters.ppf" in out
    unhashed = ("ppf_tma.core.tracking", "ppf_tma.core.simulation")
    assert not [m for m in out if m.startswith(unhashed)]
    assert "distributed" not in out and "dask" not in out


def test_make_executor_is_local_without_a_scheduler() -> None:
    assert make_executor(3) == LocalExecutor(3)
    with pytest.raises(ValueError, match="--workers sizes the local pool"):
        make_executor(2, "tcp://127.0.0.1:1")


def test_ppf_tma_help_does_not_import_dask() -> None:
    code = "import sys, ppf_tma.cli; ppf_tma.cli.build_parser(); print('\\n'.join(sys.modules))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    ).stdout.split()
    assert "ppf_tma.commands" in out
    assert not [m for m in out if m.split(".")[0] in ("dask", "distributed")]
