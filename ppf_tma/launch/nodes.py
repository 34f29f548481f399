"""Scenario runs over DDS: the sim and tracker(s) from the launch files, a probe that listens.

:func:`run_scenario` starts the nodes through ``launch/*.launch.xml``
(:mod:`ppf_tma.launch.launch_files`, run by :class:`~ppf_tma.launch.session.LaunchSession`)
with a loopback-only DDS environment from :func:`ppf_tma.launch.procs.ros_env`; every process
is stopped with the timeout -> SIGINT -> SIGKILL escalation of :meth:`NodeProcess.stop`.
:func:`node_command` builds a single node's command line by hand, for the tests and benchmarks
that start one node with unusual arguments.  No rclpy here.
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ppf_tma.interface import topics
from ppf_tma.interface.probe_lines import parse_line
from ppf_tma.launch.interpreter import LaunchPlan
from ppf_tma.launch.launch_files import sim_plan, tracker_plan, tracking_plan
from ppf_tma.launch.procs import NodeProcess, python_cmd, start_node, stop_all, venv_exe
from ppf_tma.launch.session import LaunchSession

PACKAGE_ROOT = Path(__file__).resolve().parents[2]


class LaunchError(RuntimeError):
    """A node did not start, or the run did not finish in time."""


RUN_SIGINT_TIMEOUT_S = 20.0
"""Seconds :func:`run_scenario` gives each node from SIGINT to its exit before SIGKILL, once
the run has finished (its nodes' exit codes are its result)."""
INTERRUPTED_SIGINT_TIMEOUT_S = 5.0
"""The same when the run was interrupted (Ctrl-C, SIGTERM, a failure): the codes are moot and
the command has to stop promptly (``test_ros_cli_signals``: every node gone within 20 s of the
signal; with :data:`RUN_SIGINT_TIMEOUT_S` one node hanging in its DDS shutdown alone took
that long, and the Kilted CI failed there)."""


def config_file(name: str) -> Path:
    """A shipped params file: ``<prefix>/share/ppf_tma/config/NAME``, else the source tree's.

    :param name: e.g. ``tracker.yaml``.
    :raises FileNotFoundError: when neither exists.
    """
    for candidate in (
        Path(sys.prefix) / "share" / "ppf_tma" / "config" / name,
        PACKAGE_ROOT / "config" / name,
    ):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"params file {name} not found in share/ppf_tma/config or config/")


def param_arg(name: str, value: Any) -> str:
    """``name:=value`` in the YAML syntax of ``--ros-args -p``.

    :param name: parameter name.
    :param value: bool, int, float, str or a list of str.
    """
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, float):
        text = repr(value)
    elif isinstance(value, list | tuple):
        text = "[" + ",".join(str(v) for v in value) + "]"
    else:
        text = str(value)
    return f"{name}:={text}"


TRACKER_INPUTS = (topics.OWNSHIP_ODOM_TOPIC, topics.OWNSHIP_FIX_TOPIC, topics.BEARING_TOPIC)
"""The tracker's input topics: a namespaced tracker still reads the root namespace's."""


def node_command(
    exe: str,
    params_file: Path | None = None,
    params: Mapping[str, Any] | None = None,
    node_name: str | None = None,
    namespace: str | None = None,
    shared_inputs: Sequence[str] = TRACKER_INPUTS,
) -> list[str]:
    """Command line of a node executable with its ROS arguments.

    :param exe: ``tracker`` or ``sim`` (found by :func:`venv_exe`).
    :param params_file: a ROS 2 params file.
    :param params: ``-p`` overrides.
    :param node_name: rename the node (``-r __node:=NAME``).
    :param namespace: push the node into a namespace (``-r __ns:=/NS``); its outputs follow,
        the topics of *shared_inputs* are remapped back to the root namespace.
    :param shared_inputs: relative topics a namespaced node reads from the root namespace.
    """
    cmd = [venv_exe(exe), "--ros-args"]
    if node_name:
        cmd += ["-r", f"__node:={node_name}"]
    if namespace:
        cmd += ["-r", f"__ns:={topics.absolute(namespace)}"]
        for topic in shared_inputs:
            cmd += ["-r", f"{topic}:={topics.absolute(topic)}"]
    if params_file is not None:
        cmd += ["--params-file", str(params_file)]
    for name, value in (params or {}).items():
        cmd += ["-p", param_arg(name, value)]
    return cmd


