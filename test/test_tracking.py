"""The tracker's logic around the filters (ppf_tma.core.tracking): no ROS."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers.configs import PPF

from ppf_tma.core.models import RELATIVE, TRUE_NORTH
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, TruthEvent, sim_events
from ppf_tma.core.tracking import (
    BearingInput,
    OdometryBuffer,
    OdometrySample,
    Rejection,
    Tracker,
    TrackerConfig,
    TrackOutput,
    contact_rng,
    validate_bearing,
)
from ppf_tma.interface.params import TrackerNodeOptions
from ppf_tma.interface.waiting import OdometryHold

T0 = 1_000.0


def _odom(t: float, x: float = 0.0, vx: float = 1.0, heading: float = 0.0) -> OdometrySample:
    return OdometrySample(t, (x, vx, 0.0, 0.0), heading)


def _feed(
    tracker: Tracker,
    config: SimConfig,
    contacts: set[str] | None = None,
    reference_offset: bool = False,
) -> dict[str, list[TrackOutput]]:
    outputs: dict[str, list[TrackOutput]] = {}
    for ev in sim_events(config):
        if isinstance(ev, OdometryEvent):
            assert (
                tracker.add_odometry(OdometrySample(ev.time_s, ev.ownship, ev.heading_rad)) == []
            )
        elif isinstance(ev, BearingEvent) and (contacts is None or ev.contact_id in contacts):
            b = BearingInput(ev.time_s, ev.contact_id, ev.bearing_rad, ev.sigma_rad, ev.reference)
            for out in tracker.process_bearing(b):
                assert isinstance(out, TrackOutput), out
                outputs.setdefault(out.contact_id, []).append(out)
    return outputs


# -- odometry buffer ----------------------------------------------------------------------------


def test_interpolation_between_samples() -> None:
    buf = OdometryBuffer(max_age_s=2.0, keep_s=100.0)
    buf.add(_odom(T0, x=0.0, vx=1.0))
    buf.add(_odom(T0 + 2.0, x=2.0, vx=3.0))
    state, _ = buf.at(T0 + 0.5)  # type: ignore[misc]
    np.testing.assert_allclose(state, [0.5, 1.5, 0.0, 0.0])
    exact, _ = buf.at(T0 + 2.0)  # type: ignore[misc]
    np.testing.assert_allclose(exact, [2.0, 3.0, 0.0, 0.0])


def test_heading_interpolates_across_the_wrap() -> None:
    buf = OdometryBuffer(2.0, 100.0)
    buf.add(_odom(T0, heading=math.radians(179.0)))
    buf.add(_odom(T0 + 1.0, heading=math.radians(-179.0)))
    _, heading = buf.at(T0 + 0.5)  # type: ignore[misc]
    assert abs(math.degrees(heading)) == pytest.approx(180.0)


def test_extrapolation_is_bounded_by_max_odom_age() -> None:
    buf = OdometryBuffer(max_age_s=2.0, keep_s=100.0)
    assert buf.at(T0) == "no odometry received yet"
    buf.add(_odom(T0, x=10.0, vx=2.0))
    state, _ = buf.at(T0 + 1.5)  # type: ignore[misc]
    np.testing.assert_allclose(state, [13.0, 2.0, 0.0, 0.0])
    back, _ = buf.at(T0 - 1.0)  # type: ignore[misc]
    np.testing.assert_allclose(back, [8.0, 2.0, 0.0, 0.0])
    assert "newer than the newest odometry" in str(buf.at(T0 + 2.5))
    assert "older than the oldest odometry" in str(buf.at(T0 - 3.0))
    buf.add(_odom(T0 + 10.0))
    assert "> max_odom_age" in str(buf.at(T0 + 5.0))  # a gap in the odometry


def test_buffer_drops_out_of_order_and_forgets_old_samples() -> None:
    buf = OdometryBuffer(2.0, keep_s=5.0)
    buf.add(_odom(T0))
    assert "not after the newest" in str(buf.add(_odom(T0)))
    for k in range(1, 20):
        buf.add(_odom(T0 + k))
    assert len(buf) <= 7 and buf.newest_time == T0 + 19


# -- validation ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("bearing", "message"),
    [
        (BearingInput(0.0, "a", 0.1), "zero stamp"),
        (BearingInput(math.nan, "a", 0.1), "header.stamp"),
        (BearingInput(T0, "", 0.1), "contact_id must be a non-empty string"),
        (BearingInput(T0, "a", math.nan), "bearing must be finite, got nan"),
        (BearingInput(T0, "a", math.inf), "bearing must be finite, got inf"),
        (BearingInput(T0, "a", 7.0), "bearing must be in \\[-2 pi, 2 pi\\] rad, got 7.0"),
        (BearingInput(T0, "a", 0.1, -0.5), "sigma must be >= 0"),
        (BearingInput(T0, "a", 0.1, math.nan), "sigma must be finite"),
        (BearingInput(T0, "a", 0.1, 4.0), "sigma must be <= pi"),
        (BearingInput(T0, "a", 0.1, 0.0, 3), "unknown 3"),
        (BearingInput(T0, "a", -0.1, 0.0, 2), "CONICAL bearing is a cone angle in \\[0, pi\\]"),
        (BearingInput(T0, "a", 3.5, 0.0, 2), "CONICAL bearing is a cone angle in \\[0, pi\\]"),
    ],
)
def test_each_bad_field_has_its_reason(bearing: BearingInput, message: str) -> None:
    reason = validate_bearing(bearing)
    assert reason is not None
    pytest.importorskip("re").search(message, reason) or pytest.fail(reason)
    tracker = Tracker(TrackerConfig(**PPF, particles=50))
    [rejection] = tracker.process_bearing(bearing)
    assert isinstance(rejection, Rejection) and rejection.kind == "invalid"


def test_valid_bearing_passes() -> None:
    assert validate_bearing(BearingInput(T0, "a", -6.0, 0.0, RELATIVE)) is None


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"filter": "kalman"}, "filter must be one of"),
        ({"particles": 0}, "particles must be an integer"),
        ({"particles": 2.5}, "particles must be an integer"),
        ({"bearing_sigma_deg": -1.0}, "bearing_sigma_deg must be in"),
        ({"process_noise": math.inf}, "process_noise must be in"),
        ({"estimate": "median"}, "estimate must be one of"),
        ({"init_sampling": "uniform"}, "init_sampling must be one of"),
        ({"transition_weighting": "yes"}, "transition_weighting must be a bool"),
        ({"max_odom_age": -1.0}, "max_odom_age must be in"),
        ({"seed": -3}, "seed must be an integer"),
    ],
)
def test_invalid_tracker_config(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        TrackerConfig(**kwargs)  # type: ignore[arg-type]


def test_invalid_tracker_node_options() -> None:
    with pytest.raises(ValueError, match="shard must be a non-empty string"):
        TrackerNodeOptions(shard="")
    with pytest.raises(ValueError, match=r"lever arm .* is longer than"):
        TrackerNodeOptions(sensor_mounts=("towed:-200000:0:0",))
    with pytest.raises(ValueError, match="output_particles must be >= 0"):
        Tracker(TrackerConfig(), output_particles=-1)


# -- tracker ------------------------------------------------------------------------------------


def test_paper_scenario_offline_converges_and_outputs_are_consistent() -> None:
    config = SimConfig(contacts=("target",), seed=1)
    tracker = Tracker(TrackerConfig(**PPF, particles=5000), output_particles=100)
    outputs = _feed(tracker, config)["target"]
    assert [o.scans for o in outputs] == list(range(1, 50))
    assert outputs[0].status == "initialised" and outputs[-1].status == "tracking"
    truth = [e for e in sim_events(config) if isinstance(e, TruthEvent)][-1]
    last = outputs[-1]
    assert math.hypot(last.state[0] - truth.state[0], last.state[2] - truth.state[2]) < 1000.0
    rel = last.state - last.ownship
    assert last.range_m == pytest.approx(math.hypot(rel[0], rel[2]))
    assert last.bearing_rad == pytest.approx(math.atan2(rel[0], rel[2]) % (2 * math.pi))
    assert 0.0 <= last.course_rad < 2 * math.pi
    assert last.speed_mps == pytest.approx(math.hypot(last.state[1], last.state[3]))
    assert last.particles.shape == (100, 4) and last.particle_count == 5000
    assert last.covariance.shape == (4, 4) and last.valid
    assert np.allclose(last.covariance, last.covariance.T)
    mean_particle = last.particles.mean(axis=0)
    assert math.hypot(*(mean_particle - last.state)[[0, 2]]) < 2000.0  # absolute, not relative


def test_relative_bearings_give_the_same_track() -> None:
    true = _feed(Tracker(TrackerConfig(**PPF, particles=500)), SimConfig(seed=2))
    rel = _feed(
        Tracker(TrackerConfig(**PPF, particles=500)),
        SimConfig(seed=2, bearing_reference="relative"),
    )
    for a, b in zip(true["target"], rel["target"], strict=True):
        np.testing.assert_allclose(a.state, b.state, atol=1e-6)


def test_contacts_are_independent_and_seeded_by_id() -> None:
    config = SimConfig(contacts=("a", "b"), seed=3)
    both = _feed(Tracker(TrackerConfig(**PPF, particles=500)), config)
    alone = _feed(Tracker(TrackerConfig(**PPF, particles=500)), config, contacts={"b"})
    for x, y in zip(both["b"], alone["b"], strict=True):
        np.testing.assert_array_equal(x.state, y.state)
    r1 = contact_rng(0, "a").random(3)
    assert np.array_equal(r1, contact_rng(0, "a").random(3))
    assert not np.array_equal(r1, contact_rng(0, "b").random(3))
    assert not np.array_equal(r1, contact_rng(1, "a").random(3))


def test_stale_and_duplicate_bearings_are_dropped() -> None:
    tracker = Tracker(TrackerConfig(**PPF, particles=50))
    for k in range(11):
        tracker.add_odometry(_odom(T0 + k))
    [first] = tracker.process_bearing(BearingInput(T0 + 5.0, "a", 1.0))
    assert isinstance(first, TrackOutput)
    for t in (T0 + 5.0, T0 + 4.0):
        [rej] = tracker.process_bearing(BearingInput(t, "a", 1.0))
        assert isinstance(rej, Rejection) and rej.kind == "stale"
        assert "out of order or duplicate" in rej.reason
    [ok] = tracker.process_bearing(BearingInput(T0 + 6.0, "a", 1.0))
    assert isinstance(ok, TrackOutput) and ok.scans == 2


def test_bearing_waits_for_its_odometry() -> None:
    tracker = Tracker(TrackerConfig(**PPF, particles=50, odom_wait_s=0.5))
    hold = OdometryHold(tracker)
    hold.odometry(_odom(T0, x=0.0, vx=1.0))
    assert hold.bearing(BearingInput(T0 + 4.0, "a", 1.0), since=0.0) == []
    assert len(hold) == 1
    [out] = hold.odometry(_odom(T0 + 5.0, x=5.0, vx=1.0))
    assert isinstance(out, TrackOutput)
    np.testing.assert_allclose(out.ownship, [4.0, 1.0, 0.0, 0.0])  # interpolated, exact
    assert len(hold) == 0


def test_held_bearing_without_odometry_is_dropped_after_the_wait() -> None:
    hold = OdometryHold(Tracker(TrackerConfig(**PPF, particles=50, odom_wait_s=0.5)))
    assert hold.bearing(BearingInput(T0, "a", 1.0), since=10.0) == []
    assert hold.flush(10.2) == []
    [rej] = hold.flush(10.6)
    assert isinstance(rej, Rejection) and rej.kind == "no_odometry"
    assert "no odometry received yet" in rej.reason
    no_wait = OdometryHold(Tracker(TrackerConfig(**PPF, particles=50, odom_wait_s=0.0)))
    [rej2] = no_wait.bearing(BearingInput(T0, "a", 1.0))
    assert isinstance(rej2, Rejection) and rej2.kind == "no_odometry"
    core = Tracker(TrackerConfig(**PPF, particles=50))  # the core itself does not wait
    [rej3] = core.process_bearing(BearingInput(T0, "a", 1.0))
    assert isinstance(rej3, Rejection) and rej3.kind == "no_odometry"


def test_held_bearings_are_bounded() -> None:
    hold = OdometryHold(Tracker(TrackerConfig(**PPF, particles=50, max_held_bearings=3)))
    results = []
    for k in range(5):
        results += hold.bearing(BearingInput(T0 + k, f"c{k}", 1.0), since=0.0)
    assert len(hold) == 3 and len(results) == 2
    assert all(isinstance(r, Rejection) and r.kind == "no_odometry" for r in results)


def test_contact_timeout_capacity_and_reset() -> None:
    tracker = Tracker(
        TrackerConfig(
            particles=50,
            contact_timeout=30.0,
            max_contacts=2,
            odom_buffer_s=1000.0,
            confirm_scans=1,  # every contact is confirmed: none is evicted
        )
    )
    for k in range(0, 200, 1):
        tracker.add_odometry(_odom(T0 + k))
    tracker.process_bearing(BearingInput(T0 + 1.0, "a", 1.0))
    tracker.process_bearing(BearingInput(T0 + 2.0, "b", 1.0))
    [rej] = tracker.process_bearing(BearingInput(T0 + 3.0, "c", 1.0))
    assert isinstance(rej, Rejection) and rej.kind == "capacity"
    assert "max_contacts = 2" in rej.reason
    [out] = tracker.process_bearing(BearingInput(T0 + 100.0, "c", 1.0))  # a and b expired
    assert isinstance(out, TrackOutput) and tracker.contacts == ("c",)
    assert tracker.expire(T0 + 200.0) == ["c"]
    tracker.process_bearing(BearingInput(T0 + 190.0, "d", 1.0))
    assert tracker.reset() == 1 and tracker.contacts == () and len(tracker.odometry) == 0


def test_a_new_contact_replaces_the_stalest_unconfirmed_one() -> None:
    """A flood of junk ids fills max_contacts; a real new contact still gets tracked."""
    tracker = Tracker(TrackerConfig(**PPF, particles=50, max_contacts=3, confirm_scans=2))
    for k in range(20):
        tracker.add_odometry(_odom(T0 + k))
    for k in range(2):  # "real" is confirmed after two bearings
        tracker.process_bearing(BearingInput(T0 + k, "real", 1.0))
    for k, junk in enumerate(("j'1", "j'2", "j'3")):
        [out] = tracker.process_bearing(BearingInput(T0 + 2 + k, junk, 1.0))
        assert isinstance(out, TrackOutput)
    assert tracker.contacts == ("real", "j'2", "j'3")
    assert tracker.dropped == [("j'1", "evicted")]
    [new] = tracker.process_bearing(BearingInput(T0 + 6.0, "new", 1.0))
    assert isinstance(new, TrackOutput) and "j'2" not in tracker.contacts
    assert tracker.scans_of("real") == 2 and "real" in tracker.contacts  # never evicted
    strict = Tracker(TrackerConfig(**PPF, particles=50, max_contacts=1, confirm_scans=1))
    strict.add_odometry(_odom(T0))
    strict.add_odometry(_odom(T0 + 1.0))
    strict.process_bearing(BearingInput(T0, "a", 1.0))
    [rej] = strict.process_bearing(BearingInput(T0 + 0.5, "b", 1.0))
    assert isinstance(rej, Rejection) and rej.kind == "capacity"


def test_long_contact_ids_are_rejected_without_quoting_them_whole() -> None:
    tracker = Tracker(TrackerConfig(**PPF, particles=50, max_contact_id_bytes=16))
    tracker.add_odometry(_odom(T0))
    [rej] = tracker.process_bearing(BearingInput(T0, "'" * 100_000, 1.0))
    assert isinstance(rej, Rejection) and rej.kind == "invalid" and rej.code == "contact_id"
    assert "max_contact_id_bytes = 16" in rej.reason and len(rej.reason) < 200
    [rej] = tracker.process_bearing(BearingInput(T0, "\u00e9" * 9, 1.0))  # 18 bytes in UTF-8
    assert isinstance(rej, Rejection) and "got 18 or more bytes" in rej.reason
    [ok] = tracker.process_bearing(BearingInput(T0, "\u00e9" * 8, 1.0))
    assert isinstance(ok, TrackOutput)


def test_rejections_share_a_throttle_key_per_kind_of_problem() -> None:
    tracker = Tracker(TrackerConfig(**PPF, particles=50))
    keys = set()
    for i in range(50):
        [rej] = tracker.process_bearing(BearingInput(T0, f"id'{i}\"", math.nan))
        assert isinstance(rej, Rejection)
        keys.add(rej.throttle_key)
    assert keys == {"invalid:bearing_finite"}


def test_estimates_name_the_filter_of_their_contact() -> None:
    """After a run-time change of ``filter`` an existing contact keeps (and names) its own."""
    tracker = Tracker(TrackerConfig(particles=50, filter="ppf"))
    for k in range(5):
        tracker.add_odometry(_odom(T0 + k))
    tracker.process_bearing(BearingInput(T0, "old", 1.0))
    tracker.reconfigure(TrackerConfig(particles=50, filter="pf"))
    [old] = tracker.process_bearing(BearingInput(T0 + 1.0, "old", 1.0))
    [new] = tracker.process_bearing(BearingInput(T0 + 1.0, "new", 1.0))
    assert isinstance(old, TrackOutput) and isinstance(new, TrackOutput)
    assert (old.filter, new.filter) == ("ppf", "pf")


def test_absurd_odometry_is_rejected_with_the_bound() -> None:
    tracker = Tracker(TrackerConfig(**PPF, particles=50, max_odom_speed_mps=50.0))
    [rej] = tracker.add_odometry(OdometrySample(T0, (1e300, 0.0, 0.0, 0.0), 0.0))
    assert isinstance(rej, Rejection) and rej.code == "position"
    assert "max_odom_position_m = 1e+08 m, got 1e+300" in rej.reason
    [rej] = tracker.add_odometry(OdometrySample(T0, (0.0, 40.0, 0.0, 40.0), 0.0))
    assert isinstance(rej, Rejection) and rej.code == "speed" and "50 m/s" in rej.reason
    assert tracker.add_odometry(OdometrySample(T0, (1e7, 30.0, -1e7, 30.0), 0.0)) == []


def test_odometry_stamp_jump_is_reported_beyond_the_threshold() -> None:
    tracker = Tracker(TrackerConfig(**PPF, particles=50, time_jump_threshold_s=2.0))
    assert tracker.stamp_jump(_odom(T0)) is None  # nothing buffered yet
    tracker.add_odometry(_odom(T0 + 10.0))
    assert tracker.stamp_jump(_odom(T0 + 9.0)) is None  # out of order, not a jump
    assert tracker.stamp_jump(_odom(T0)) == pytest.approx(10.0)
    assert tracker.stamp_jump(_odom(T0, x=1e300)) is None  # an absurd sample resets nothing
    off = Tracker(TrackerConfig(**PPF, particles=50, reset_on_time_jump=False))
    off.add_odometry(_odom(T0 + 10.0))
    assert off.stamp_jump(_odom(T0)) is None


def test_published_particles_carry_their_weights() -> None:
    tracker = Tracker(TrackerConfig(particles=400, filter="ppf"), output_particles=100)
    for k in range(3):
        tracker.add_odometry(_odom(T0 + k, x=5.0))
    tracker.process_bearing(BearingInput(T0, "a", 1.0))
    [out] = tracker.process_bearing(BearingInput(T0 + 1.0, "a", 1.0))
    assert isinstance(out, TrackOutput)
    assert out.particles.shape == (100, 4) and out.particle_weights.shape == (100,)
    flt = tracker.filter_of("a")
    assert flt is not None
    index = np.linspace(0, 399, 100).astype(np.intp)
    np.testing.assert_allclose(out.particles, flt.particles[0][index] + out.ownship)
    assert 0.0 < out.particle_weights.max() <= 1.0


def test_message_sigma_is_used_and_reconfigure_applies_to_new_contacts() -> None:
    tracker = Tracker(TrackerConfig(**PPF, particles=50))
    tracker.add_odometry(_odom(T0))
    tracker.add_odometry(_odom(T0 + 1.0))
    tracker.process_bearing(BearingInput(T0, "a", 1.0, sigma_rad=0.05))
    flt = tracker.filter_of("a")
    assert flt is not None and flt.config.prior.bearing_sigma_rad == 0.05
    tracker.reconfigure(TrackerConfig(particles=80, filter="pf"))
    [out] = tracker.process_bearing(BearingInput(T0 + 0.5, "b", 1.0, 0.0, TRUE_NORTH))
    assert isinstance(out, TrackOutput) and out.filter == "pf" and out.particle_count == 80
    assert tracker.filter_of("a").particle_count == 50  # type: ignore[union-attr]


def test_odometry_validation() -> None:
    tracker = Tracker(TrackerConfig(**PPF, particles=50))
    [rej] = tracker.add_odometry(OdometrySample(T0, (math.nan, 0.0, 0.0, 0.0), 0.0))
    assert isinstance(rej, Rejection) and "position.x must be finite" in rej.reason
    [rej] = tracker.add_odometry(OdometrySample(0.0, (0.0, 0.0, 0.0, 0.0), 0.0))
    assert isinstance(rej, Rejection) and "stamp must be a time > 0" in rej.reason


@pytest.mark.parametrize("name", ["ekf", "mpekf", "rpekf", "ukf"])
def test_kalman_filters_track_through_the_tracker(name: str) -> None:
    """Every filter runs per contact; a Kalman filter publishes a covariance, no particles."""
    config = SimConfig(contacts=("target",), seed=1)
    outputs = _feed(Tracker(TrackerConfig(filter=name), output_particles=100), config)["target"]
    assert [o.scans for o in outputs] == list(range(1, 50))
    last = outputs[-1]
    truth = [e for e in sim_events(config) if isinstance(e, TruthEvent)][-1]
    assert math.hypot(last.state[0] - truth.state[0], last.state[2] - truth.state[2]) < 1000.0
    assert {o.filter for o in outputs} == {name} and last.particle_count == 0
    assert last.particles.shape == (0, 4) and last.valid
    np.testing.assert_allclose(last.covariance, last.covariance.T, rtol=1e-9, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(last.covariance) > 0.0)


def test_student_t_likelihood_and_bank_options_reach_the_filter() -> None:
    config = TrackerConfig(
        filter="rpekf",
        likelihood="student-t",
        likelihood_nu=4.0,
        rpekf_components=7,
        rpekf_range_min_m=2000.0,
        rpekf_range_max_m=30000.0,
        ukf_kappa=1.0,
    )
    fc = config.filter_config()
    assert (fc.likelihood, fc.likelihood_nu, fc.ukf.kappa) == ("student-t", 4.0, 1.0)
    assert (fc.range_bank.components, fc.range_bank.range_max_m) == (7, 30000.0)
    with pytest.raises(ValueError, match="range_max_m must be > range_min_m"):
        TrackerConfig(rpekf_range_min_m=5000.0, rpekf_range_max_m=4000.0)


def test_the_imms_leg_changes_reach_the_track_output() -> None:
    """The tracker running ``imm`` on the ``manoeuvre60`` preset's turning contact (seed 2,
    the shipped parameters: Student-t, gate 4): the published ``leg`` starts at 0, grows by 1
    after the target's turn at 2400 s (at 2800 s here; the IMM declares 60-70 % of these
    turns, docs/filters.md) and never before it."""
    config = SimConfig(preset="manoeuvre60", contacts=("target",), seed=2)
    outputs = _feed(Tracker(TrackerConfig(filter="imm")), config)["target"]
    assert len(outputs) == 120 and outputs[0].leg == 0
    t0 = outputs[0].time_s
    before = [o.leg for o in outputs if o.time_s - t0 < 2400.0]
    assert set(before) == {0}
    assert outputs[-1].leg == 1
