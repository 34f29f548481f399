"""Remake the sample bags of bags/ with bags/README.md's commands, in a process of its own.

``python test/helpers/sample_bags.py OUT`` runs the ``ppf-tma bag …`` lines of the README's
``sh`` block with their ``--out`` in *OUT* (a ``track`` reads the bag just remade), then prints
:func:`~ppf_tma.core.cpu_dispatch.dispatch_signature` as its last line.  A process of its own,
so that a test can start it under the environment of another CPU kind
(:func:`~ppf_tma.core.cpu_dispatch.env_without_avx512`): numpy and OpenBLAS pick their kernels
when they load.
"""

from __future__ import annotations

import contextlib
import io
import re
import shlex
import sys
from pathlib import Path

from ppf_tma.cli import main
from ppf_tma.core.cpu_dispatch import dispatch_signature

REPO = Path(__file__).resolve().parents[2]
BAGS = REPO / "bags"
README = BAGS / "README.md"


def readme_commands() -> list[list[str]]:
    """The ``ppf-tma bag …`` command lines of the README's ``sh`` block, without
    ``ppf-tma bag``."""
    block = re.search(r"```sh\n(.*?)```", README.read_text(), re.S)
    assert block, "bags/README.md has no ```sh block"
    lines = [ln.strip() for ln in block.group(1).splitlines() if ln.strip()]
    assert all(ln.startswith("ppf-tma bag ") for ln in lines), lines
    return [shlex.split(ln)[2:] for ln in lines]


def made_with() -> str:
    """The dispatch signature recorded in bags/README.md (``Made with: `…```)."""
    found = re.search(r"Made with: `([^`]+)`", README.read_text())
    assert found, "bags/README.md does not say what made the bags (Made with: `...`)"
    return found.group(1)


def remake(out_dir: Path) -> dict[str, Path]:
    """Run the README's commands into *out_dir*; the bags made, by name.

    :param out_dir: an empty directory.
    """
    made: dict[str, Path] = {}
    for argv in readme_commands():
        out = Path(argv[argv.index("--out") + 1])
        argv[argv.index("--out") + 1] = str(out_dir / out.name)
        if argv[0] == "track":  # its input: the bag just remade
            argv[1] = str(made.get(Path(argv[1]).name, REPO / argv[1]))
        with contextlib.redirect_stdout(io.StringIO()):
            status = main(["bag", *argv])
        if status != 0:
            raise SystemExit(f"ppf-tma bag {shlex.join(argv)}: exit status {status}")
        made[out.name] = out_dir / out.name
    return made


if __name__ == "__main__":
    for name in remake(Path(sys.argv[1])):
        print(name)
    print(dispatch_signature())
