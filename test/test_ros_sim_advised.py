"""``ownship_mode: advised``: the sim asks a real tracker's ``~/advise_leg`` at
``advise_at_s`` and flies the best leg; without the service it advises itself (as ``bag
record-sim`` does), with the same answer on the same bearings."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import Simulation
from ppf_tma.interface.default_tracker import default_tracker_config
from ppf_tma.interface.simulated_advice import advised_simulation, flown_ownship
from ppf_tma.interface.track_summary import row_from_record
from ppf_tma.launch.nodes import run_scenario
from ppf_tma.launch.procs import ros_env

pytestmark = pytest.mark.ros

START_S = 1_700_000_000.0
AT_S = 600.0
SIM = {
    "time_scale": 100.0,
    "seed": 2,
    "start_time_s": START_S,
    "ownship_mode": "advised",
    "advise_at_s": AT_S,
}
LEG_LINE = re.compile(
    r"advised leg at 600 s: course (?P<course>\d+) deg, turn (?P<rate>[-+][\d.]+) deg/s "
    r"\((?P<how>[^)]*)\)"
)


def _offline() -> tuple[Simulation, float]:
    config = SimConfig(seed=2, start_time_s=START_S, ownship_mode="advised", advise_at_s=AT_S)
    simulation, advice = advised_simulation(Simulation(config), default_tracker_config())
    assert advice is not None
    return simulation, advice.best.leg.course_deg


@pytest.mark.timeout(240)
def test_the_sim_flies_the_trackers_advised_leg(tmp_path, ros_domain: int) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    records = run_scenario(env, SIM, {"tracker": {"publish_queue_depth": 1000}}, timeout_s=120.0)
    assert records.codes["sim"] == 0, records.outputs["sim"][-3000:]
    match = LEG_LINE.search(records.outputs["sim"])
    assert match, records.outputs["sim"][-3000:]
    assert match["how"].startswith("tracker/advise_leg: predicted range sigma"), match[0]
    assert "advise_leg: best of 12 legs for 1 contact(s)" in records.outputs["tracker"]
    course, rate = float(match["course"]), float(match["rate"])
    # the ownship the estimates were made from flies that leg after 600 s
    simulation, offline_course = _offline()
    flown = flown_ownship(simulation, math.radians(course), math.radians(rate))
    rows = [row_from_record(r, None) for r in records.estimates]
    after = [r for r in rows if r.time_s - START_S > AT_S + 300.0]
    assert after, "no estimate after the turn"
    for row in after:
        expected = flown.state(np.array([row.time_s - START_S]))[0]
        assert math.hypot(row.ownship[0] - expected[0], row.ownship[2] - expected[2]) < 1.0
    # the tracker saw the bearings the sim advises itself on: the same leg (when none of the
    # best-effort bearings before 600 s was lost)
    before = {round(r.time_s - START_S) for r in rows if r.time_s - START_S <= AT_S}
    print(match[0], "offline course", offline_course, "bearings before", len(before))
    if len(before) == int(AT_S // 40) + 1:
        assert course == pytest.approx(offline_course, abs=0.5)


def test_without_the_service_the_sim_advises_itself_like_record_sim() -> None:
    simulation, course = _offline()
    preset = Simulation(SimConfig(seed=2, start_time_s=START_S))
    # the same bearings until the leg starts, then the leg's
    for index in range(1):
        _, z_preset, _ = preset.contact_scans(index, 0)
        _, z_advised, _ = simulation.contact_scans(index, 0)
        k = int(AT_S // 40)
        np.testing.assert_array_equal(z_preset[: k + 1], z_advised[: k + 1])
        assert not np.array_equal(z_preset[k + 2 :], z_advised[k + 2 :])
    own = simulation.ownship.state(np.array([1900.0]))[0]
    assert math.degrees(math.atan2(own[1], own[3])) % 360.0 == pytest.approx(course, abs=1e-6)
