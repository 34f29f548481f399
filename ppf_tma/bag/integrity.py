"""Integrity checks of a bag's storage files: the mcap CRCs, sqlite3's own integrity check.

* **mcap**: :func:`ppf_tma.bag.mcap_crc.verify`: the summary CRC always (cheap: the summary
  only), and with ``full`` every chunk (header against the chunk index; decompression and
  CRC by the ``mcap`` library's validating reader; size; its message index records) and the
  data section CRC.  A file written without CRCs
  (rosbags before this project sealed its files, some other writers) is still checked for
  framing and decompression, and the result says which CRCs were missing.
* **sqlite3**: ``PRAGMA integrity_check`` (with ``full`` only): it finds damaged pages, B-trees
  and indexes, not a changed byte inside a message (sqlite3 keeps no checksum of the data).
"""

from __future__ import annotations

import sqlite3
from collections.abc import Sequence
from pathlib import Path

from ppf_tma.bag import mcap_crc
from ppf_tma.bag.errors import BagError, one_line
from ppf_tma.bag.mcap_layout import damaged

SQLITE_SCOPE = "B-tree structure only: message bytes carry no checksum in sqlite3"


def check_sqlite(path: Path) -> str:
    """``PRAGMA integrity_check`` of a ``.db3`` file, opened read-only.

    :param path: the file.
    :returns: a description of what was checked.
    :raises BagError: naming the file and sqlite3's first complaint.
    """
    try:
        db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
        try:
            rows = [str(r[0]) for r in db.execute("PRAGMA integrity_check")]
        finally:
            db.close()
    except sqlite3.Error as exc:
        raise damaged(path, f"sqlite3 integrity check failed ({one_line(exc)})") from None
    if rows != ["ok"]:
        first = one_line(rows[0]) if rows else "no answer"
        raise damaged(
            path, f"sqlite3 integrity check failed ({len(rows)} problems; first: {first})"
        )
    return f"ok: PRAGMA integrity_check ({SQLITE_SCOPE})"


def check_files(storage: str, files: Sequence[Path], full: bool) -> list[str]:
    """Check a bag's storage files.

    :param storage: ``mcap`` or ``sqlite3``.
    :param files: the storage files.
    :param full: the whole check (False: only what is cheap, the mcap summary CRC).
    :returns: one description per file (``name: what was verified``).
    :raises BagError: one line naming the damaged file and, for mcap, chunk or section.
    """
    out = []
    for path in files:
        if not path.is_file():
            raise BagError(f"{path}: missing storage file")
        if storage == "mcap":
            out.append(f"{path.name}: {mcap_crc.verify(path, full).describe()}")
        elif full:
            out.append(f"{path.name}: {check_sqlite(path)}")
    return out


def seal_files(storage: str, files: Sequence[Path]) -> None:
    """Write the CRCs into freshly closed mcap files (sqlite3 needs nothing).

    :param storage: ``mcap`` or ``sqlite3``.
    :param files: the storage files.
    """
    if storage == "mcap":
        for path in files:
            mcap_crc.seal(path)
