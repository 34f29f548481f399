"""``/clock`` over real DDS: what our publishers offer, and who hears them.

ROS 2's own ``/clock`` publishers (rclcpp's ``ClockQoS``: ``ros2 bag play --clock``,
simulators) are best effort, keep last 1; every rclpy and rclcpp ``TimeSource`` subscribes best
effort with depth 1.  Ours (the sim's ``publish_clock``, ``bag play --clock``) keep the newest
time only and are reliable, so that a reliable subscription hears them as well as a
``TimeSource``; our own ``/clock`` subscription (the probe's) is best effort, so that it hears
a ``ClockQoS`` publisher too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from helpers.result_lines import result_line

from ppf_tma.interface.probe_lines import parse_line
from ppf_tma.launch.launch_files import node_launch_command
from ppf_tma.launch.procs import NodeProcess, python_cmd, ros_env, start_node, stop_all

HELPER = Path(__file__).parent / "helpers" / "ros_clock_probe.py"
BAGS = Path(__file__).resolve().parents[1] / "bags"

pytestmark = pytest.mark.ros


def _listen(env: dict[str, str], start: Any) -> dict[str, Any]:
    """Start the two-subscription listener, then the publisher(s) *start* returns; the result."""
    probe = start_node(python_cmd(str(HELPER), "listen", "--count", "20"), env, name="probe")
    nodes: list[NodeProcess] = [probe]
    try:
        assert probe.wait_for("^READY$", timeout=30), probe.output()
        nodes += start()
        line = probe.wait_for("^RESULT ", timeout=60)
        assert line is not None, probe.output() + "".join(n.output() for n in nodes[1:])
        result: dict[str, Any] = result_line(line)
        return result
    finally:
        stop_all(nodes)


def _heard_by_both(result: dict[str, Any], first_s: float) -> None:
    assert result["counts"]["best_effort"] >= 20 and result["counts"]["reliable"] >= 20, result
    for kind in ("best_effort", "reliable"):  # the scenario's (bag's) time, moving forward
        assert first_s <= result["first"][kind] < result["last"][kind], (kind, result)
    assert result["sim_time_now"] >= first_s, result  # a use_sim_time node follows it
    (offered,) = result["offered"]
    assert offered["reliability"] == "RELIABLE" and offered["durability"] == "VOLATILE", offered


@pytest.mark.timeout(120)
def test_the_sims_clock_reaches_best_effort_and_reliable_subscribers(
    tmp_path: Path, ros_domain: int
) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    params = {"publish_clock": True, "time_scale": 100.0, "start_time_s": 1e9}

    def sim() -> list[NodeProcess]:
        return [start_node(node_launch_command(env, "sim", params, tmp_path), env, name="sim")]

    _heard_by_both(_listen(env, sim), 1e9)


@pytest.mark.timeout(120)
def test_bag_play_clock_reaches_best_effort_and_reliable_subscribers(
    tmp_path: Path, ros_domain: int
) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    bag = BAGS / "paper_gaussian"
    cmd = python_cmd("-m", "ppf_tma.cli", "bag", "play", str(bag), "--clock", "--rate", "20")

    def play() -> list[NodeProcess]:
        return [start_node(cmd, env, name="play")]

    _heard_by_both(_listen(env, play), 1e9)


@pytest.mark.timeout(120)
def test_our_clock_subscription_hears_a_clockqos_publisher(
    tmp_path: Path, ros_domain: int
) -> None:
    """The probe (``--clock``) counts the clocks of a best-effort ``ClockQoS`` publisher, as
    from ``ros2 bag play --clock``; a reliable subscription would get none."""
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    probe = start_node(python_cmd("-m", "ppf_tma.ros.probe", "--clock"), env, name="probe")
    publisher = None
    try:
        assert probe.wait_for("^READY$", timeout=30), probe.output()
        publisher = start_node(python_cmd(str(HELPER), "publish"), env, name="publisher")
        assert publisher.wait_for("^PUBLISHING$", timeout=30), publisher.output()
        listener = start_node(
            python_cmd(str(HELPER), "listen", "--count", "20", "--timeout", "8"),
            env,
            name="listener",
        )
        line = listener.wait_for("^RESULT ", timeout=40)
        assert line is not None, listener.output()
        result = result_line(line)
        assert result["counts"]["best_effort"] >= 20, result
        assert result["counts"]["reliable"] == 0, result  # incompatible QoS: nothing
        stop_all([listener])
    finally:
        codes = stop_all([n for n in (publisher, probe) if n is not None])
    assert codes["probe"] == 0, probe.output()
    records = [parse_line(line) for line in probe.lines()]
    clock = [record for kind, record in filter(None, records) if kind == "CLOCK"]
    assert clock and clock[0]["count"] >= 20 and clock[0]["monotonic"], probe.output()
    assert clock[0]["first"] >= 1e9, clock
