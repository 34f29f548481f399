"""``bag track --out`` writes ``/track/markers``; the bag round trip in a temp dir.

The output bag is read back with the ``mcap`` + ``mcap-ros2-support`` packages, decoding CDR
with the schemas embedded in the file (as Foxglove does), not with rosbags; the markers are
checked against the estimates and the input bag's bearings.  Also: the odometry frame rule
in ``bag track`` (the same feed as the node).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers.mcap_decode import decoded as _decoded

from ppf_tma.cli import main
from ppf_tma.interface.markers import DELETE, DELETEALL, NAMESPACES, marker_id
from ppf_tma.launch.nodes import config_file

REPO = Path(__file__).resolve().parents[1]
SIM_BAG = REPO / "bags" / "paper_gaussian"


def _seconds(stamp: Any) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def _track(tmp_path: Path, name: str, params: str | None, *extra: str) -> Path:
    out = tmp_path / name
    argv = ["bag", "track", str(SIM_BAG), "--filter", "ekf", "--out", str(out), "--quiet"]
    if params is not None:
        file = tmp_path / f"{name}.yaml"
        file.write_text("tracker:\n  ros__parameters:\n" + params)
        argv += ["--params", str(file)]
    assert main([*argv, *extra]) == 0
    return out


def test_track_writes_the_markers_of_every_estimate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = _track(tmp_path, "out", None)
    assert "wrote 148 messages" in capsys.readouterr().out
    topics = _decoded(out)
    estimates, (cleared, *arrays) = topics["/track/estimate"], topics["/track/markers"]
    assert len(estimates) == len(arrays) == 49
    # as the node at its start: one DELETEALL before any marker, at the first estimate's time
    assert cleared[0] == estimates[0][0]
    assert [m.action for m in cleared[1].markers] == [DELETEALL]
    assert cleared[1].markers[0].header.frame_id == "map"
    bearings = {round(_seconds(m.header.stamp) * 1e3): m for _, m in _decoded(SIM_BAG)["/bearing"]}
    mid = marker_id("target")
    for k, ((t_est, est), (t_mk, array)) in enumerate(zip(estimates, arrays, strict=True)):
        assert t_est == t_mk
        by_ns = {m.ns: m for m in array.markers}
        assert list(by_ns) == list(NAMESPACES)
        for m in array.markers:
            assert m.id == mid and m.header.frame_id == "map"
            assert _seconds(m.header.stamp) == _seconds(est.header.stamp)
        trail = by_ns["trail"]
        assert trail.action == (DELETE if k == 0 else 0)  # one estimate: nothing to draw yet
        if k:
            assert len(trail.points) == k + 1
        x, y = est.state[0], est.state[2]
        assert (by_ns["position"].pose.position.x, by_ns["position"].pose.position.y) == (x, y)
        # the ellipse: on the 2-sigma contour of the estimate's position covariance
        cov = np.asarray(est.covariance).reshape(4, 4)[np.ix_([0, 2], [0, 2])]
        rel = np.array([(p.x - x, p.y - y) for p in by_ns["ellipse"].points])
        d2 = np.einsum("ki,ij,kj->k", rel, np.linalg.inv(cov), rel)
        np.testing.assert_allclose(d2, 4.0, rtol=1e-6)
        # the bearing line: from the ownship along the input bag's bearing, to the range
        bearing = bearings[round(_seconds(est.header.stamp) * 1e3)]
        p0, p1 = by_ns["bearing"].points
        nautical = math.atan2(p1.x - p0.x, p1.y - p0.y) % (2 * math.pi)
        assert nautical == pytest.approx(bearing.bearing % (2 * math.pi), abs=1e-9)
        assert math.hypot(p1.x - p0.x, p1.y - p0.y) == pytest.approx(est.range)
        assert by_ns["label"].text.startswith("target (ekf, ")


def test_contacts_that_time_out_get_delete_markers(tmp_path: Path) -> None:
    """contact_timeout 30 s < the 40 s scan interval: the contact expires between scans."""
    out = _track(tmp_path, "timeout", "    contact_timeout: 30.0\n")
    topics = _decoded(out)
    estimates = topics["/track/estimate"]
    assert [e.scans for _, e in estimates] == [1] * 49  # every bearing starts it again
    arrays = topics["/track/markers"][1:]  # after the DELETEALL
    deletes = [(t, a) for t, a in arrays if all(m.action == DELETE for m in a.markers)]
    assert len(deletes) == 48 and len(arrays) == 49 + 48
    mid = marker_id("target")
    for t, array in deletes:
        assert [(m.ns, m.id) for m in array.markers] == [(ns, mid) for ns in NAMESPACES]
        assert _seconds(array.markers[0].header.stamp) == pytest.approx(t * 1e-9)
    times = [t for t, _ in arrays]
    assert times == sorted(times)  # each DELETE between the two scans of its contact
    first_estimate, first_delete = estimates[0][0], deletes[0][0]
    assert first_estimate + 30 * 10**9 < first_delete <= estimates[1][0]


def test_odometry_in_another_frame_is_dropped_unless_accepted(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The sample bag's odometry is in ``map``: a tracker whose world is ``odom`` drops it."""
    _track(tmp_path, "strict", "    world_frame: odom\n")
    printed = capsys.readouterr()
    text = printed.out
    assert "0 estimates from 49 bearings and 1921 odometry messages" in text, text
    assert "(dropped: frame_mismatch 1921, no_odometry 49)" in text, text
    warning = "odometry header.frame_id is 'map', not the tracker's world_frame 'odom'"
    assert printed.err.count(warning) == 3, printed.err  # three per kind, then quiet
    out = _track(tmp_path, "any", "    world_frame: odom\n    accept_any_odom_frame: true\n")
    text = capsys.readouterr().out
    assert "49 estimates from 49 bearings" in text, text
    topics = _decoded(out)
    assert {e.header.frame_id for _, e in topics["/track/estimate"]} == {"odom"}
    assert {m.header.frame_id for _, a in topics["/track/markers"] for m in a.markers} == {"odom"}


def test_a_robots_odom_frame_is_tracked_with_no_parameter_set(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Odometry in ``odom`` (a robot's, REP 105), the shipped tracker parameters: the world
    frame is the first odometry's, and every estimate and marker is in it."""
    sim_params = tmp_path / "sim.yaml"
    sim_params.write_text("sim:\n  ros__parameters:\n    world_frame: odom\n")
    bag = tmp_path / "robot"
    argv = ["bag", "record-sim", "--out", str(bag), "--params", str(sim_params), "--no-clock"]
    assert main(argv) == 0
    out = tmp_path / "robot_track"
    assert (
        main(
            [
                "bag",
                "track",
                str(bag),
                "--params",
                str(config_file("tracker.yaml")),
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "49 estimates from 49 bearings" in text, text
    topics = _decoded(out)
    assert {e.header.frame_id for _, e in topics["/track/estimate"]} == {"odom"}
    assert {o.header.frame_id for _, o in topics["/track/odom"]} == {"odom"}
    assert {m.header.frame_id for _, a in topics["/track/markers"] for m in a.markers} == {"odom"}
