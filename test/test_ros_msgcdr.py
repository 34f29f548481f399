"""The tracker's CDR writer (``ppf_tma.ros.msgcdr``) gives rmw's bytes: for every output of a
tracked contact and for the edge values (empty and multi-byte strings of every length modulo
the alignment, NaN and infinite floats, stamps up to int32 seconds), the same bytes as
``serialize_message`` of the message that ``msgfill`` fills from the same fields, but the
padding (rmw's holds what its reused buffer held before: ours is zeros); a bad field is refused
by name, as rclpy's setters refuse it."""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")  # the ROS venvs only

from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import TrackEstimate
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import PointCloud2

from ppf_tma.core.datum import GeoPoint
from ppf_tma.core.tracking import (
    BearingInput,
    OdometrySample,
    Tracker,
    TrackerConfig,
    TrackOutput,
)
from ppf_tma.interface import messages
from ppf_tma.interface.geodesy import LocalFrame
from ppf_tma.ros.msgcdr import CdrEncoder
from ppf_tma.ros.msgfill import Refill, build

pytestmark = pytest.mark.distro

ESTIMATE = CdrEncoder(TrackEstimate)
ODOMETRY = CdrEncoder(Odometry)


@functools.cache
def _tracked_outputs(scans: int = 40) -> list[TrackOutput]:
    """The shipped tracker's outputs on one contact, 1 Hz, the ownship turning at 20 s."""
    tracker = Tracker(TrackerConfig())
    rng = np.random.default_rng(7)
    outputs = []
    for k in range(scans):
        t = float(k)
        east, north = 5.0 * min(t, 20.0), 5.0 * max(t - 20.0, 0.0)
        ve, vn = (5.0, 0.0) if k < 20 else (0.0, 5.0)
        tracker.add_odometry(OdometrySample(t, (east, ve, north, vn), math.atan2(ve, vn)))
        rel = (3000.0 + 2.0 * t - east, 8000.0 - 3.0 * t - north)
        bearing = math.atan2(*rel) + float(rng.normal(0.0, math.radians(1.0)))
        for result in tracker.process_bearing(BearingInput(t, "contact-7", bearing)):
            if isinstance(result, TrackOutput):
                outputs.append(result)
    return outputs


def _same_bytes(encoder: CdrEncoder, msg_type: type, fields: dict[str, Any]) -> bytes:
    """The encoder's bytes, checked against rmw's of the filled message: the same length, the
    same bytes but the padding (zeros here, rmw's reused buffer's there)."""
    data = encoder(fields)
    pads = set(encoder.padding(fields))
    assert all(data[i] == 0 for i in pads)
    for msg in (build(msg_type, fields), Refill(msg_type)(fields)):
        rmw = serialize_message(msg)
        assert len(data) == len(rmw)
        differ = [i for i, (a, b) in enumerate(zip(data, rmw, strict=True)) if a != b]
        assert set(differ) <= pads, f"bytes {sorted(set(differ) - pads)} differ"
    return data


def test_the_tracker_outputs_serialise_to_rmw_bytes() -> None:
    outputs = _tracked_outputs()
    assert len(outputs) >= 30
    geo = LocalFrame(GeoPoint(59.9, 10.7, 0.0))
    for output in outputs:
        for frame, datum in (("map", None), ("odom_world", geo), ("", None)):
            data = _same_bytes(
                ESTIMATE, TrackEstimate, messages.track_estimate_fields(output, frame, datum)
            )
            back = deserialize_message(data, TrackEstimate)
            assert back.contact_id == output.contact_id and back.scans == output.scans
            _same_bytes(ODOMETRY, Odometry, messages.track_odometry_fields(output, frame))


@settings(max_examples=150, deadline=None)
@given(
    contact=st.text(max_size=9),
    frame=st.text(alphabet="ab_/é", max_size=9),
    status=st.text(max_size=12),
    time_s=st.floats(0.0, 2.1e9),  # int32 seconds
    value=st.floats(allow_nan=True, allow_infinity=True, width=64),
    count=st.integers(0, 2**32 - 1),
    flag=st.booleans(),
)
def test_any_strings_and_floats_serialise_to_rmw_bytes(
    contact: str, frame: str, status: str, time_s: float, value: float, count: int, flag: bool
) -> None:
    output = _tracked_outputs(3)[-1]
    edge = dataclasses.replace(
        output,
        time_s=time_s,
        contact_id=contact,
        status=status,
        range_sigma_m=value,
        speed_sigma_mps=-value,
        scans=count,
        valid=flag,
        state=np.array([value, 1.0, -2.0, value]),
    )
    _same_bytes(ESTIMATE, TrackEstimate, messages.track_estimate_fields(edge, frame))
    if math.isfinite(value):
        _same_bytes(ODOMETRY, Odometry, messages.track_odometry_fields(edge, frame))


def test_a_bad_field_is_refused_by_name() -> None:
    fields = messages.track_estimate_fields(_tracked_outputs(3)[-1], "map")
    with pytest.raises(ValueError, match="missing \\['status'\\]"):
        ESTIMATE({k: v for k, v in fields.items() if k != "status"})
    with pytest.raises(ValueError, match="unknown \\['colour'\\]"):
        ESTIMATE({**fields, "colour": 1})
    with pytest.raises(TypeError, match=r"TrackEstimate\.range"):
        ESTIMATE({**fields, "range": "far"})
    with pytest.raises(ValueError, match=r"TrackEstimate\.scans"):
        ESTIMATE({**fields, "scans": -1})
    with pytest.raises(ValueError, match=r"TrackEstimate\.covariance"):
        ESTIMATE({**fields, "covariance": [0.0] * 15})
    with pytest.raises(TypeError, match=r"TrackEstimate\.header"):
        ESTIMATE({**fields, "header": 0})


def test_a_sequence_of_messages_is_not_encoded() -> None:
    with pytest.raises(TypeError, match=r"PointCloud2\.fields"):
        CdrEncoder(PointCloud2)
