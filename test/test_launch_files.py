"""ppf_tma's launch files (``launch/*.launch.xml``) as installed, and ``ppf-tma launch``.

The files are read from the venv's ament layout (``make setup``), as ``ros2 launch ppf_tma
FILE`` reads them.  The last test starts them for real: ``ppf-tma launch ppf_tma
tracking.launch.xml filter:=ekf namespace:=/a`` and a probe in ``/a`` that hears the estimates.
"""

from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path

import pytest
import yaml  # type: ignore[import-untyped]

from ppf_tma.cli import main
from ppf_tma.interface.params import SCHEMAS
from ppf_tma.interface.probe_lines import parse_line
from ppf_tma.launch.interpreter import LaunchPlan, describe
from ppf_tma.launch.launch_files import TRACKER, TRACKING, launch_file, tracker_plan
from ppf_tma.launch.node_action import NodeLaunch
from ppf_tma.launch.procs import python_cmd, ros_env, start_node, stop_all
from ppf_tma.launch.xml_tree import load_xml

ENV = ros_env(0)
SHARE = Path(sys.prefix) / "share" / "ppf_tma"
FILES = ("tracking.launch.xml", "tracker.launch.xml", "sim.launch.xml")
TRACKING_ONLY = {("sim", "wait_for_subscribers"): 1}
"""Defaults of tracking.launch.xml that differ from the node's: the sim waits for its tracker."""

pytestmark = pytest.mark.skipif(
    not (SHARE / "launch" / "tracking.launch.xml").exists(),
    reason="ppf_tma's ament layout is not installed (run `make setup`)",
)


def values(node: NodeLaunch) -> dict[str, object]:
    return {p[0]: p[1] for p in node.params if not isinstance(p, Path)}


def by_name(plan: LaunchPlan) -> dict[str, NodeLaunch]:
    return {str(n.name): n for n in plan.nodes}


@pytest.mark.parametrize("name", FILES)
def test_the_files_are_installed_and_their_defaults_are_the_nodes(name: str) -> None:
    path = launch_file(name, ENV)
    assert path == SHARE / "launch" / name
    plan = describe(path, {}, ENV)
    assert plan.nodes, name
    for node in plan.nodes:
        schema = SCHEMAS[node.exec_name]
        assert node.package == "ppf_tma" and node.output == "screen"
        assert node.executable == Path(sys.prefix) / "lib" / "ppf_tma" / node.exec_name
        (params_file,) = [p for p in node.params if isinstance(p, Path)]
        assert params_file == SHARE / "config" / f"{node.exec_name}.yaml"
        assert node.params[0] == params_file  # the file first: the arguments win over it
        defaults = schema.defaults() | {"use_sim_time": False}
        for param, value in values(node).items():
            expected = TRACKING_ONLY.get((node.exec_name, param), defaults[param])
            if name != TRACKING:
                expected = defaults[param]
            assert value == expected and type(value) is type(expected), (name, param, value)


@pytest.mark.parametrize("name", FILES)
def test_argument_descriptions_list_the_parameters_choices(name: str) -> None:
    """An argument that sets a parameter with choices lists them as the schema has them."""
    root = load_xml(SHARE / "launch" / name)
    elements = [root, *(c for e in root.children for c in [e, *e.children])]
    nodes = [e for e in elements if e.tag == "node"]
    args = [e for e in root.children if e.tag == "arg"]
    descriptions = {e.attrs["name"]: e.attrs.get("description", "") for e in args}
    for node in nodes:
        schema = SCHEMAS[node.attrs["exec"]]
        for param in (p for p in node.children if p.tag == "param" and "name" in p.attrs):
            arg = param.attrs["value"].removeprefix("$(var ").removesuffix(")")
            spec = (
                schema.spec(param.attrs["name"]) if param.attrs["name"] in schema.names else None
            )
            if spec is not None and spec.choices:
                assert " | ".join(spec.choices) in descriptions[arg], (name, arg, spec.choices)


