"""The version of the code that computes a chunk's numbers (cache keys, Dask workers).

:func:`code_version` is the package version, the Python, numpy and scipy versions (numbers
may change with any of them), and a sha256 of the source of every module of ``ppf_tma/core``
except :data:`RESULT_FREE`, the modules that only move, count or store numbers and never
compute one.  So it changes whenever a filter, the simulation or a metric changes, and a
cached chunk or a Dask worker with other code is never mistaken for this one.  Hashing a
little too much (e.g. a docstring) only costs a recomputation.
"""

from __future__ import annotations

import functools
import hashlib
import sys
from pathlib import Path

import numpy as np
import scipy

import ppf_tma

CORE_DIR = Path(__file__).resolve().parent
"""The directory whose sources are hashed."""
RESULT_FREE = frozenset(
    {
        "chunk_cache.py",
        "closing.py",
        "code_version.py",
        "dask_executor.py",
        "executors.py",
        "progress.py",
        "simulation.py",
        "cpu_dispatch.py",
        "tolerance.py",
        "tracking",
        "quality.py",
        "advice.py",
        "advice_legs.py",
        "advice_scores.py",
    }
)
"""Modules (and packages) of ``ppf_tma/core`` that compute no Monte Carlo number: the
executors and their ``with`` block (``closing``), the cache, the progress bar, the comparison
of results and the CPU's kernels (``tolerance``, ``cpu_dispatch``), the sim node's event stream
and the tracker's logic (``test_chunk_cache`` checks that the Monte Carlo runner imports none
of the last two)."""


def hashed_sources(root: Path = CORE_DIR) -> list[Path]:
    """The source files :func:`code_version` hashes, in a stable order.

    :param root: the core package's directory.
    """
    files = []
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(root).parts
        if parts[0] in RESULT_FREE or "__pycache__" in parts:
            continue
        files.append(path)
    return files


def source_digest(root: Path = CORE_DIR) -> str:
    """sha256 of the hashed sources (their paths relative to *root* and their bytes).

    :param root: the core package's directory.
    """
    digest = hashlib.sha256()
    for path in hashed_sources(root):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()


@functools.cache
def code_version() -> str:
    """``<package version>+<16 hex digits>``: the package, the interpreter, numpy and scipy
    versions and :func:`source_digest` (computed once per process)."""
    python = ".".join(str(v) for v in sys.version_info[:2])
    text = (
        f"ppf_tma {ppf_tma.__version__}; python {python}; numpy {np.__version__}; "
        f"scipy {scipy.__version__}; core {source_digest()}"
    )
    return f"{ppf_tma.__version__}+{hashlib.sha256(text.encode()).hexdigest()[:16]}"
