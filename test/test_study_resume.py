"""``ppf-tma study --cache DIR``: killed halfway with SIGKILL, rerun, and it computes only the
missing chunks and writes the report of an uninterrupted run; damaged cache files are
recomputed, never trusted."""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import pytest
from helpers.small_study import PPF_TMA, SMALL_STUDY, SMALL_STUDY_RUNS

from ppf_tma.cli import main
from ppf_tma.launch.procs import start_node
from ppf_tma.studies.compare import compare_outputs

STUDY = [*SMALL_STUDY, "--workers", "1"]
CHUNKS = SMALL_STUDY_RUNS  # one run per chunk
STATS = re.compile(
    r"cache \S+: (\d+) chunks reused, (\d+) computed, (\d+) corrupt files recomputed"
)


def _stats(err: str) -> tuple[int, ...]:
    found = STATS.findall(err)
    assert len(found) == 1, err
    return tuple(int(n) for n in found[0])


def _cached(cache: Path) -> list[Path]:
    return sorted(cache.glob("*.npz"))


def _kill_after(cache: Path, chunks: int, out: Path) -> int:
    """Start the study with *cache*, SIGKILL it once *chunks* are cached; the cached count."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    study = start_node([PPF_TMA, *STUDY, "--cache", str(cache), "--out", str(out)], env)
    try:
        deadline = time.monotonic() + 90.0
        while len(_cached(cache)) < chunks and study.returncode is None:
            assert time.monotonic() < deadline, study.output()
            time.sleep(0.005)
        try:
            os.killpg(study.pid, signal.SIGKILL)
        except ProcessLookupError:  # it ended first: the assertion below says so
            pass
        assert study.wait(10.0) == -signal.SIGKILL, f"the study ended first:\n{study.output()}"
    finally:
        study.stop()
    assert not (out / "results.json").exists()
    return len(_cached(cache))


@pytest.mark.timeout(180)
def test_a_killed_study_resumes_with_only_the_missing_chunks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    whole, resumed, cache = tmp_path / "whole", tmp_path / "resumed", tmp_path / "cache"
    assert main([*STUDY, "--out", str(whole)]) == 0
    kept = _kill_after(cache, 4, resumed)
    assert 4 <= kept < CHUNKS
    capsys.readouterr()

    assert main([*STUDY, "--cache", str(cache), "--out", str(resumed)]) == 0
    assert _stats(capsys.readouterr().err) == (kept, CHUNKS - kept, 0)
    assert len(_cached(cache)) == CHUNKS
    assert compare_outputs(whole, resumed) == []

    flipped, truncated = _cached(cache)[:2]
    data = bytearray(flipped.read_bytes())
    data[len(data) // 2] ^= 0x55
    flipped.write_bytes(bytes(data))
    truncated.write_bytes(truncated.read_bytes()[:-37])
    again = tmp_path / "again"
    assert main([*STUDY, "--cache", str(cache), "--out", str(again)]) == 0
    assert _stats(capsys.readouterr().err) == (CHUNKS - 2, 2, 2)
    assert caplog.text.count("is corrupt") == 2
    assert flipped.name in caplog.text and truncated.name in caplog.text
    assert compare_outputs(whole, again) == []
    assert len(_cached(cache)) == CHUNKS