def test_the_managed_tracker_file_is_the_tracker_file_with_autostart() -> None:
    """tracker_managed.launch.xml declares every argument of tracker.launch.xml with its
    default and description, and starts ``tracker_managed`` as tracker.launch.xml starts
    ``tracker`` (plus ``autostart``, true unless told)."""
    managed_path = launch_file("tracker_managed.launch.xml", ENV)
    plain, managed = describe(launch_file(TRACKER, ENV), {}, ENV), describe(managed_path, {}, ENV)
    plain_args = {a.name: (a.default, a.description) for a in plain.args}
    managed_args = {a.name: (a.default, a.description) for a in managed.args}
    assert managed_args.pop("autostart")[0] == "true"
    assert managed_args == plain_args  # every argument, its default and its description
    (node,), (managed_node,) = plain.nodes, managed.nodes
    assert managed_node.exec_name == "tracker_managed" and managed_node.name == node.name
    assert managed_node.executable == Path(sys.prefix) / "lib" / "ppf_tma" / "tracker_managed"
    assert values(managed_node) == {**values(node), "autostart": True}
    assert managed_node.remaps == node.remaps and managed_node.params[0] == node.params[0]
    assert managed_node.ros_args == node.ros_args and managed_node.respawn == node.respawn
    respawning = {"respawn": "true", "log_level": "debug", "respawn_delay": "0.5"}
    plain_on, managed_on = (
        describe(p, respawning, ENV).nodes[0] for p in (launch_file(TRACKER, ENV), managed_path)
    )
    assert (managed_on.respawn, managed_on.respawn_delay, managed_on.ros_args) == (
        plain_on.respawn,
        plain_on.respawn_delay,
        plain_on.ros_args,
    )
    off = describe(managed_path, {"autostart": "false"}, ENV).nodes[0]
    assert values(off)["autostart"] is False


def test_tracking_takes_every_argument_of_its_two_files() -> None:
    args = {
        "filter": "rpekf",
        "particles": "800",
        "namespace": "/a",
        "noise": "student-t",
        "nu": "2.5",
        "time_scale": "100.0",
        "contacts": "[target, b]",
        "use_sim_time": "true",
        "seed": "7",
    }
    nodes = by_name(describe(launch_file(TRACKING, ENV), args, ENV))
    assert set(nodes) == {"sim", "tracker"}
    assert nodes["sim"].namespace == nodes["tracker"].namespace == "/a"
    assert values(nodes["tracker"]) == {
        "filter": "rpekf",
        "particles": 800,
        "world_frame": "",
        "accept_any_odom_frame": False,
        "use_sim_time": True,
    }
    sim = values(nodes["sim"])
    assert sim["noise"] == "student-t" and sim["nu"] == 2.5 and sim["time_scale"] == 100.0
    assert sim["contacts"] == ["target", "b"] and sim["seed"] == 7
    assert sim["publish_clock"] is True  # follows use_sim_time
    assert sim["wait_for_subscribers"] == 1
    assert nodes["tracker"].remaps == (
        ("bearing", "bearing"),
        ("ownship/odom", "ownship/odom"),
        ("ownship/fix", "ownship/fix"),
    )


def test_a_namespaced_tracker_reads_the_root_topics(tmp_path: Path) -> None:
    plan = tracker_plan(ENV, "ekf", {"filter": "ekf", "shard": "1/2"}, tmp_path, namespace="ekf")
    (node,) = plan.nodes
    cmd = node.command(tmp_path / "params")
    assert cmd[:9] == [
        str(node.executable), "--ros-args", "--log-level", "info",
        "--ros-args", "-r", "__node:=ekf", "-r", "__ns:=/ekf",
    ]  # fmt: skip
    assert cmd[-6:] == [
        "-r",
        "bearing:=/bearing",
        "-r",
        "ownship/odom:=/ownship/odom",
        "-r",
        "ownship/fix:=/ownship/fix",
    ]
    # shard is no launch argument: it goes into a copy of the params file, keyed /**.
    params_file = Path(cmd[cmd.index("--params-file") + 1])
    copy = yaml.safe_load(params_file.read_text())["/**"]["ros__parameters"]
    assert copy["shard"] == "1/2" and copy["filter"] == "ekf" and copy["particles"] == 5000
    assert set(copy) == set(SCHEMAS["tracker"].names)


def test_cli_shows_args_and_prints_the_command_lines(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["launch", "ppf_tma", TRACKER, "-s"]) == 0
    shown = capsys.readouterr().out
    assert "'bearing_topic':" in shown and "(default: 'bearing')" in shown
    assert (
        main(["launch", str(SHARE / "launch" / TRACKING), "-p", "filter:=ekf", "namespace:=/a"])
        == 0
    )
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith("[sim-1] ") and printed[2].startswith("[tracker-2] ")
    tracker = shlex.split(printed[3])
    assert tracker[:9] == [
        str(Path(sys.prefix) / "lib/ppf_tma/tracker"), "--ros-args", "--log-level", "info",
        "--ros-args", "-r", "__node:=tracker", "-r", "__ns:=/a",
    ]  # fmt: skip
    assert "<launch_params {/a/tracker: {ros__parameters: {filter: ekf}}}>" in printed[3]


