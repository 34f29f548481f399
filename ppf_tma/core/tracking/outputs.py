"""The tracker's output for one bearing: a filter's estimate as an absolute
:class:`~ppf_tma.core.tracking.inputs.TrackOutput` (range, bearing, course, speed, the
particles for display)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ppf_tma.core.filters import BearingFilter
from ppf_tma.core.models import bearing_of
from ppf_tma.core.tracking.inputs import FloatArray, TrackOutput

TWO_PI = 2.0 * math.pi


def _nautical(angle_rad: float) -> float:
    """An angle in ``[0, 2 pi)``."""
    return float(np.mod(angle_rad, TWO_PI))


@dataclass(frozen=True)
class TrackedEstimate:
    """One contact's estimate, relative to the ownship.

    :param contact_id: the contact.
    :param filter_name: the name of its filter.
    :param flt: the filter (read for its scans and particles now).
    :param relative: relative state ``(4,)``.
    :param covariance: its covariance ``(4, 4)``.
    """

    contact_id: str
    filter_name: str
    flt: BearingFilter
    relative: FloatArray
    covariance: FloatArray


def track_output(
    estimate: TrackedEstimate,
    ownship: FloatArray,
    time_s: float,
    output_particles: int,
    status: str | None = None,
    measured_rad: float = float("nan"),
) -> TrackOutput:
    """The absolute output of an estimate.

    :param estimate: the estimate and its filter.
    :param ownship: the ownship state ``(4,)`` at *time_s*.
    :param time_s: the bearing's stamp.
    :param output_particles: most particles attached for display (0: none).
    :param status: the status (default: ``initialised`` after the first scan, else
        ``tracking``); a non-finite estimate is always ``non-finite estimate``.
    :param measured_rad: the true bearing the estimate used, radians (NaN: none).
    """
    flt, relative, covariance = estimate.flt, estimate.relative, estimate.covariance
    state = relative + ownship
    valid = bool(np.isfinite(state).all() and np.isfinite(covariance).all())
    if not valid:
        status = "non-finite estimate"
    elif status is None:
        status = "initialised" if flt.scans == 1 else "tracking"
    particles, weights = published_particles(flt, ownship, output_particles)
    return TrackOutput(
        time_s=time_s,
        contact_id=estimate.contact_id,
        filter=estimate.filter_name,
        state=state,
        covariance=covariance,
        range_m=float(math.hypot(relative[0], relative[2])),
        bearing_rad=_nautical(float(bearing_of(relative))),
        course_rad=_nautical(math.atan2(state[1], state[3])),
        speed_mps=float(math.hypot(state[1], state[3])),
        particles=particles,
        particle_weights=weights,
        particle_count=flt.n,
        scans=flt.scans,
        valid=valid,
        status=status,
        ownship=ownship,
        measured_bearing_rad=_nautical(measured_rad),
        leg=int(flt.legs[0]),
    )


def published_particles(
    flt: BearingFilter, ownship: FloatArray, limit: int
) -> tuple[FloatArray, FloatArray]:
    """At most *limit* absolute particles ``(M, 4)``, evenly strided, read from the
    component-major cloud, and their weights ``(M,)``.

    :param flt: the filter (R = 1).
    :param ownship: the ownship state ``(4,)``.
    :param limit: most particles (0: none).
    """
    if limit <= 0 or flt.n == 0:  # none asked for, or a Kalman filter
        return np.zeros((0, 4)), np.zeros(0)
    cloud, log_w = flt.cloud_and_log_weights()
    if flt.n > limit:
        index = np.linspace(0, flt.n - 1, limit).astype(np.intp)
        cloud, log_w = cloud[:, index], log_w[index]
    return cloud.T + ownship, np.exp(log_w)
