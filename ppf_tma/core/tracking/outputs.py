"""The tracker's output for one bearing: a filter's estimate as an absolute
:class:`~ppf_tma.core.tracking.inputs.TrackOutput` (range, bearing, course, speed, the
solution's quality from the contact's recent scans (:mod:`ppf_tma.core.quality`), the
particles for display)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.filters import BearingFilter
from ppf_tma.core.models import bearing_of
from ppf_tma.core.quality import DEFAULT_THRESHOLDS, SolutionQuality, solution_quality
from ppf_tma.core.tracking.inputs import TrackOutput
from ppf_tma.core.tracking.scans import Scan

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
    history: Sequence[Scan] = (),
) -> TrackOutput:
    """The absolute output of an estimate.

    :param estimate: the estimate and its filter.
    :param ownship: the ownship state ``(4,)`` at *time_s*.
    :param time_s: the bearing's stamp.
    :param output_particles: most particles attached for display (0: none).
    :param status: the status (default: ``initialised`` after the first scan, else
        ``tracking``, or what the filter's legs say after a leg change,
        :meth:`~ppf_tma.core.manoeuvre.LegRecord.status`: ``leg change: leg 1 from 2420.0 s``
        at the bearing that accepted it, ``tracking: leg 1 from 2420.0 s`` after); a
        non-finite estimate is always ``non-finite estimate``.
    :param measured_rad: the true bearing the estimate used, radians (NaN: none).
    :param history: the contact's recent scans, oldest first, this estimate's last (for the
        quality; empty: the quality of the estimate alone).
    """
    flt, relative, covariance = estimate.flt, estimate.relative, estimate.covariance
    state = relative + ownship
    valid = bool(np.isfinite(state).all() and np.isfinite(covariance).all())
    if not valid:
        status = "non-finite estimate"
    elif status is None:
        status = flt.leg_record.status(0, time_s) or (
            "initialised" if flt.scans == 1 else "tracking"
        )
    particles, weights = published_particles(flt, ownship, output_particles)
    quality = scan_quality(
        state, covariance, ownship, time_s, history, flt.config.bearing_sigma_rad
    )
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
        particle_count=flt.particle_count,
        scans=flt.scans,
        valid=valid,
        status=status,
        ownship=ownship,
        measured_bearing_rad=_nautical(measured_rad),
        leg=int(flt.legs[0]),
        quality=int(quality.quality),
        range_sigma_m=float(quality.range_sigma_m),
        course_sigma_rad=float(quality.course_sigma_rad),
        speed_sigma_mps=float(quality.speed_sigma_mps),
        bearing_rate_residual_rad_s=float(quality.bearing_rate_residual_rad_s),
    )


def scan_quality(
    state: FloatArray,
    covariance: FloatArray,
    ownship: FloatArray,
    time_s: float,
    history: Sequence[Scan],
    sigma_rad: float,
) -> SolutionQuality:
    """The quality of one estimate from its contact's recent scans
    (:func:`~ppf_tma.core.quality.solution_quality`, 0-d arrays).

    :param state: absolute state ``(4,)``.
    :param covariance: ``(4, 4)``.
    :param ownship: the ownship state ``(4,)`` at *time_s*.
    :param time_s: the estimate's time, s.
    :param history: recent scans, oldest first (at most the thresholds' ``window_scans``
        are used, the most recent).
    :param sigma_rad: the bearing sigma of a scan without one of its own.
    """
    recent = list(history)[-DEFAULT_THRESHOLDS.window_scans :]
    if recent:
        times = np.array([s.time_s for s in recent])
        bearings = np.array([s.bearing_rad for s in recent])
        ownships = np.array([s.ownship for s in recent], dtype=np.float64)
        sigmas = np.array([s.sigma_or(sigma_rad) for s in recent])
    else:
        times, bearings, sigmas = np.zeros(0), np.zeros(0), np.zeros(0)
        ownships = np.zeros((0, 4))
    return solution_quality(state, covariance, ownship, time_s, times, bearings, ownships, sigmas)


def published_particles(
    flt: BearingFilter, ownship: FloatArray, limit: int
) -> tuple[FloatArray, FloatArray]:
    """At most *limit* absolute particles ``(M, 4)``, evenly strided, read from the
    component-major cloud, and their weights ``(M,)``.

    :param flt: the filter (R = 1).
    :param ownship: the ownship state ``(4,)``.
    :param limit: most particles (0: none).
    """
    if limit <= 0 or flt.particle_count == 0:  # none asked for, or a Kalman filter
        return np.zeros((0, 4)), np.zeros(0)
    cloud, log_w = flt.cloud_and_log_weights()
    if flt.particle_count > limit:
        index = np.linspace(0, flt.particle_count - 1, limit).astype(np.intp)
        cloud, log_w = cloud[:, index], log_w[index]
    return cloud.T + ownship, np.exp(log_w)
