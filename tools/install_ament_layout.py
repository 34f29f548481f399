"""Give an editable (``pip install -e .``) ppf_tma the ament layout that ``ros2 run`` expects.

A PEP 660 editable install puts console scripts in ``<venv>/bin`` (``setup.cfg``'s
``[develop] script_dir`` is ignored) and installs none of ``setup.py``'s ``data_files``.
This script adds, under the venv prefix, symlinks:

* ``lib/ppf_tma/<exe>`` -> ``bin/<exe>`` for every console script of the ppf_tma
  distribution (``ros2 run ppf_tma <exe>`` / launch files look there);
* ``share/ament_index/resource_index/packages/ppf_tma`` -> ``resource/ppf_tma``;
* ``share/ppf_tma/package.xml``, ``share/ppf_tma/config``, ``share/ppf_tma/msg_defs/msg``
  and ``share/ppf_tma/dds/fastdds_loopback.xml`` -> the work tree (so edits are live, like
  the code);
* ``share/ppf_tma/launch/<file>.launch.xml`` -> ``launch/<file>.launch.xml``, one link per
  file: ``ros2 launch ppf_tma FILE`` walks the share directory without following directory
  symlinks.

Idempotent; run with the venv's python after ``pip install -e .``.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import sys
from pathlib import Path

PACKAGE = "ppf_tma"
ROOT = Path(__file__).resolve().parent.parent


def link(dst: Path, src: Path) -> None:
    """Make *dst* a symlink to *src* (replacing an older link or file)."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    if dst.is_symlink() and Path(os.readlink(dst)) == src:
        return
    if dst.is_symlink() or dst.is_file():
        dst.unlink()
    elif dst.exists():
        raise SystemExit(f"refusing to replace directory {dst}")
    dst.symlink_to(src)


def main(argv: list[str] | None = None) -> int:
    """Command line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--prefix", type=Path, default=Path(sys.prefix))
    args = parser.parse_args(argv)
    prefix: Path = args.prefix.resolve()
    try:
        dist = importlib.metadata.distribution(PACKAGE)
    except importlib.metadata.PackageNotFoundError:
        print(f"{PACKAGE} is not installed; run pip install -e . first", file=sys.stderr)
        return 1
    scripts = sorted(e.name for e in dist.entry_points if e.group == "console_scripts")
    for name in scripts:
        exe = prefix / "bin" / name
        if exe.exists():
            link(prefix / "lib" / PACKAGE / name, exe)
    share = prefix / "share"
    link(share / "ament_index/resource_index/packages" / PACKAGE, ROOT / "resource" / PACKAGE)
    link(share / PACKAGE / "package.xml", ROOT / "package.xml")
    link(share / PACKAGE / "config", ROOT / "config")
    link(share / PACKAGE / "msg_defs" / "msg", ROOT / "msg_defs" / "msg")
    for launch_file in sorted((ROOT / "launch").glob("*.launch.xml")):
        link(share / PACKAGE / "launch" / launch_file.name, launch_file)
    profile = "fastdds_loopback.xml"
    link(share / PACKAGE / "dds" / profile, ROOT / PACKAGE / "interface" / profile)
    print(f"install_ament_layout: lib/{PACKAGE}/{{{','.join(scripts)}}} and share/{PACKAGE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
