"""The sample bags in bags/: ``info`` works on each, and bags/README.md's commands remake them.

The commands are taken from the ``sh`` block of bags/README.md, run with their ``--out``
redirected to a temporary directory (and inputs that are sample bags redirected to the fresh
copies), in a process of their own (``helpers/sample_bags.py``) with this CPU's SIMD kernels
and with those of a CPU without AVX-512 (:func:`~ppf_tma.core.cpu_dispatch.env_without_avx512`).
Every message must hold the committed bag's topic, timestamp, integers and strings, and floats
within :data:`~ppf_tma.core.tolerance.BAG_RTOL`; when the process runs the kernels that made the
bags (bags/README.md's ``Made with``), the CDR bytes must be equal too.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import sample_bags as remade
from helpers.sample_bags import BAGS, readme_commands

from ppf_tma.bag.compare import compare_bags
from ppf_tma.bag.reader import read_raw
from ppf_tma.cli import main
from ppf_tma.core.cpu_dispatch import dispatch_signature, env_without_avx512
from ppf_tma.core.tolerance import BAG_RTOL

MAX_BYTES = 1_000_000
DISPATCHES = {"this-cpu": {}, "no-avx512": env_without_avx512()}


def committed_bags() -> list[Path]:
    return sorted(p.parent for p in BAGS.glob("*/metadata.yaml"))


def test_every_sample_bag_has_a_command_and_is_small() -> None:
    outs = {Path(c[c.index("--out") + 1]).name for c in readme_commands()}
    assert outs == {b.name for b in committed_bags()}
    assert {"paper_gaussian", "paper_student_t3", "paper_gaussian_track"} <= outs
    for bag in committed_bags():
        assert sum(f.stat().st_size for f in bag.iterdir()) < MAX_BYTES, bag
        assert (bag / f"{bag.name}.mcap").is_file(), bag


@pytest.mark.parametrize("bag", committed_bags(), ids=lambda p: p.name)
def test_info_on_sample_bags(bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bag", "info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "Storage id:        mcap" in out
    raw = read_raw(bag)
    assert f"Messages:          {sum(len(m) for m in raw.values())}" in out
    for topic, messages in raw.items():
        line = next(ln for ln in out.splitlines() if f"Topic: {topic} " in ln)
        assert f"| Count: {len(messages)} |" in line


@pytest.mark.parametrize("dispatch", DISPATCHES)
def test_readme_commands_reproduce_the_sample_bags(dispatch: str, tmp_path: Path) -> None:
    env = DISPATCHES[dispatch]
    if dispatch != "this-cpu" and not env:
        pytest.skip("this CPU has no AVX-512: the this-cpu case runs its kernels already")
    done = subprocess.run(
        [sys.executable, remade.__file__, str(tmp_path)],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    *names, signature = done.stdout.split("\n")[:-1]
    if env:  # the environment did change the kernels
        assert signature != dispatch_signature(), signature
    byte_identical = signature == remade.made_with()
    print(f"{dispatch}: {signature}; the bags were made with {remade.made_with()}")
    assert set(names) == {b.name for b in committed_bags()}
    for name in names:
        found = compare_bags(tmp_path / name, BAGS / name, BAG_RTOL)
        for entry in found.fields.values():
            if entry.differing:
                print(f"  {name}: {entry.line()}")
        assert found.agree, (name, found.problems)
        if byte_identical:
            assert found.differing_messages == 0, (name, signature)
