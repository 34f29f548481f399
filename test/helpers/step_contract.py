"""The one table of bad ``step`` inputs and the errors every filter family raises for them.

The particle filters' tests and the Kalman filters' contract tests both hold their filters to
this table, so the families share one contract instead of two copies of it.
"""

import math

import numpy as np

#: (keyword arguments that replace a good step's, the start of the ``ValueError`` it raises)
BAD_STEP_INPUTS: list[tuple[dict[str, object], str]] = [
    ({"bearing_rad": math.nan}, "bearing_rad must be finite"),
    ({"bearing_rad": math.inf}, "bearing_rad must be finite"),
    ({"bearing_rad": [1.0, 2.0]}, "bearing_rad must be a scalar"),
    ({"ownship": np.zeros(3)}, "ownship must have shape"),
    ({"ownship": np.array([0, math.nan, 0, 0])}, "ownship state must be finite"),
    ({"time_s": 0.0}, "dt_s must be finite and > 0"),
    ({"time_s": -5.0}, "dt_s must be finite and > 0"),
    ({"time_s": math.nan}, "time_s must be finite"),
    ({"sigma_rad": 0.0}, "sigma_rad must be finite and > 0"),
    ({"sigma_rad": -0.1}, "sigma_rad must be finite and > 0"),
]
