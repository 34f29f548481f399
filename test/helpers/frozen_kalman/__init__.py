"""A frozen copy of the Kalman-family filters as they were before gating and robust updates
(main at a4c3b73), for ``test_core_kalman_bit_identity``: with the Gaussian likelihood and
the gate off, today's filters must give these numbers bit for bit.  Only the imports were
changed (to this package); do not edit."""

from __future__ import annotations

from helpers.frozen_kalman.ekf import ExtendedKalmanFilter
from helpers.frozen_kalman.mpekf import ModifiedPolarEKF
from helpers.frozen_kalman.rpekf import RangeParameterisedEKF
from helpers.frozen_kalman.ukf import UnscentedKalmanFilter

FROZEN = {
    "ekf": ExtendedKalmanFilter,
    "mpekf": ModifiedPolarEKF,
    "rpekf": RangeParameterisedEKF,
    "ukf": UnscentedKalmanFilter,
}
