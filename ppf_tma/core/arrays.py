"""The numpy array types the package annotates with, each named once.

A ``FloatArray`` holds float64 values (states, bearings, weights), an ``IntArray`` int64
counts or run indices, a ``BoolArray`` masks (detections, gates), a ``ComplexArray`` complex128
values.  An index array of numpy's own ``intp`` is annotated where it is made.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
ComplexArray = npt.NDArray[np.complex128]
