"""Rewrite wheel-builder paths left in the ROS 2 PyPI wheels to this venv's paths.

The ``ros-*`` wheels are built in a manylinux container whose interpreter lives in
``/opt/python/cp311-cp311``.  Some files they install still name that tree:

* ``share/*/cmake/*Export.cmake`` (the ``rosidl_generator_py`` export targets of every
  message package) list ``/opt/python/cp311-cp311/include/python3.11`` and the numpy
  include dir of that interpreter in ``INTERFACE_INCLUDE_DIRECTORIES``.  CMake refuses
  to configure a package that links such a target (the path does not exist), so building
  our own interfaces against ``std_msgs`` fails without this fix.
* ``share/ament_index/resource_index/parent_prefix_path/*`` name the builder's prefix.

No public tracker of the ``ros-*`` wheels was found to report it to (their metadata names no
project URL); rosdep-installed ROS (/opt/ros) does not have the defect.

This script replaces those paths with this interpreter's include dir
(``sysconfig.get_paths()['include']``), ``numpy.get_include()`` and ``sys.prefix``.
It is idempotent: once rewritten, nothing matches any more.

Usage: ``python tools/fix_ros_cmake_exports.py [--prefix PREFIX] [--check] [-v]``
(run it with the venv's python; PREFIX defaults to ``sys.prefix``).
"""

from __future__ import annotations

import argparse
import re
import sys
import sysconfig
from collections.abc import Iterator
from pathlib import Path

_BUILDER_PREFIX = r"/opt/python/cp3\d+-cp3\d+t?"
_NUMPY_INCLUDE_RE = re.compile(
    _BUILDER_PREFIX + r"/lib/python3\.\d+t?/site-packages/numpy/(?:_core/|core/)?include"
)
_PYTHON_INCLUDE_RE = re.compile(_BUILDER_PREFIX + r"/include/python3\.\d+t?")
_PREFIX_RE = re.compile(_BUILDER_PREFIX + r"(?![\w/.-])")
_ANY_RE = re.compile(r"/opt/python/cp3")


def numpy_include() -> str:
    """Return numpy's C include dir for this interpreter."""
    import numpy  # imported lazily: only this function needs it

    return str(numpy.get_include())


def candidate_files(prefix: Path) -> Iterator[Path]:
    """Yield the files under *prefix* that may name the wheel builder's paths."""
    share = prefix / "share"
    if not share.is_dir():
        return
    yield from sorted(share.glob("*/cmake/*.cmake"))
    yield from sorted(share.glob("ament_index/resource_index/parent_prefix_path/*"))


def rewrite(text: str, py_include: str, np_include: str, prefix: str) -> str:
    """Return *text* with every builder path replaced (the longest patterns first)."""
    text = _NUMPY_INCLUDE_RE.sub(lambda _m: np_include, text)
    text = _PYTHON_INCLUDE_RE.sub(lambda _m: py_include, text)
    return _PREFIX_RE.sub(lambda _m: prefix, text)


def fix_tree(
    prefix: Path, *, check: bool = False, verbose: bool = False
) -> tuple[int, list[Path]]:
    """Rewrite the files under *prefix*.

    Returns the number of files changed (or, with *check*, that would change) and
    the files that still name ``/opt/python/cp3...`` after rewriting.
    """
    py_include = sysconfig.get_paths()["include"]
    np_include = numpy_include()
    changed = 0
    leftovers: list[Path] = []
    for path in candidate_files(prefix):
        if not path.is_file():
            continue
        try:
            old = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        if not _ANY_RE.search(old):
            continue
        new = rewrite(old, py_include, np_include, str(prefix))
        if new != old:
            changed += 1
            if verbose:
                print(f"{'would fix' if check else 'fixed'}: {path}")
            if not check:
                path.write_text(new, encoding="utf-8")
        if _ANY_RE.search(new):
            leftovers.append(path)
    return changed, leftovers


def main(argv: list[str] | None = None) -> int:
    """Command line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--prefix", type=Path, default=Path(sys.prefix), help="venv prefix")
    parser.add_argument(
        "--check", action="store_true", help="only report; exit 1 if a fix is needed"
    )
    parser.add_argument("-v", "--verbose", action="store_true")
    args = parser.parse_args(argv)
    prefix: Path = args.prefix.resolve()
    changed, leftovers = fix_tree(prefix, check=args.check, verbose=args.verbose)
    for path in leftovers:
        print(f"warning: still names /opt/python: {path}", file=sys.stderr)
    verb = "need fixing" if args.check else "fixed"
    print(f"fix_ros_cmake_exports: {changed} file(s) {verb} under {prefix}")
    return 1 if args.check and changed else 0


if __name__ == "__main__":
    sys.exit(main())