@dataclass
class RunRecords:
    """What the probe heard, and how the nodes ended.

    :param estimates: ``EST`` records.
    :param truths: ``TRUTH`` records.
    :param bearings: ``BRG`` records.
    :param clock: the ``CLOCK`` summary (when counted).
    :param outputs: each node's output, by name.
    :param codes: each node's exit status, by name.
    """

    estimates: list[dict[str, Any]] = field(default_factory=list)
    truths: list[dict[str, Any]] = field(default_factory=list)
    bearings: list[dict[str, Any]] = field(default_factory=list)
    clock: dict[str, Any] | None = None
    outputs: dict[str, str] = field(default_factory=dict)
    codes: dict[str, int] = field(default_factory=dict)

    def add(self, kind: str, record: dict[str, Any]) -> None:
        """File one probe record."""
        if kind == "EST":
            self.estimates.append(record)
        elif kind == "TRUTH":
            self.truths.append(record)
        elif kind == "BRG":
            self.bearings.append(record)
        elif kind == "CLOCK":
            self.clock = record


def _wait_line(node: NodeProcess, pattern: str, timeout: float) -> None:
    if node.wait_for(pattern, timeout) is None:
        raise LaunchError(
            f"{node.name} did not print /{pattern}/ within {timeout:g} s "
            f"(status {node.returncode}):\n{node.output()[-3000:]}"
        )


def run_scenario(
    env: Mapping[str, str],
    sim_params: Mapping[str, Any],
    trackers: Mapping[str, Mapping[str, Any]],
    *,
    clock: bool = False,
    timeout_s: float = 120.0,
    settle_s: float = 1.5,
    on_record: Callable[[str, dict[str, Any]], None] | None = None,
    echo: bool = False,
    sim_params_file: Path | None = None,
    tracker_params_file: Path | None = None,
    namespaced: bool = False,
    namespaces: Mapping[str, str] | None = None,
    log_dir: Path | None = None,
) -> RunRecords:
    """Run trackers, a probe and the sim to the end of the scenario; return what was heard.

    The nodes start through the launch files (:mod:`ppf_tma.launch.launch_files`): one tracker
    named ``tracker`` in the root namespace runs with the sim from ``tracking.launch.xml``,
    anything else from ``sim.launch.xml`` and one ``tracker.launch.xml`` per tracker.  The
    probe (a helper, not a node of the package) starts first; the sim waits until every
    tracker and the probe subscribe to its bearings.

    :param env: environment from ``ros_env`` (loopback DDS, a domain id).
    :param sim_params: parameters of the sim.
    :param trackers: node name -> parameters, one tracker process each.
    :param clock: let the probe count ``/clock``.
    :param timeout_s: longest wall time for the sim to finish.
    :param settle_s: wall time to keep listening after the sim ends.
    :param on_record: called with every probe record as it arrives.
    :param echo: echo the nodes' output on stderr.
    :param sim_params_file: params file of the sim (default: the shipped ``sim.yaml``).
    :param tracker_params_file: params file of the trackers (default: ``tracker.yaml``).
    :param namespaced: run each tracker in the namespace of its name (``/NAME/track/...``;
        the probe listens to every one); otherwise they all publish on ``track/estimate``.
    :param namespaces: tracker name -> namespace, for some trackers only (the others stay in
        the root namespace).
    :param log_dir: where the nodes' logs and params files go (default: a temporary
        directory, removed at the end).
    :raises LaunchError: when a node fails to start or the sim does not finish in time.
    """
    with tempfile.TemporaryDirectory(prefix="ppf_tma_run_") as tmp:
        work = Path(log_dir) if log_dir is not None else Path(tmp)
        spaces = {n: n if namespaced else (namespaces or {}).get(n) for n in trackers}
        sim_all = {"wait_for_subscribers": len(trackers) + 1, **sim_params}
        if list(spaces.items()) == [("tracker", None)] and "publish_clock" not in sim_all:
            plans = [
                tracking_plan(
                    env,
                    sim_all,
                    trackers["tracker"],
                    work / "params",
                    sim_params_file=sim_params_file,
                    tracker_params_file=tracker_params_file,
                )
            ]
        else:
            plans = [
                tracker_plan(
                    env,
                    name,
                    params,
                    work / "params",
                    namespace=spaces[name],
                    params_file=tracker_params_file,
                )
                for name, params in trackers.items()
            ]
            plans.append(sim_plan(env, sim_all, work / "params", sim_params_file))
        estimate_topics = list(
            dict.fromkeys(
                f"/{ns}/{topics.ESTIMATE_TOPIC}" if ns else topics.ESTIMATE_TOPIC
                for ns in spaces.values()
            )
        )
        session = LaunchSession(env, log_dir=work, screen=sys.stderr if echo else None)
        return _run(session, plans, estimate_topics, clock, timeout_s, settle_s, on_record, echo)


