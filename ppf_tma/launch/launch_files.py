"""ppf_tma's launch files driven from Python: the demo, the benchmarks and the tests start their
sim and trackers through ``launch/*.launch.xml`` as a user's ``ros2 launch`` would.

Parameters are given as a node's parameter dict; each one the launch file declares as an
argument (``filter``, ``time_scale``, ...) is passed as ``name:=value`` (the file sets it after
the params file); when some are not, all of them go into a copy of the params file (the
shipped one, or the one given), keyed ``/**`` so that a renamed or namespaced node reads it.
Adding a demo or test option is so one entry in that dict, whether or not a launch argument
exists for it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml  # type: ignore[import-untyped]

from ppf_tma.interface import topics
from ppf_tma.interface.params.files import load_params_file, yaml_scalar
from ppf_tma.launch.ament import find_share_file
from ppf_tma.launch.interpreter import LaunchPlan, declared_args, describe

PACKAGE = "ppf_tma"
TRACKING = "tracking.launch.xml"
"""The sim and a tracker."""
SIM = "sim.launch.xml"
"""The sim alone."""
TRACKER = "tracker.launch.xml"
"""A tracker alone."""


def launch_file(name: str, env: Mapping[str, str]) -> Path:
    """One of ppf_tma's launch files, found in the ament index as ``ros2 launch`` finds it.

    :param name: e.g. ``tracking.launch.xml``.
    :param env: its ``AMENT_PREFIX_PATH`` is searched (``make setup`` installs the venv's).
    :raises LookupError: when the package or the file is not installed.
    """
    return find_share_file(PACKAGE, name, env.get("AMENT_PREFIX_PATH", ""))


def launch_value(value: Any) -> str:
    """A parameter value as launch argument text that the launch file types back the same.

    :param value: bool, int, float, str or a list of those.
    """
    return yaml_scalar(list(value) if isinstance(value, tuple) else value)


def params_copy(
    base: Path, node: str, overrides: Mapping[str, Any], out_dir: Path, file_name: str
) -> Path:
    """A params file with *base*'s values for *node* and *overrides*, keyed ``/**``.

    :param base: a ROS 2 params file.
    :param node: the section of *base* to start from (its node name, or ``/**``).
    :param overrides: parameter name -> value.
    :param out_dir: where the copy goes.
    :param file_name: its name.
    """
    values = load_params_file(base, node)
    values.update({k: list(v) if isinstance(v, tuple) else v for k, v in overrides.items()})
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / file_name
    document = {"/**": {"ros__parameters": values}}
    path.write_text(yaml.safe_dump(document, default_flow_style=False), encoding="utf-8")
    return path


def node_arguments(
    name: str,
    env: Mapping[str, str],
    params: Mapping[str, Any],
    *,
    params_file_arg: str,
    base_file: Path | None,
    base_node: str,
    work_dir: Path,
) -> dict[str, str]:
    """The launch arguments of one of ppf_tma's launch files that give a node *params*.

    :param name: the launch file that starts the node (``sim.launch.xml``, ...).
    :param env: the nodes' environment.
    :param params: node parameters (see the module doc).
    :param params_file_arg: the file's argument that names the node's params file.
    :param base_file: the params file to start from (None: the file's default).
    :param base_node: the section of *base_file* to read.
    :param work_dir: where a params copy goes.
    """
    path = launch_file(name, env)
    declared = {a.name for a in declared_args(path, env)}
    launch_args = {k: launch_value(v) for k, v in params.items() if k in declared}
    rest = {k: v for k, v in params.items() if k not in declared}
    if rest or base_file is not None:
        if base_file is None:
            base_file = Path(describe(path, {}, env).configurations[params_file_arg])
        copy = params_copy(base_file, base_node, params, work_dir, f"{base_node}.params.yaml")
        launch_args[params_file_arg] = str(copy)
    return launch_args


def sim_arguments(
    env: Mapping[str, str],
    params: Mapping[str, Any],
    work_dir: Path,
    params_file: Path | None = None,
) -> dict[str, str]:
    """Launch arguments of ``sim.launch.xml`` (and ``tracking.launch.xml``) for sim *params*.

    :param env: the nodes' environment.
    :param params: sim parameters.
    :param work_dir: where a params copy goes.
    :param params_file: the sim's params file (default: the shipped one).
    """
    return node_arguments(
        SIM,
        env,
        params,
        params_file_arg="sim_params_file",
        base_file=params_file,
        base_node="sim",
        work_dir=work_dir,
    )


def tracker_arguments(
    env: Mapping[str, str],
    node_name: str,
    params: Mapping[str, Any],
    work_dir: Path,
    *,
    namespace: str | None = None,
    params_file: Path | None = None,
) -> dict[str, str]:
    """Launch arguments of ``tracker.launch.xml`` for one tracker named *node_name*.

    :param env: the nodes' environment.
    :param node_name: its node name.
    :param params: tracker parameters.
    :param work_dir: where a params copy goes (``<work_dir>/<node_name>/``).
    :param namespace: its namespace (None: the root); its inputs stay the root's
        ``/bearing``, ``/ownship/odom`` and ``/ownship/fix``.
    :param params_file: the tracker's params file (default: the shipped one).
    """
    args = node_arguments(
        TRACKER,
        env,
        params,
        params_file_arg="tracker_params_file",
        base_file=params_file,
        base_node="tracker",
        work_dir=work_dir / node_name,
    )
    args["tracker_name"] = node_name
    if namespace:
        args["namespace"] = topics.absolute(namespace)
        args["bearing_topic"] = topics.absolute(topics.BEARING_TOPIC)
        args["odom_topic"] = topics.absolute(topics.OWNSHIP_ODOM_TOPIC)
        args["fix_topic"] = topics.absolute(topics.OWNSHIP_FIX_TOPIC)
    return args


def sim_plan(
    env: Mapping[str, str],
    params: Mapping[str, Any],
    work_dir: Path,
    params_file: Path | None = None,
) -> LaunchPlan:
    """``sim.launch.xml`` with the sim's parameters *params* (see :func:`sim_arguments`)."""
    return describe(launch_file(SIM, env), sim_arguments(env, params, work_dir, params_file), env)


def tracker_plan(
    env: Mapping[str, str],
    node_name: str,
    params: Mapping[str, Any],
    work_dir: Path,
    *,
    namespace: str | None = None,
    params_file: Path | None = None,
) -> LaunchPlan:
    """``tracker.launch.xml``: one tracker (see :func:`tracker_arguments`)."""
    args = tracker_arguments(
        env, node_name, params, work_dir, namespace=namespace, params_file=params_file
    )
    return describe(launch_file(TRACKER, env), args, env)


def tracking_plan(
    env: Mapping[str, str],
    sim_params: Mapping[str, Any],
    tracker_params: Mapping[str, Any],
    work_dir: Path,
    *,
    sim_params_file: Path | None = None,
    tracker_params_file: Path | None = None,
) -> LaunchPlan:
    """``tracking.launch.xml``: the sim and one tracker (named ``tracker``) in the root.

    :param env: the nodes' environment.
    :param sim_params: sim parameters (not ``publish_clock``: the file sets it from
        ``use_sim_time``).
    :param tracker_params: tracker parameters.
    :param work_dir: where params copies go.
    :param sim_params_file: the sim's params file (default: the shipped one).
    :param tracker_params_file: the tracker's params file (default: the shipped one).
    :raises ValueError: for ``publish_clock`` in *sim_params*.
    """
    if "publish_clock" in sim_params:
        raise ValueError("tracking.launch.xml sets the sim's publish_clock from use_sim_time")
    args = sim_arguments(env, sim_params, work_dir, sim_params_file)
    args.update(
        tracker_arguments(
            env, "tracker", tracker_params, work_dir, params_file=tracker_params_file
        )
    )
    return describe(launch_file(TRACKING, env), args, env)


def node_launch_command(
    env: Mapping[str, str],
    exec_name: str,
    params: Mapping[str, Any],
    work_dir: Path,
    *,
    node_name: str | None = None,
    namespace: str | None = None,
) -> list[str]:
    """The command line ``sim.launch.xml`` or ``tracker.launch.xml`` gives one node.

    For the tests and tools that start one node as a process of their own (and read its
    output): the same command line ``ppf-tma launch`` / ``ros2 launch`` would run.

    :param env: the node's environment.
    :param exec_name: ``sim`` or ``tracker``.
    :param params: the node's parameters.
    :param work_dir: where its params files go.
    :param node_name: its node name (default: the file's, ``sim`` or ``tracker``).
    :param namespace: its namespace (a tracker's inputs stay the root's; a sim's topics move).
    :raises ValueError: for another executable.
    """
    if exec_name == "tracker":
        plan = tracker_plan(env, node_name or "tracker", params, work_dir, namespace=namespace)
    elif exec_name == "sim":
        args = sim_arguments(env, params, work_dir / (node_name or "sim"))
        if namespace:
            args["namespace"] = topics.absolute(namespace)
        if node_name:
            args["sim_name"] = node_name
        plan = describe(launch_file(SIM, env), args, env)
    else:
        raise ValueError(f"no launch file starts {exec_name!r} (sim, tracker)")
    (node,) = plan.nodes
    return node.command(work_dir / "params")
