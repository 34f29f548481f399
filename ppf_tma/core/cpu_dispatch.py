"""Which SIMD kernels numpy and OpenBLAS run on this CPU, and how to run those of a CPU
without AVX-512 here.

numpy (``numpy.show_runtime()``) and OpenBLAS choose their kernels on the CPU when they load,
so the last bits of ``exp``, ``log``, ``arctan2``, ``power`` and of LAPACK's ``inv``,
``cholesky``, ``solve`` depend on the CPU kind (:mod:`ppf_tma.core.tolerance`).
:func:`dispatch_signature` names what this process runs; :func:`env_without_avx512` is the
environment under which a new process on this machine runs what a CPU with AVX2 but no
AVX-512 runs (an AMD EPYC of the Zen 2/3 generations, a desktop Intel CPU):
``NPY_DISABLE_CPU_FEATURES`` lists every AVX-512 feature this CPU has (numpy refuses to
disable a feature the CPU lacks, so the list is computed, not fixed) and
``OPENBLAS_CORETYPE=Haswell`` picks OpenBLAS's AVX2 kernels.
"""

from __future__ import annotations

import ctypes
import importlib
from pathlib import Path
from typing import Any

import numpy as np

umath: Any = importlib.import_module("numpy._core._multiarray_umath")
"""numpy's C core, whose ``__cpu_features__`` and ``__cpu_dispatch__`` say what it found
(private names, the ones ``numpy.show_runtime()`` reads)."""

AVX2_BLAS_CORE = "Haswell"
"""The OpenBLAS kernels of a CPU with AVX2 and FMA but no AVX-512 (AMD Zen runs them too)."""


def cpu_features() -> list[str]:
    """The CPU features numpy found on this CPU (``AVX2``, ``AVX512F``, ``X86_V4``, …)."""
    return [name for name, present in umath.__cpu_features__.items() if present]


def simd_targets() -> list[str]:
    """The dispatch targets numpy runs here beyond its baseline (``numpy.show_runtime()``'s
    ``found``; features disabled by ``NPY_DISABLE_CPU_FEATURES`` are left out)."""
    features = umath.__cpu_features__
    return [t for t in umath.__cpu_dispatch__ if features.get(t, False)]


def openblas_core() -> str:
    """The OpenBLAS kernel set numpy's OpenBLAS runs (``SkylakeX``, ``Haswell``, …), or
    ``unknown`` where it cannot be asked (no ``/proc``, another BLAS)."""
    np.linalg.norm(np.ones(2))  # numpy.linalg has loaded its BLAS
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return "unknown"
    libs = {line.split()[-1] for line in maps.splitlines() if "openblas" in line.lower()}
    for lib in sorted(libs):
        try:
            handle = ctypes.CDLL(lib)
        except OSError:
            continue
        for symbol in ("scipy_openblas_get_corename64_", "openblas_get_corename"):
            func = getattr(handle, symbol, None)
            if func is not None:
                func.restype = ctypes.c_char_p
                return bytes(func()).decode()
    return "unknown"


def dispatch_signature() -> str:
    """numpy's version and SIMD targets and OpenBLAS's kernels in one line: two processes
    with the same signature (and the same package) compute the same bytes."""
    targets = ",".join(simd_targets()) or "baseline only"
    return f"numpy {np.__version__} SIMD {targets}; OpenBLAS {openblas_core()}"


def env_without_avx512() -> dict[str, str]:
    """The environment variables that make a new process here run what a CPU with AVX2 and
    no AVX-512 runs (empty on a CPU without AVX-512: it already does)."""
    present = cpu_features()
    avx512 = [f for f in present if f.startswith("AVX512") or f == "X86_V4"]
    if not avx512:
        return {}
    env = {"NPY_DISABLE_CPU_FEATURES": " ".join(avx512)}
    if "AVX2" in present and "FMA3" in present:
        env["OPENBLAS_CORETYPE"] = AVX2_BLAS_CORE
    return env
