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
from dataclasses import dataclass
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


@dataclass(frozen=True)
class NodeFile:
    """One of ppf_tma's launch files that starts one node, and the arguments it takes.

    :param file_name: the launch file (``sim.launch.xml``, ...).
    :param node: the node's default name, and the section of its params file.
    :param params_file_arg: the argument that names the node's params file.
    :param name_arg: the argument that names the node.
    :param root_inputs: a namespaced node's input topics kept in the root: argument -> topic.
    """

    file_name: str
    node: str
    params_file_arg: str
    name_arg: str
    root_inputs: tuple[tuple[str, str], ...] = ()

    def arguments(
        self,
        env: Mapping[str, str],
        params: Mapping[str, Any],
        work_dir: Path,
        *,
        node_name: str | None = None,
        namespace: str | None = None,
        params_file: Path | None = None,
    ) -> dict[str, str]:
        """The launch arguments that give the node *params* (see the module doc).

        :param env: the nodes' environment.
        :param params: node parameters.
        :param work_dir: where a params copy goes.
        :param node_name: its node name (None: the file's default).
        :param namespace: its namespace (None: the root); :attr:`root_inputs` stay the root's.
        :param params_file: the params file to start from (None: the file's default).
        """
        path = launch_file(self.file_name, env)
        declared = {a.name for a in declared_args(path, env)}
        args = {k: launch_value(v) for k, v in params.items() if k in declared}
        if params_file is not None or any(k not in declared for k in params):
            if params_file is None:
                params_file = Path(describe(path, {}, env).configurations[self.params_file_arg])
            copy = params_copy(
                params_file, self.node, params, work_dir, f"{self.node}.params.yaml"
            )
            args[self.params_file_arg] = str(copy)
        if node_name is not None:
            args[self.name_arg] = node_name
        if namespace:
            args["namespace"] = topics.absolute(namespace)
            args.update((arg, topics.absolute(topic)) for arg, topic in self.root_inputs)
        return args

    def plan(self, env: Mapping[str, str], args: Mapping[str, str]) -> LaunchPlan:
        """The file described with launch arguments *args*.

        :param env: the nodes' environment.
        :param args: e.g. from :meth:`arguments`.
        """
        return describe(launch_file(self.file_name, env), args, env)


SIM_FILE = NodeFile(SIM, "sim", "sim_params_file", "sim_name")
"""``sim.launch.xml``: the sim."""
TRACKER_FILE = NodeFile(
    TRACKER,
    "tracker",
    "tracker_params_file",
    "tracker_name",
    root_inputs=(
        ("bearing_topic", topics.BEARING_TOPIC),
        ("odom_topic", topics.OWNSHIP_ODOM_TOPIC),
        ("fix_topic", topics.OWNSHIP_FIX_TOPIC),
    ),
)
"""``tracker.launch.xml``: one tracker, whose inputs stay the root's ``/bearing``,
``/ownship/odom`` and ``/ownship/fix`` when it is namespaced."""


def sim_plan(
    env: Mapping[str, str],
    params: Mapping[str, Any],
    work_dir: Path,
    params_file: Path | None = None,
) -> LaunchPlan:
    """``sim.launch.xml`` with the sim's parameters *params*.

    :param env: the nodes' environment.
    :param params: sim parameters.
    :param work_dir: where a params copy goes.
    :param params_file: the sim's params file (default: the shipped one).
    """
    return SIM_FILE.plan(env, SIM_FILE.arguments(env, params, work_dir, params_file=params_file))


def tracker_plan(
    env: Mapping[str, str],
    node_name: str,
    params: Mapping[str, Any],
    work_dir: Path,
    *,
    namespace: str | None = None,
    params_file: Path | None = None,
) -> LaunchPlan:
    """``tracker.launch.xml``: one tracker named *node_name*.

    :param env: the nodes' environment.
    :param node_name: its node name.
    :param params: tracker parameters.
    :param work_dir: where a params copy goes (``<work_dir>/<node_name>/``).
    :param namespace: its namespace (None: the root); its inputs stay the root's.
    :param params_file: the tracker's params file (default: the shipped one).
    """
    args = TRACKER_FILE.arguments(
        env,
        params,
        work_dir / node_name,
        node_name=node_name,
        namespace=namespace,
        params_file=params_file,
    )
    return TRACKER_FILE.plan(env, args)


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
    args = SIM_FILE.arguments(env, sim_params, work_dir, params_file=sim_params_file)
    args.update(
        TRACKER_FILE.arguments(
            env,
            tracker_params,
            work_dir / "tracker",
            node_name="tracker",
            params_file=tracker_params_file,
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
    files = {"sim": SIM_FILE, "tracker": TRACKER_FILE}
    if exec_name not in files:
        raise ValueError(f"no launch file starts {exec_name!r} (sim, tracker)")
    node_file = files[exec_name]
    args = node_file.arguments(
        env,
        params,
        work_dir / (node_name or node_file.node),
        node_name=node_name or node_file.node,
        namespace=namespace,
    )
    plan = node_file.plan(env, args)
    (node,) = plan.nodes
    return node.command(work_dir / "params")
