"""A directory of finished chunks, so that a study killed halfway resumes where it stopped.

A chunk's file is named by :func:`chunk_key`, the sha256 of everything that determines its
numbers: the scenario (its ``repr``, every field), the cell (:class:`CellSpec`) and the
filter configuration it makes, the seed, the run indices, whether the NEES is computed, and
:func:`~ppf_tma.core.code_version.code_version` (package, Python, numpy and scipy versions and
a hash of the core's sources).  The divergence threshold is not part of it: a chunk stores
errors, and the threshold is applied to them afterwards.

The file is ``<key>.<sha256 of its bytes>.npz``, written to a temporary file and moved into
place with :func:`os.replace`, so a killed writer leaves no partial ``.npz``.  Reading checks
the checksum in the name, then the arrays (names, dtypes, shapes, the key stored inside); a
file that fails any check is logged, deleted and recomputed, never trusted.  The cache is
written by the process that runs the study (the Dask client, not the workers), so a cluster's
workers need no shared file system.
"""

from __future__ import annotations

import hashlib
import io
import logging
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ppf_tma.core.cell_results import ChunkOutput
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.code_version import code_version
from ppf_tma.core.scenario import Scenario

CACHE_FORMAT = 3
"""Version of the file layout (part of every key; 2: the gated scans per run; 3: the legs
and the first leg change's scan per run)."""
ARRAYS = ("errors_m", "map_errors_m", "nees")
COUNTS = ("gated_scans", "legs", "first_leg_scan")
SCALARS = ("filter_seconds", "seconds")

log = logging.getLogger(__name__)


class CorruptChunk(Exception):
    """A cache file that failed a check (the message says which)."""


def chunk_key(
    scenario: Scenario,
    spec: CellSpec,
    seed: int,
    run_indices: tuple[int, ...],
    with_nees: bool,
    version: str | None = None,
) -> str:
    """The sha256 (hex) naming a chunk's cache file.

    :param scenario: the cell's scenario.
    :param spec: the cell.
    :param seed: the study's seed.
    :param run_indices: the chunk's runs.
    :param with_nees: whether the NEES is computed.
    :param version: the code version (default: this process's :func:`code_version`).
    """
    text = repr(
        (
            CACHE_FORMAT,
            version or code_version(),
            scenario,
            spec,
            spec.filter_config(scenario),
            int(seed),
            tuple(int(r) for r in run_indices),
            bool(with_nees),
        )
    )
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class CacheStats:
    """What a cache did during a study.

    :param reused: chunks read from the cache.
    :param computed: chunks computed (and written).
    :param corrupt: files that failed a check and were deleted (their chunks recomputed).
    """

    reused: int = 0
    computed: int = 0
    corrupt: int = 0

    def text(self) -> str:
        """One line for the log."""
        return (
            f"{self.reused} chunks reused, {self.computed} computed, "
            f"{self.corrupt} corrupt files recomputed"
        )


class ChunkCache:
    """Finished chunks in a directory (created if missing).

    :param directory: where the files are.
    """

    def __init__(self, directory: Path) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.stats = CacheStats()
        self._index: dict[str, list[Path]] | None = None

    def files(self, key: str) -> list[Path]:
        """The files stored under *key* (normally at most one).

        The directory is listed once, on the first call (this process is its only writer
        while a study runs), so looking up every chunk of a big study stays linear.

        :param key: a :func:`chunk_key`.
        """
        if self._index is None:
            self._index = {}
            for path in sorted(self.directory.glob("*.*.npz")):
                self._index.setdefault(path.name.split(".")[0], []).append(path)
        return list(self._index.get(key, []))

    def load(self, key: str, shape: tuple[int, int]) -> ChunkOutput | None:
        """The chunk stored under *key*, or None (missing, or corrupt: then deleted).

        :param key: a :func:`chunk_key`.
        :param shape: the chunk's ``(runs, scans)``.
        """
        for path in self.files(key):
            try:
                output = read_chunk(path, key, shape)
            except (CorruptChunk, OSError) as exc:
                log.warning("cache: %s is corrupt (%s); recomputing it", path, exc)
                self.stats.corrupt += 1
                path.unlink(missing_ok=True)
                self._forget(key, path)
                continue
            self.stats.reused += 1
            return output
        return None

    def save(self, key: str, output: ChunkOutput) -> Path:
        """Store a computed chunk under *key* (atomically); return its path.

        :param key: a :func:`chunk_key`.
        :param output: the chunk's output.
        """
        data = chunk_bytes(key, output)
        path = self.directory / f"{key}.{hashlib.sha256(data).hexdigest()}.npz"
        tmp = self.directory / f".{key}.{os.getpid()}.tmp"
        with open(tmp, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, path)
        self.stats.computed += 1
        if self._index is not None:
            self._index.setdefault(key, []).append(path)
        return path

    def _forget(self, key: str, path: Path) -> None:
        if self._index is not None and path in self._index.get(key, []):
            self._index[key].remove(path)


def chunk_bytes(key: str, output: ChunkOutput) -> bytes:
    """The ``.npz`` bytes of a chunk (its arrays, its timings and its key).

    :param key: the chunk's key.
    :param output: the chunk's output.
    """
    buffer = io.BytesIO()
    np.savez(
        buffer,
        key=np.array(key),
        errors_m=output.errors_m,
        map_errors_m=output.map_errors_m,
        nees=output.nees,
        gated_scans=_counts(output.gated_scans, output.errors_m.shape[0], 0),
        legs=_counts(output.legs, output.errors_m.shape[0], 0),
        first_leg_scan=_counts(output.first_leg_scan, output.errors_m.shape[0], -1),
        filter_seconds=np.float64(output.filter_seconds),
        seconds=np.float64(output.seconds),
    )
    return buffer.getvalue()


def read_chunk(path: Path, key: str, shape: tuple[int, int]) -> ChunkOutput:
    """Read and check a chunk's file.

    :param path: the file, ``<key>.<sha256>.npz``.
    :param key: the key it must hold.
    :param shape: the ``(runs, scans)`` of its arrays.
    :raises CorruptChunk: when a check fails.
    """
    data = path.read_bytes()
    expected = path.name.split(".")[1]
    if hashlib.sha256(data).hexdigest() != expected:
        raise CorruptChunk(f"the sha256 of its {len(data)} bytes is not the one in its name")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in ("key", *ARRAYS, *COUNTS, *SCALARS)}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise CorruptChunk(f"not a chunk archive: {exc}") from None
    if str(arrays["key"]) != key:
        raise CorruptChunk("it holds another chunk's key")
    for name in ARRAYS:
        value = arrays[name]
        if value.dtype != np.float64 or value.shape != shape:
            raise CorruptChunk(f"{name} is {value.dtype} {value.shape}, not float64 {shape}")
    for name in COUNTS:
        value = arrays[name]
        if value.dtype != np.int64 or value.shape != shape[:1]:
            raise CorruptChunk(f"{name} is {value.dtype} {value.shape}, not int64 {shape[:1]}")
    return ChunkOutput(
        arrays["errors_m"],
        arrays["map_errors_m"],
        arrays["nees"],
        float(arrays["filter_seconds"]),
        float(arrays["seconds"]),
        arrays["gated_scans"],
        arrays["legs"],
        arrays["first_leg_scan"],
    )


def _counts(values: npt.ArrayLike | None, runs: int, missing: int) -> npt.NDArray[np.int64]:
    """A per-run count as int64 ``(runs,)`` (``missing`` everywhere when None)."""
    if values is None:
        return np.full(runs, missing, dtype=np.int64)
    return np.asarray(values, dtype=np.int64)
