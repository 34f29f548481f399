"""The ament index of ``AMENT_PREFIX_PATH``, read the way ``ament_index_python`` reads it.

A package is installed under the first prefix of ``AMENT_PREFIX_PATH`` that has the marker
``share/ament_index/resource_index/packages/<package>``; its share directory is
``<prefix>/share/<package>`` (``$(find-pkg-share)``) and its node executables are in
``<prefix>/lib/<package>`` (``<node pkg=... exec=...>``, ``ros2 run``).  Launch files are found
in the share directory the way ``ros2 launch <package> <file>`` finds them
(``ros2launch.api.get_share_file_path_from_package``: a walk that does not follow directory
symlinks; the file name must be unique).
"""

from __future__ import annotations

import os
from pathlib import Path

MARKERS = Path("share") / "ament_index" / "resource_index" / "packages"


class PackageNotFound(LookupError):
    """A package, executable or file that the ament index does not have."""


def prefixes(ament_prefix_path: str) -> list[Path]:
    """The prefixes of an ``AMENT_PREFIX_PATH`` value, in order (empty entries dropped).

    :param ament_prefix_path: the variable's value.
    """
    return [Path(p) for p in ament_prefix_path.split(os.pathsep) if p]


def package_prefix(package: str, ament_prefix_path: str) -> Path:
    """The prefix a package is installed under.

    :param package: the package name.
    :param ament_prefix_path: the ``AMENT_PREFIX_PATH`` to search.
    :raises PackageNotFound: when no prefix has the package's marker.
    """
    searched = prefixes(ament_prefix_path)
    for prefix in searched:
        if (prefix / MARKERS / package).is_file():
            return prefix
    where = ", ".join(str(p) for p in searched) or "nothing (AMENT_PREFIX_PATH is empty)"
    raise PackageNotFound(f"package '{package}' not found in the ament index; searched {where}")


def package_share(package: str, ament_prefix_path: str) -> Path:
    """``<prefix>/share/<package>`` (what ``$(find-pkg-share PACKAGE)`` gives).

    :param package: the package name.
    :param ament_prefix_path: the ``AMENT_PREFIX_PATH`` to search.
    :raises PackageNotFound: for a package not in the index.
    """
    return package_prefix(package, ament_prefix_path) / "share" / package


def package_executable(package: str, executable: str, ament_prefix_path: str) -> Path:
    """``<prefix>/lib/<package>/<executable>``, which must be an executable file.

    :param package: the package name.
    :param executable: the executable's name.
    :param ament_prefix_path: the ``AMENT_PREFIX_PATH`` to search.
    :raises PackageNotFound: for a package not in the index or a missing executable.
    """
    lib = package_prefix(package, ament_prefix_path) / "lib" / package
    path = lib / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        found = sorted(p.name for p in lib.iterdir()) if lib.is_dir() else []
        raise PackageNotFound(
            f"executable '{executable}' not found in package '{package}' ({lib}: "
            f"{', '.join(found) or 'no executables'})"
        )
    return path


def find_share_file(package: str, file_name: str, ament_prefix_path: str) -> Path:
    """The one file named *file_name* below the package's share directory.

    :param package: the package name.
    :param file_name: e.g. ``tracking.launch.xml``.
    :param ament_prefix_path: the ``AMENT_PREFIX_PATH`` to search.
    :raises PackageNotFound: for a missing package, no such file, or several.
    """
    share = package_share(package, ament_prefix_path)
    matches = [
        Path(root) / name
        for root, _, files in os.walk(share)
        for name in sorted(files)
        if name == file_name
    ]
    if not matches:
        raise PackageNotFound(
            f"file '{file_name}' was not found in the share directory of package '{package}' "
            f"which is at '{share}'"
        )
    if len(matches) > 1:
        raise PackageNotFound(
            f"file '{file_name}' was found more than once in the share directory of package "
            f"'{package}': {', '.join(str(m) for m in matches)}"
        )
    return matches[0]
