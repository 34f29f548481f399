"""``ppf-tma launch`` as a process: it starts a file's nodes, reports their exits, and stops
them on Ctrl-C or SIGTERM (SIGINT first, SIGKILL for a node that ignores it).

No ROS: the nodes are small scripts of a package in a temporary ament prefix.
"""

from __future__ import annotations

import os
import signal
import sys
import textwrap
import time
from pathlib import Path

import pytest

from ppf_tma.launch.interpreter import describe
from ppf_tma.launch.procs import NodeProcess, python_cmd, start_node, stop_all
from ppf_tma.launch.session import LaunchSession

SCRIPTS = {
    # prints its command line (to stdout) and a line to stderr, then exits 0
    "talker": """
        import sys, time
        print("argv", sys.argv[1:], flush=True)
        print("to stderr", file=sys.stderr, flush=True)
        """,
    "failing": "import sys\nprint('failing now', flush=True)\nsys.exit(3)\n",
    # runs until SIGINT, then exits 0 (a well-behaved node)
    "spinner": """
        import signal, sys, time
        signal.signal(signal.SIGINT, lambda *a: sys.exit(0))
        print("spinning", flush=True)
        while True:
            time.sleep(0.05)
        """,
    # prints its pid, then dies (exit 3) after 0.2 s: a node that crashes
    "crasher": """
        import os, sys, time
        print("crasher pid", os.getpid(), flush=True)
        time.sleep(0.2)
        sys.exit(3)
        """,
    # ignores SIGINT (a node hung in DDS shutdown): only SIGKILL ends it
    "stubborn": """
        import signal, time
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print("ignoring SIGINT", flush=True)
        while True:
            time.sleep(0.05)
        """,
}


@pytest.fixture
def prefix(tmp_path: Path) -> Path:
    root = tmp_path / "install"
    (root / "share/ament_index/resource_index/packages").mkdir(parents=True)
    (root / "share/ament_index/resource_index/packages/fake_pkg").write_text("")
    lib = root / "lib/fake_pkg"
    lib.mkdir(parents=True)
    for name, body in SCRIPTS.items():
        (lib / name).write_text(f"#!{sys.executable}\n" + textwrap.dedent(body))
        (lib / name).chmod(0o755)
    return root


def launch(tmp_path: Path, prefix: Path, body: str) -> NodeProcess:
    path = tmp_path / "test.launch.xml"
    path.write_text(textwrap.dedent(body))
    cmd = python_cmd(
        "-m", "ppf_tma.cli", "launch", str(path), "--domain-id", "0",
        "--log-dir", str(tmp_path / "log"),
    )  # fmt: skip
    return start_node(cmd, {"AMENT_PREFIX_PATH": str(prefix), "PATH": "/usr/bin:/bin"})


@pytest.mark.timeout(60)
def test_nodes_run_to_their_end_and_each_exit_is_reported(tmp_path: Path, prefix: Path) -> None:
    body = """
        <launch>
          <node pkg="fake_pkg" exec="talker" name="tk" namespace="ns" output="screen">
            <remap from="a" to="b"/>
          </node>
          <node pkg="fake_pkg" exec="failing" output="log"/>
        </launch>
    """
    launcher = launch(tmp_path, prefix, body)
    assert launcher.wait(40.0) == 1, launcher.output()
    out = launcher.output()
    exe = prefix / "lib/fake_pkg"
    assert "[INFO] [talker-1]: process started with pid [" in out
    argv = "['--ros-args', '-r', '__node:=tk', '-r', '__ns:=/ns', '-r', 'a:=b']"
    assert f"[talker-1] argv {argv}" in out and "[talker-1] to stderr" in out
    assert "[INFO] [talker-1]: process has finished cleanly [pid " in out
    assert "failing now" not in out  # output="log": in its log file only
    assert "failing now" in (tmp_path / "log/failing-2.log").read_text()
    assert "[ERROR] [failing-2]: process has died [pid " in out
    assert f"exit code 3, cmd '{exe / 'failing'} --ros-args']" in out
    assert "nodes that did not exit cleanly: {'failing-2': 3}" in out
    assert "ROS domain 0, DDS on loopback only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in out


@pytest.mark.timeout(60)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_stops_every_node_and_kills_one_that_ignores_sigint(
    tmp_path: Path, prefix: Path, sig: signal.Signals
) -> None:
    body = """
        <launch>
          <node pkg="fake_pkg" exec="spinner" output="screen"/>
          <node pkg="fake_pkg" exec="stubborn" output="screen"/>
        </launch>
    """
    launcher = launch(tmp_path, prefix, body)
    assert launcher.wait_for(r"\[stubborn-2\] ignoring SIGINT", 30.0), launcher.output()
    assert launcher.wait_for(r"\[spinner-1\] spinning", 10.0), launcher.output()
    launcher.proc.send_signal(sig)
    assert launcher.wait(30.0) == 1, launcher.output()
    out = launcher.output()
    stopping = "user interrupted with ctrl-c" if sig == signal.SIGINT else "SIGTERM received"
    assert stopping in out
    assert "[INFO] [spinner-1]: process has finished cleanly" in out
    assert "[ERROR] [stubborn-2]: process has died [pid " in out and "exit code -9" in out
    assert "nodes that did not exit cleanly: {'stubborn-2': -9}" in out


