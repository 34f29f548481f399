"""The tracker core: configuration, inputs and outputs, odometry buffer, contacts, tracker."""

from __future__ import annotations

from ppf_tma.core.tracking.config import TrackerConfig
from ppf_tma.core.tracking.contacts import contact_key, contact_phase, contact_rng
from ppf_tma.core.tracking.inputs import (
    BearingInput,
    OdometrySample,
    Rejection,
    TrackOutput,
    TrackResult,
    validate_bearing,
    validate_odometry,
)
from ppf_tma.core.tracking.odometry import OdometryBuffer
from ppf_tma.core.tracking.tracker import Tracker

__all__ = [
    "BearingInput",
    "OdometryBuffer",
    "OdometrySample",
    "Rejection",
    "TrackOutput",
    "TrackResult",
    "Tracker",
    "TrackerConfig",
    "contact_key",
    "contact_phase",
    "contact_rng",
    "validate_bearing",
    "validate_odometry",
]
