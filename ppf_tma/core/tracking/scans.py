"""A bearing aligned with the odometry (a *scan*), the window a tentative contact initiates
its track from, and a new contact's filter configuration.

Track initiation over ``init_scans`` bearings (:mod:`ppf_tma.core.initiation`): a new
contact is *tentative* and holds its first ``init_scans`` scans (bearings with their ownship
states).  When the last of them arrives its filter is initiated from all of them at once (the
prior centred on a bearing they agree on, a bearing they reject predicted across) and the
tracker answers that bearing with one estimate per held bearing, in stamp order, each with
its own stamp and ``scans`` (a rejected one has the status :data:`REJECTED_AT_INITIATION`),
so every bearing still gets one estimate.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.filters import BearingFilter, FilterConfig
from ppf_tma.core.filters.moments import Estimate
from ppf_tma.core.initiation import initiate
from ppf_tma.core.models import CONICAL, RELATIVE, wrap_angle
from ppf_tma.core.tracking.inputs import BearingInput
from ppf_tma.core.tracking.mounts import AT_REFERENCE, SensorMount
from ppf_tma.core.tracking.odometry import OdometryBuffer

REJECTED_AT_INITIATION = "rejected at initiation"
"""The status of an estimate whose bearing the initiation's consensus rejected."""


@dataclass(frozen=True)
class Scan:
    """A bearing aligned with the odometry: true (a ``RELATIVE`` bearing plus the ownship
    heading at its stamp), wrapped, with the ownship state at its stamp.  A ``CONICAL``
    bearing keeps its cone angle and the array axis's true heading instead
    (:mod:`ppf_tma.core.conical`; its true bearing, NaN here, is the hypothesis's reading:
    :mod:`ppf_tma.core.tracking.ambiguity`)."""

    bearing_rad: float
    ownship: FloatArray
    time_s: float
    sigma_rad: float | None
    """The message's sigma (None: the filter's; a cone angle's broadside sigma)."""
    cone_rad: float | None = None
    """A ``CONICAL`` bearing's cone angle in ``[0, pi]`` (None: a true bearing)."""
    axis_rad: float = math.nan
    """The array axis's true heading at the stamp, nautical (``CONICAL`` only)."""

    @property
    def conical(self) -> bool:
        """Whether the scan is a towed array's cone angle."""
        return self.cone_rad is not None

    def sigma_or(self, default_rad: float) -> float:
        """The message's sigma, or *default_rad* (the tracker's ``bearing_sigma_deg`` in
        radians) when it gave none.

        :param default_rad: the sigma of a message without one, radians.
        """
        return default_rad if self.sigma_rad is None else self.sigma_rad


def aligned(
    bearing: BearingInput, odometry: OdometryBuffer, mount: SensorMount = AT_REFERENCE
) -> Scan | str:
    """A validated bearing aligned with the odometry (interpolated or extrapolated within
    ``max_odom_age``), or why not.

    The observer is the sensor: the ownship state moved by the *mount*'s lever arm; a
    ``RELATIVE`` bearing is turned by the heading and the mount's axis
    (:mod:`ppf_tma.core.tracking.mounts`); a ``CONICAL`` one keeps its cone angle with the
    axis's true heading (the ownship heading plus the mount's axis).

    :param bearing: the bearing.
    :param odometry: the buffered odometry.
    :param mount: the mount of the bearing's sensor.
    """
    t = float(bearing.time_s)
    at = odometry.at(t)
    if isinstance(at, str):
        return at
    ownship, heading = at
    if mount.has_lever_arm:
        ownship = mount.observer(ownship, heading, odometry.heading_rate(t))
    sigma = float(bearing.sigma_rad) if bearing.sigma_rad > 0.0 else None
    if bearing.reference == CONICAL:
        cone = min(max(float(bearing.bearing_rad), 0.0), math.pi)
        axis = float(wrap_angle(mount.axis_heading(heading)))
        return Scan(math.nan, ownship, t, sigma, cone, axis)
    z = float(bearing.bearing_rad)
    if bearing.reference == RELATIVE:
        z = mount.true_bearing(z, heading)
    return Scan(float(wrap_angle(z)), ownship, t, sigma)


def contact_filter_config(base: FilterConfig, first_sigma_rad: float | None) -> FilterConfig:
    """A new contact's filter configuration: the prior's bearing spread is the first
    message's sigma when it has one, else the configured one.

    :param base: the tracker's filter configuration.
    :param first_sigma_rad: the first bearing's sigma (None: none given).
    """
    if first_sigma_rad is None:
        return base
    return replace(base, prior=replace(base.prior, bearing_sigma_rad=first_sigma_rad))


def initiated(
    flt: BearingFilter, scans: list[Scan], init_scans: int
) -> Iterator[tuple[Scan, Estimate, str | None]]:
    """Initiate a new filter from a tentative contact's scans
    (:func:`ppf_tma.core.initiation.initiate`): yields each scan with its estimate and status
    (:data:`REJECTED_AT_INITIATION` or None), in stamp order.

    :param flt: the contact's new filter (one run).
    :param scans: its held scans.
    :param init_scans: ``init_scans`` it was created with.
    :raises ValueError: when the filter refuses a scan (the ones before were yielded).
    """
    window = initiate(
        flt,
        [s.bearing_rad for s in scans],
        [s.time_s for s in scans],
        [s.ownship for s in scans],
        init_scans,
        sigmas_rad=[s.sigma_rad for s in scans],
        with_covariance=True,
    )
    for w, est, decision in window:
        yield scans[w], est, REJECTED_AT_INITIATION if decision.rejected[0, w] else None
