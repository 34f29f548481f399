"""The numpy array types the package annotates with, each named once.

A ``FloatArray`` holds float64 values (states, bearings, weights), an ``IntArray`` int64
counts or run indices, a ``BoolArray`` masks (detections, gates), a ``ComplexArray`` complex128
values, an ``IndexArray`` numpy's own ``intp`` indices (``flatnonzero``, ``argsort``,
``searchsorted``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
ComplexArray = npt.NDArray[np.complex128]
IndexArray = npt.NDArray[np.intp]
