"""Sensor mounts (``sensor_mounts``): a sensor's lever arm and axis on the ownship (no ROS).

The geometry of :class:`~ppf_tma.core.tracking.mounts.SensorMount` in nautical terms, the REP
103 parameter form and its conversion, and the tracker end to end: bearings measured from a
sensor far from the ownship's reference point, relative to its turned axis, tracked with the
mount as accurately as bearings from the reference point, and wrongly without it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ppf_tma.core.models import RELATIVE, TRUE_NORTH, wrap_angle
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import OdometryEvent, TruthEvent, sim_events
from ppf_tma.core.tracking import (
    BearingInput,
    OdometryBuffer,
    OdometrySample,
    Tracker,
    TrackerConfig,
    TrackOutput,
)
from ppf_tma.core.tracking.mounts import SensorMount
from ppf_tma.core.tracking.scans import aligned
from ppf_tma.interface import conversions as conv
from ppf_tma.interface.params import TrackerNodeOptions

T0 = 1_000.0


def test_lever_arm_turns_with_the_heading() -> None:
    mount = SensorMount(forward_m=10.0, starboard_m=2.0)
    assert mount.lever_arm(0.0) == pytest.approx((2.0, 10.0))  # north: forward is +y
    assert mount.lever_arm(math.pi / 2) == pytest.approx((10.0, -2.0))  # east: starboard is -y
    assert mount.lever_arm(math.pi) == pytest.approx((-2.0, -10.0))


@settings(max_examples=50, deadline=None)
@given(
    st.floats(-500.0, 500.0),
    st.floats(-500.0, 500.0),
    st.floats(-math.pi, math.pi),
    st.floats(-0.05, 0.05),
)
def test_observer_velocity_is_the_lever_arms_rate(
    forward: float, starboard: float, heading: float, rate: float
) -> None:
    """The sensor's velocity is the ownship's plus d/dt of the lever arm in a turn."""
    mount = SensorMount(forward, starboard)
    own = np.array([100.0, 1.0, -50.0, 2.0])
    state = mount.observer(own, heading, rate)
    dt = 1e-6
    e0, n0 = mount.lever_arm(heading - rate * dt)
    e1, n1 = mount.lever_arm(heading + rate * dt)
    assert state[1] - own[1] == pytest.approx((e1 - e0) / (2 * dt), abs=1e-6)
    assert state[3] - own[3] == pytest.approx((n1 - n0) / (2 * dt), abs=1e-6)
    assert (state[0] - own[0], state[2] - own[2]) == pytest.approx(mount.lever_arm(heading))


def test_rep103_entry_becomes_the_nautical_mount() -> None:
    frame, mount = conv.sensor_mount("port_array:1.5:3.0:90")
    assert frame == "port_array"
    # y to port = -starboard; yaw 90 deg counter-clockwise = an axis 90 deg to port
    assert (mount.forward_m, mount.starboard_m) == (1.5, -3.0)
    assert mount.axis_rad == pytest.approx(-math.pi / 2)
    assert conv.sensor_mount("ns/a:b:0:0:0")[0] == "ns/a:b"  # the frame is all before X
    assert conv.sensor_mounts(["a:0:0:0", "  ", "b:1:0:-45"]).keys() == {"a", "b"}
    with pytest.raises(ValueError, match="is not FRAME:X:Y:YAW_DEG"):
        conv.sensor_mount(":1:2:3")
    with pytest.raises(ValueError, match="YAW_DEG must be in"):
        conv.sensor_mount("a:0:0:400")


def test_aligned_uses_the_sensor_as_the_observer() -> None:
    buffer = OdometryBuffer(10.0, 100.0)
    buffer.add(OdometrySample(T0, (0.0, 0.0, 0.0, 5.0), 0.0))  # heading north, 5 m/s
    buffer.add(OdometrySample(T0 + 10.0, (0.0, 0.0, 50.0, 5.0), 0.1))  # turning to starboard
    assert buffer.heading_rate(T0 + 5.0) == pytest.approx(0.01)
    assert buffer.heading_rate(T0 + 20.0) == 0.0  # extrapolated: the heading is constant
    mount = SensorMount(forward_m=-100.0, starboard_m=0.0, axis_rad=math.pi / 2)
    bearing = BearingInput(T0 + 5.0, "c", 0.25, reference=RELATIVE, sensor="towed")
    scan = aligned(bearing, buffer, mount)
    assert not isinstance(scan, str)
    heading = 0.05
    assert scan.ownship[[0, 2]] == pytest.approx(
        [-100.0 * math.sin(heading), 25.0 - 100.0 * math.cos(heading)]
    )
    assert scan.bearing_rad == pytest.approx(0.25 + heading + math.pi / 2)
    true_north = aligned(BearingInput(T0 + 5.0, "c", 0.25, sensor="towed"), buffer, mount)
    assert not isinstance(true_north, str)
    assert true_north.bearing_rad == pytest.approx(0.25)  # a true bearing needs no axis
    np.testing.assert_allclose(true_north.ownship, scan.ownship)


def _mounted_bearings(mount: SensorMount) -> tuple[list[OdometrySample], list[BearingInput]]:
    """The paper scenario's odometry, and noise-free bearings measured from *mount* relative
    to its axis (what that sensor would report)."""
    odometry, bearings = [], []
    for ev in sim_events(SimConfig(seed=0)):
        if isinstance(ev, OdometryEvent):
            odometry.append(OdometrySample(ev.time_s, ev.ownship, ev.heading_rad))
        elif isinstance(ev, TruthEvent):
            own = odometry[-1]
            assert own.time_s == ev.time_s
            sensor = mount.observer(np.asarray(own.ownship), own.heading_rad)
            true = math.atan2(ev.state[0] - sensor[0], ev.state[2] - sensor[2])
            relative = float(wrap_angle(true - own.heading_rad - mount.axis_rad))
            bearings.append(BearingInput(ev.time_s, "c", relative, 0.0, RELATIVE, "towed"))
    return odometry, bearings


def _final_error(mounts: dict[str, SensorMount], bearings: list[BearingInput]) -> float:
    odometry, _ = _mounted_bearings(SensorMount())
    tracker = Tracker(TrackerConfig(filter="ekf", likelihood="gaussian", gate_sigma=0.0))
    tracker.mounts = mounts
    by_time = {b.time_s: b for b in bearings}
    last: TrackOutput | None = None
    for sample in odometry:
        tracker.add_odometry(sample)
        if sample.time_s in by_time:
            (last,) = tracker.process_bearing(by_time[sample.time_s])  # type: ignore[assignment]
    truth = [e for e in sim_events(SimConfig(seed=0)) if isinstance(e, TruthEvent)][-1]
    assert last is not None
    return math.hypot(last.state[0] - truth.state[0], last.state[2] - truth.state[2])


def test_a_towed_sensor_is_tracked_from_where_it_is() -> None:
    """A sensor 1.5 km astern and 400 m to starboard, its axis to starboard: with its mount the
    track is as good as from the reference point; ignoring the lever arm, it is not."""
    mount = SensorMount(forward_m=-1500.0, starboard_m=400.0, axis_rad=math.pi / 2)
    _, bearings = _mounted_bearings(mount)
    _, at_reference = _mounted_bearings(SensorMount())
    reference_error = _final_error({}, at_reference)
    mounted_error = _final_error({"towed": mount}, bearings)
    axis_only = _final_error({"towed": SensorMount(axis_rad=mount.axis_rad)}, bearings)
    print(
        f"final error: {reference_error:.0f} m (reference point), {mounted_error:.0f} m "
        f"(mounted), {axis_only:.0f} m (the lever arm ignored)"
    )
    assert mounted_error < max(2.0 * reference_error, 200.0)
    assert axis_only > 3.0 * mounted_error + 300.0


def test_node_options_carry_the_mounts() -> None:
    options = TrackerNodeOptions(sensor_mounts=("bow_sonar:40:0:0", "flank:0:-5:-90"))
    mounts = options.mounts()
    assert mounts["bow_sonar"] == SensorMount(40.0, 0.0, 0.0)
    assert mounts["flank"].starboard_m == 5.0 and mounts["flank"].axis_rad == pytest.approx(
        math.pi / 2
    )
    assert TRUE_NORTH == 0  # a TRUE_NORTH bearing of a mounted sensor: only the lever arm