def test_the_tracker_file_takes_frames_log_level_and_respawn() -> None:
    """``tracker.launch.xml``'s arguments for a robot: the frames (their defaults the schema's),
    the log level (its ``ros_args``) and respawn, with ``namespace`` and ``use_sim_time``."""
    path = launch_file(TRACKER, ENV)
    declared = {
        e.attrs["name"]: e.attrs.get("default") for e in load_xml(path).children if e.tag == "arg"
    }
    wanted = {"namespace", "use_sim_time", "world_frame", "accept_any_odom_frame", "log_level"}
    assert wanted | {"respawn", "respawn_delay"} <= set(declared)
    assert (declared["log_level"], declared["respawn"]) == ("info", "false")
    (node,) = describe(path, {}, ENV).nodes
    assert node.ros_args == ("--log-level", "info") and not node.respawn
    args = {
        "world_frame": "odom",
        "accept_any_odom_frame": "true",
        "log_level": "debug",
        "respawn": "true",
        "respawn_delay": "0.5",
        "namespace": "/usv",
        "use_sim_time": "true",
    }
    (node,) = describe(path, args, ENV).nodes
    given = values(node)
    assert given["world_frame"] == "odom" and given["accept_any_odom_frame"] is True
    assert given["use_sim_time"] is True and node.namespace == "/usv"
    assert node.ros_args == ("--log-level", "debug")
    assert node.respawn and node.respawn_delay == 0.5 and node.respawn_max_retries == -1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["ppf_tma", TRACKING, "filtr:=ekf"], "launch argument(s) filtr not declared"),
        (["ppf_tma", TRACKING, "filter"], "malformed launch argument 'filter'"),
        (["ppf_tma", "nope.launch.xml"], "file 'nope.launch.xml' was not found in the share"),
        (["no_such_package", TRACKING], "package 'no_such_package' not found"),
        (["ppf_tma"], "'ppf_tma' is not a file; give a launch file"),
    ],
)
def test_cli_errors_are_one_line(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["launch", *argv, "-p"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ppf-tma launch: error: ") and message in err, err
    assert "Traceback" not in err


@pytest.mark.ros
@pytest.mark.timeout(150)
def test_launch_tracking_in_a_namespace_over_dds(tmp_path: Path, ros_domain: int) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    probe_cmd = python_cmd(
        "-m", "ppf_tma.ros.probe", "--estimates", "/a/track/estimate", "--ros-args",
        "-r", "__ns:=/a",
    )  # fmt: skip
    launch_cmd = python_cmd(
        "-m", "ppf_tma.cli", "launch", "ppf_tma", TRACKING, "filter:=ekf", "namespace:=/a",
        "time_scale:=200.0", "wait_for_subscribers:=2", "--domain-id", str(ros_domain),
        "--log-dir", str(tmp_path / "launch"),
    )  # fmt: skip
    probe = start_node(probe_cmd, env, name="probe")
    launcher = None
    try:
        assert probe.wait_for("^READY$", 60.0), probe.output()
        launcher = start_node(launch_cmd, env, name="launch")
        finished = launcher.wait_for(r"\[sim-1\]: process has finished cleanly", 90.0)
        assert finished, launcher.output()
        assert launcher.wait_for(r"\[tracker-2\] .*\[a\.tracker\]: tracking with ekf", 1.0)
        # The sim is done; the tracker may still be answering its last bearings.
        deadline = time.monotonic() + 15.0
        while True:
            records = [parse_line(line) for line in probe.lines()]
            estimates = [r for kind, r in filter(None, records) if kind == "EST"]
            bearings = [r for kind, r in filter(None, records) if kind == "BRG"]
            if len(estimates) >= 49 or time.monotonic() > deadline:
                break
            time.sleep(0.2)
        assert len(bearings) == 49, probe.output()[-2000:]
        # bearings travel best effort: on failure, say what the tracker logged (its drops)
        assert len(estimates) >= 47, launcher.output()[-4000:]
        assert {e["filter"] for e in estimates} == {"ekf"}
        assert {e["topic"] for e in estimates} == {"/a/track/estimate"}
        # Ctrl-C: the launcher stops the tracker (still running: it waits for bearings).
        assert launcher.stop(sigint_timeout=20.0) == 0, launcher.output()
        out = launcher.output()
        assert "user interrupted with ctrl-c (SIGINT)" in out
        assert "[tracker-2]: process has finished cleanly" in out, out
        assert (tmp_path / "launch" / "tracker-2.log").read_text().count("tracking with ekf") == 1
    finally:
        stop_all([p for p in (launcher, probe) if p is not None])