def _run(
    session: LaunchSession,
    plans: Sequence[LaunchPlan],
    estimate_topics: Sequence[str],
    clock: bool,
    timeout_s: float,
    settle_s: float,
    on_record: Callable[[str, dict[str, Any]], None] | None,
    echo: bool,
) -> RunRecords:
    records = RunRecords()
    seen = 0
    probe_args = ["--clock"] if clock else []
    for topic in estimate_topics:
        probe_args += ["--estimates", topic]
    # the sim starts when the probe subscribes to its bearings, which the probe does once it
    # has matched every tracker's estimate publisher: none of their estimates is lost
    trackers = sum(1 for plan in plans for node in plan.nodes if node.exec_name == "tracker")
    probe_args += ["--wait-publishers", str(trackers)]
    probe = start_node(
        python_cmd("-m", "ppf_tma.ros.probe", *probe_args), session.env, name="probe", echo=echo
    )

    def drain() -> None:
        nonlocal seen
        lines = probe.lines()
        for line in lines[seen:]:
            parsed = parse_line(line)
            if parsed is not None:
                records.add(*parsed)
                if on_record is not None:
                    on_record(*parsed)
        seen = len(lines)

    interrupted = False
    try:
        for plan in plans:
            session.start(plan)
        for item in session.launched:
            if item.node.exec_name == "tracker":
                _wait_line(item.process, r"tracking with", 30.0)
        _wait_line(probe, r"^READY$", 30.0)
        (sim,) = [i.process for i in session.launched if i.node.exec_name == "sim"]
        deadline = time.monotonic() + timeout_s
        while sim.wait(0.2) is None:
            drain()
            if time.monotonic() > deadline:
                raise LaunchError(f"sim did not finish in {timeout_s:g} s:\n{sim.output()}")
        end = time.monotonic() + settle_s
        while time.monotonic() < end:
            drain()
            time.sleep(0.1)
    except BaseException:
        interrupted = True
        raise
    finally:
        # a tracker of 5000 particles on a loaded CI machine (Kilted) once took over 5 s from
        # SIGINT to its exit and was killed: the exit codes of a finished run are the test's,
        # so give it time; an interrupted run stops promptly
        codes = stop_all(
            [probe, *(i.process for i in session.launched)],
            sigint_timeout=INTERRUPTED_SIGINT_TIMEOUT_S if interrupted else RUN_SIGINT_TIMEOUT_S,
        )
        session.stop()  # reports the exits, closes the logs
        drain()
        named = [(i.node.name or i.label, i.process) for i in session.launched]
        for key, process in [*named, ("probe", probe)]:
            records.codes[key] = codes[process.name]
            records.outputs[key] = process.output()
    return records


def latest_by_contact(
    estimates: Sequence[dict[str, Any]], filter_name: str | None = None
) -> dict[str, dict[str, Any]]:
    """The estimate with the latest stamp of each contact (optionally of one filter).

    :param estimates: ``EST`` records.
    :param filter_name: keep only this filter's.
    """
    out: dict[str, dict[str, Any]] = {}
    for est in estimates:
        if filter_name is not None and est["filter"] != filter_name:
            continue
        cid = est["contact_id"]
        if cid not in out or est["time_s"] > out[cid]["time_s"]:
            out[cid] = est
    return out
