"""``track/markers`` and the odometry frame rule on a real tracker process over (loopback) DDS.

One tracker, one helper process (``test/helpers/ros_viz_probe.py``): the markers of a contact
checked against its estimates and bearings, the ``DELETE`` after ``~/reset``; odometry in
another frame dropped and counted in ``/diagnostics`` (``dropped frame_mismatch``), then
accepted once ``accept_any_odom_frame`` is set at run time.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers.result_lines import last_result

from ppf_tma.interface.markers import DELETE, DELETEALL, NAMESPACES, marker_id
from ppf_tma.launch.nodes import config_file, node_command
from ppf_tma.launch.procs import python_cmd, ros_env, start_node, stop_all

HELPERS = Path(__file__).parent / "helpers"
pytestmark = pytest.mark.ros
BEARINGS = [0.80 - 0.01 * k for k in range(8)]  # as ros_viz_probe.BEARINGS
STRICT_ODOMETRY = 15


@pytest.fixture(scope="module")
def viz(tmp_path_factory: pytest.TempPathFactory, ros_domain: int) -> dict[str, Any]:
    tmp = tmp_path_factory.mktemp("ros_viz")
    env = ros_env(ros_domain, log_dir=tmp / "ros_log")
    params = {"filter": "ppf", "particles": 500, "marker_trail_length": 5}
    cmd = node_command("tracker", config_file("tracker.yaml"), params)
    tracker = start_node(cmd, env, name="tracker")
    probe = None
    try:
        assert tracker.wait_for("tracking with", 60.0), tracker.output()
        probe = start_node(python_cmd(str(HELPERS / "ros_viz_probe.py")), env, name="probe")
        probe.wait(120.0)
    finally:
        codes = stop_all([n for n in (probe, tracker) if n is not None])
    assert probe is not None
    result = last_result(probe.lines(), probe.output() + "\n--- tracker\n" + tracker.output())
    return {"codes": codes, "tracker_output": tracker.output(), **result}


@pytest.mark.timeout(200)
def test_processes_exit_cleanly(viz: dict[str, Any]) -> None:
    assert viz["codes"] == {"probe": 0, "tracker": 0}, viz["tracker_output"][-3000:]
    assert "Traceback" not in viz["tracker_output"]


def test_markers_of_a_contact(viz: dict[str, Any]) -> None:
    estimates = viz["markers"]["estimates"]
    cleared, *arrays = viz["markers"]["arrays"]
    # the first array the tracker sends (once a subscriber matched and the frame is known, from
    # the first odometry): a DELETEALL, which wipes what an earlier run left on the display
    assert [(m["action"], m["frame_id"]) for m in cleared] == [(DELETEALL, "map")], cleared
    assert [e["scans"] for e in estimates] == list(range(1, len(BEARINGS) + 1)), estimates
    assert len(arrays) == len(estimates)  # one array per estimate, in order
    mid = marker_id("viz")
    for k, (est, array) in enumerate(zip(estimates, arrays, strict=True)):
        by_ns = {m["ns"]: m for m in array}
        assert list(by_ns) == list(NAMESPACES)
        for m in array:
            assert (m["id"], m["frame_id"]) == (mid, "map")
            assert m["time_s"] == pytest.approx(est["time_s"], abs=1e-9)
        x, y = est["state"][0], est["state"][2]
        assert by_ns["position"]["position"] == pytest.approx([x, y])
        cov = np.asarray(est["covariance"]).reshape(4, 4)[np.ix_([0, 2], [0, 2])]
        rel = np.asarray(by_ns["ellipse"]["points"]) - (x, y)
        radius = np.hypot(rel[:, 0], rel[:, 1])
        eigenvalues = np.linalg.eigvalsh(cov)
        assert radius.max() == pytest.approx(2.0 * math.sqrt(eigenvalues[1]), rel=1e-6)
        assert radius.min() == pytest.approx(2.0 * math.sqrt(eigenvalues[0]), rel=1e-6)
        (x0, y0), (x1, y1) = by_ns["bearing"]["points"]
        assert (x0, y0) == pytest.approx((2.0 * (k + 0.5), 0.0))  # the ownship then
        assert math.atan2(x1 - x0, y1 - y0) == pytest.approx(BEARINGS[k], abs=1e-9)
        assert math.hypot(x1 - x0, y1 - y0) == pytest.approx(est["range"])
        trail = by_ns["trail"]
        if k == 0:
            assert trail["action"] == DELETE
        else:
            assert len(trail["points"]) == min(k + 1, 5)  # marker_trail_length = 5
            assert trail["points"][-1] == pytest.approx([x, y])
        assert by_ns["label"]["text"].startswith("viz (ppf, ")


def test_reset_deletes_the_markers(viz: dict[str, Any]) -> None:
    assert viz["markers"]["reset"]["success"] is True
    after = viz["markers"]["after_reset"]
    print("after ~/reset:", after)
    assert len(after) == 2, after
    assert [(m["ns"], m["id"], m["action"]) for m in after[0]] == [
        (ns, marker_id("viz"), DELETE) for ns in NAMESPACES
    ]
    assert [m["action"] for m in after[1]] == [DELETEALL]  # and whatever else was drawn


def test_odometry_in_another_frame_is_dropped_and_counted(viz: dict[str, Any]) -> None:
    strict = viz["strict"]
    assert strict["estimates"] == []
    node = strict["node_status"]
    print("diagnostics:", node)
    assert node is not None
    assert int(node["values"]["dropped frame_mismatch"]) == STRICT_ODOMETRY, node
    assert "frame_mismatch" in node["values"]["drops"]
    out = viz["tracker_output"]
    # world_frame is empty (the default): the first odometry's frame, map, was adopted
    warning = "odometry header.frame_id is 'odom', not the tracker's frame (from the first "
    warning += "odometry) 'map'"
    assert warning in out
    assert out.count(warning) < STRICT_ODOMETRY  # throttled


def test_odometry_in_another_frame_is_used_with_accept_any_odom_frame(
    viz: dict[str, Any],
) -> None:
    accept = viz["accept"]
    assert accept["set"] is True
    assert [e["contact_id"] for e in accept["estimates"]] == ["f", "f"], accept
    assert {e["frame_id"] for e in accept["estimates"]} == {"map"}
