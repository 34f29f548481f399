"""The sample bags in bags/: ``info`` works on each, and bags/README.md's commands remake them.

The commands are taken from the ``sh`` block of bags/README.md, run with their ``--out``
redirected to a temporary directory (and inputs that are sample bags redirected to the fresh
copies), and every message (topic, timestamp, CDR bytes) must equal the committed bag's.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from ppf_tma.bag.reader import read_raw
from ppf_tma.cli import main

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
README = BAGS / "README.md"
MAX_BYTES = 1_000_000


def readme_commands() -> list[list[str]]:
    """The ``ppf-tma bag …`` command lines of the README's ``sh`` block."""
    block = re.search(r"```sh\n(.*?)```", README.read_text(), re.S)
    assert block, "bags/README.md has no ```sh block"
    lines = [ln.strip() for ln in block.group(1).splitlines() if ln.strip()]
    assert all(ln.startswith("ppf-tma bag ") for ln in lines), lines
    return [shlex.split(ln)[2:] for ln in lines]  # without "ppf-tma bag"


def sample_bags() -> list[Path]:
    return sorted(p.parent for p in BAGS.glob("*/metadata.yaml"))


def test_every_sample_bag_has_a_command_and_is_small() -> None:
    outs = {Path(c[c.index("--out") + 1]).name for c in readme_commands()}
    assert outs == {b.name for b in sample_bags()}
    assert {"paper_gaussian", "paper_student_t3", "paper_gaussian_track"} <= outs
    for bag in sample_bags():
        assert sum(f.stat().st_size for f in bag.iterdir()) < MAX_BYTES, bag
        assert (bag / f"{bag.name}.mcap").is_file(), bag


@pytest.mark.parametrize("bag", sample_bags(), ids=lambda p: p.name)
def test_info_on_sample_bags(bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bag", "info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "Storage id:        mcap" in out
    raw = read_raw(bag)
    assert f"Messages:          {sum(len(m) for m in raw.values())}" in out
    for topic, messages in raw.items():
        line = next(ln for ln in out.splitlines() if f"Topic: {topic} " in ln)
        assert f"| Count: {len(messages)} |" in line


def test_readme_commands_reproduce_the_sample_bags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    made: dict[str, Path] = {}
    for argv in readme_commands():
        argv = list(argv)
        out = Path(argv[argv.index("--out") + 1])
        argv[argv.index("--out") + 1] = str(tmp_path / out.name)
        if argv[0] == "track":  # its input: the bag just remade
            argv[1] = str(made.get(Path(argv[1]).name, REPO / argv[1]))
        assert main(["bag", *argv]) == 0, argv
        made[out.name] = tmp_path / out.name
    capsys.readouterr()
    for name, path in made.items():
        assert read_raw(path) == read_raw(BAGS / name), name