@pytest.mark.timeout(60)
def test_a_respawning_node_is_started_again_until_its_retries_are_used(
    tmp_path: Path, prefix: Path
) -> None:
    body = """
        <launch>
          <node pkg="fake_pkg" exec="crasher" output="screen" respawn="true"
                respawn_delay="0.3" respawn_max_retries="2"/>
        </launch>
    """
    launcher = launch(tmp_path, prefix, body)
    assert launcher.wait(40.0) == 1, launcher.output()  # its last exit was 3
    out = launcher.output()
    pids = [line.split()[-1] for line in launcher.lines() if "crasher pid" in line]
    assert len(pids) == 3 and len(set(pids)) == 3, out  # the first start and 2 respawns
    assert out.count("[ERROR] [crasher-1]: process has died [pid ") == 3, out
    assert "[INFO] [crasher-1]: respawning in 0.3 s (respawn 1)" in out
    assert "[INFO] [crasher-1]: respawning in 0.3 s (respawn 2)" in out
    assert "respawn 3" not in out
    assert (tmp_path / "log/crasher-1.log").read_text().count("crasher pid") == 3  # one log


@pytest.mark.timeout(60)
def test_an_exit_not_yet_reported_keeps_the_session_waiting_for_its_respawn(
    tmp_path: Path, prefix: Path
) -> None:
    # The supervising loop reports exits, then asks what still runs. A node that died between
    # the two had neither a live process nor a respawn scheduled, so the loop ended and the
    # respawn was never made (CI: 2 of 3 starts). Here the exit lands between the two on purpose.
    path = tmp_path / "test.launch.xml"
    path.write_text(
        '<launch><node pkg="fake_pkg" exec="crasher" respawn="true" '
        'respawn_max_retries="1"/></launch>'
    )
    env = {"AMENT_PREFIX_PATH": str(prefix), "PATH": "/usr/bin:/bin"}
    with LaunchSession(env, log_dir=tmp_path / "log", screen=None) as session:
        (item,) = session.start(describe(path, {}, env))
        assert item.process.wait(20.0) == 3
        assert session.running() == [item]  # exited, not yet reported: still the session's
        assert session.wait(20.0)
        assert item.respawns == 1 and item.process.returncode == 3


@pytest.mark.timeout(60)
def test_a_killed_node_respawns_and_a_stop_respawns_nothing(tmp_path: Path, prefix: Path) -> None:
    body = """
        <launch>
          <node pkg="fake_pkg" exec="spinner" output="screen" respawn="true"/>
        </launch>
    """
    launcher = launch(tmp_path, prefix, body)
    started = launcher.wait_for(r"\[spinner-1\]: process started with pid \[", 30.0)
    assert started, launcher.output()
    assert launcher.wait_for(r"\[spinner-1\] spinning", 10.0), launcher.output()
    first = int(started.split("[")[-1].rstrip("]"))
    os.kill(first, signal.SIGKILL)  # the node dies
    again = launcher.wait_for(
        lambda line: "process started with pid [" in line and f"[{first}]" not in line, 30.0
    )
    assert again, launcher.output()
    assert launcher.wait_for("exit code -9", 5.0), launcher.output()
    second = int(again.split("[")[-1].rstrip("]"))
    assert second != first and launcher.proc.poll() is None
    spinning = 0
    for _ in range(100):  # the new process has installed its SIGINT handler
        spinning = launcher.output().count("[spinner-1] spinning")
        if spinning == 2:
            break
        time.sleep(0.1)
    assert spinning == 2, launcher.output()
    launcher.proc.send_signal(signal.SIGINT)
    assert launcher.wait(30.0) == 0, launcher.output()  # a respawned node counts by its last run
    out = launcher.output()
    assert out.count("process started with pid [") == 2, out  # stopping respawned nothing
    assert f"[INFO] [spinner-1]: process has finished cleanly [pid {second}]" in out


SLOW_STOPPER = """
import os, signal, sys, time
calls = []
def on_sigint(*_):
    calls.append(1)
    if len(calls) > 1:
        os._exit(7)  # a second SIGINT: what Python's finalisation does to a node (dies by it)
signal.signal(signal.SIGINT, on_sigint)
print("spinning", flush=True)
while not calls:
    time.sleep(0.02)
time.sleep(float(sys.argv[1]))  # a node slow to shut down (a loaded machine, DDS teardown)
sys.exit(0)
"""


@pytest.mark.timeout(60)
def test_stop_all_sends_one_sigint_and_waits_for_a_slow_node(tmp_path: Path) -> None:
    script = tmp_path / "slow.py"
    script.write_text(SLOW_STOPPER)
    # the second is still shutting down when the first has exited
    nodes = [start_node([sys.executable, str(script), f"{0.5 + i}"], {"PATH": "/usr/bin:/bin"},
                        name=f"s{i}") for i in range(2)]  # fmt: skip
    for node in nodes:
        assert node.wait_for("spinning", 20.0), node.output()
    assert stop_all(nodes) == {"s0": 0, "s1": 0}
