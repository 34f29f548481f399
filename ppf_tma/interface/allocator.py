"""Give freed memory back to the system: glibc's ``malloc_trim``.

A contact's filter is a few arrays of ``N`` floats; glibc serves arrays below its mmap
threshold (128 kB, raised up to 32 MB after the first large free) from its heap, and a heap
whose free pages sit between live ones is not returned to the system: a flood of 5000 ids
left the node 40 MB above its idle size after ``~/reset`` had dropped every contact.
``malloc_trim(0)`` releases every free page of every arena (``madvise``), about 1 ms for a
150 MB heap.  Elsewhere (musl, macOS) it is a no-op.
"""

from __future__ import annotations

import ctypes
import sys
from collections.abc import Callable
from functools import cache


@cache
def _malloc_trim() -> Callable[[int], int] | None:
    """glibc's ``malloc_trim``, or None where the C library has none."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        trim: Callable[[int], int] = ctypes.CDLL(None).malloc_trim
    except (AttributeError, OSError):
        return None
    return trim


def release_free_memory() -> bool:
    """Return the heap's free pages to the system; whether the C library could.

    :returns: True when ``malloc_trim`` ran (and released something or not).
    """
    trim = _malloc_trim()
    if trim is None:
        return False
    trim(0)
    return True
