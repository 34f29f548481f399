"""A ``<node>`` of a launch file, evaluated: what to run and the command line ros2 launch builds.

The command line follows ``launch_ros.actions.Node`` (ros2/launch_ros, ``actions/node.py``)::

    <prefix>/lib/<pkg>/<exec> [--ros-args ROS_ARGS...] --ros-args [-r __node:=NAME]
        [-r __ns:=NAMESPACE] [--params-file FILE]... [-r FROM:=TO]...

* ``ros_args`` (split like a shell line, e.g. ``--log-level debug``) come first, in a
  ``--ros-args`` section of their own (``Node(ros_arguments=...)``);

* the namespace is the node's ``namespace`` prefixed with the pushed ``ros_namespace`` unless
  it is absolute, then made absolute (``launch_ros.utilities.prefix_namespace`` and
  ``make_namespace_absolute``); no ``__ns`` when neither is given;
* every ``<param>`` becomes one ``--params-file``, in order: ``from`` passes its file, a
  ``name``/``value`` pair is written to a file of its own (``launch_params_*``) whose key is
  the node's full name when both name and namespace are known, else ``/**``
  (``Node._create_params_file_from_dict``); the value is typed by YAML
  (``launch_ros.utilities.evaluate_parameters``: ``5000`` an integer, ``0.05`` a double,
  ``true`` a bool, ``[a, b]`` a string array, anything else a string);
* the remappings follow, in order.
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import yaml  # type: ignore[import-untyped]

ParamValue = bool | int | float | str | list[bool] | list[int] | list[float] | list[str]
"""A typed parameter value of a launch file."""

OUTPUTS = ("screen", "log", "both")
"""``output`` values: on the screen, in the launch's log file only, or both."""

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def prefix_namespace(base: str | None, namespace: str | None) -> str | None:
    """*namespace* below *base* unless it is absolute (``launch_ros.utilities``).

    :param base: the pushed namespace (``ros_namespace``), or None.
    :param namespace: the node's own, or None.
    """
    if base is None and namespace is None:
        return None
    if namespace is None:
        combined = base or ""
    elif not base or namespace.startswith("/"):
        combined = namespace
    else:
        combined = ("" if base == "/" else base) + "/" + namespace
    return combined if combined == "/" else combined.rstrip("/")


def make_absolute(namespace: str | None) -> str | None:
    """``a/b`` -> ``/a/b`` (None stays None)."""
    if namespace is None or namespace.startswith("/"):
        return namespace
    return "/" + namespace


def namespace_problem(namespace: str) -> str | None:
    """Why *namespace* is not a valid absolute ROS namespace (``rmw_validate_namespace``).

    :param namespace: an absolute namespace.
    :returns: the reason, or None when valid.
    """
    if namespace == "/":
        return None
    if not namespace.startswith("/"):
        return "it must be absolute"
    if namespace.endswith("/"):
        return "it must not end with '/'"
    for token in namespace[1:].split("/"):
        if not token:
            return "it must not contain '//'"
        if not _NAME.match(token):
            return (
                f"token {token!r} must hold only letters, digits and '_' and not start "
                "with a digit"
            )
    return None


def check_node_name(name: str) -> str | None:
    """Why *name* is not a valid ROS node name (``rmw_validate_node_name``), or None."""
    if _NAME.match(name) is None:
        return "a node name holds only letters, digits and '_' and does not start with a digit"
    return None


def typed_value(text: str, param: str, literal: bool = False) -> ParamValue:
    """A ``<param value=...>`` as ros2 launch types it: YAML rules, scalars and uniform lists.

    ``launch.utilities.type_utils.coerce_to_type``: a value without substitutions that YAML
    cannot read stays a string (``can_be_str``); one with substitutions is an error.

    :param text: the value after substitution.
    :param param: the parameter's name (for the message).
    :param literal: the value as written has no substitution.
    :raises ValueError: for text YAML cannot read (unless *literal*) or a value of another
        type.
    """
    try:
        value = yaml.safe_load(text if text else "''")
    except yaml.YAMLError as exc:
        if literal:
            return text
        raise ValueError(f"parameter {param}: value {text!r} is not valid YAML ({exc})") from None
    if isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, list) and value:
        kind = type(value[0])
        if kind in (bool, int, float, str) and all(type(v) is kind for v in value):
            return value
        raise ValueError(
            f"parameter {param}: list {text!r} must be non-empty with items of one type "
            "(bool, int, float or str)"
        )
    raise ValueError(
        f"parameter {param}: value {text!r} is a {type(value).__name__}; allowed are bool, "
        "int, float, str and lists of one of those"
    )


@dataclass(frozen=True)
class NodeLaunch:
    """One node of a launch file, every substitution performed.

    :param executable: the file to run (``<prefix>/lib/<pkg>/<exec>``).
    :param exec_name: the ``exec`` attribute (names the process: ``tracker-2``).
    :param package: the ``pkg`` attribute.
    :param name: the node name (``-r __node:=``), or None.
    :param namespace: the absolute namespace (``-r __ns:=``), or None.
    :param params: in order, a params file (a path) or one ``name``/``value`` pair.
    :param remaps: ``(from, to)`` in order.
    :param output: ``screen``, ``log`` or ``both``.
    :param where: ``FILE:LINE`` of the ``<node>``.
    :param ros_args: the ``ros_args`` attribute, split.
    :param respawn: start the process again when it exits (``ExecuteProcess(respawn=)``),
        until the launch stops.
    :param respawn_delay: seconds between the exit and the new start.
    :param respawn_max_retries: most respawns (-1: no limit).
    """

    executable: Path
    exec_name: str
    package: str | None
    name: str | None
    namespace: str | None
    params: tuple[Path | tuple[str, ParamValue], ...]
    remaps: tuple[tuple[str, str], ...]
    output: str
    where: str
    ros_args: tuple[str, ...] = ()
    respawn: bool = False
    respawn_delay: float = 0.0
    respawn_max_retries: int = -1

    @property
    def full_name(self) -> str | None:
        """``/ns/name`` when both name and namespace are known (the params files' key)."""
        if self.name is None or self.namespace is None:
            return None
        return prefix_namespace(self.namespace, self.name)

    def params_key(self) -> str:
        """Key of the files written for ``name``/``value`` parameters."""
        return self.full_name or "/**"

    def params_yaml(self, name: str, value: ParamValue) -> str:
        """The file ros2 launch writes for one ``name``/``value`` parameter."""
        document = {self.params_key(): {"ros__parameters": {name: value}}}
        return yaml.safe_dump(document, default_flow_style=False)

    def command(self, params_dir: Path | None = None) -> list[str]:
        """The command line, writing each ``name``/``value`` parameter's file.

        :param params_dir: where the files go (default: a new temporary directory).
        """
        out_dir = params_dir or Path(tempfile.mkdtemp(prefix="ppf_tma_launch_"))
        out_dir.mkdir(parents=True, exist_ok=True)
        cmd = [str(self.executable)]
        if self.ros_args:
            cmd += ["--ros-args", *self.ros_args]
        cmd.append("--ros-args")
        if self.name is not None:
            cmd += ["-r", f"__node:={self.name}"]
        if self.namespace is not None:
            cmd += ["-r", f"__ns:={self.namespace}"]
        for param in self.params:
            if isinstance(param, Path):
                cmd += ["--params-file", str(param)]
                continue
            handle = tempfile.NamedTemporaryFile(
                "w", prefix="launch_params_", dir=out_dir, delete=False, encoding="utf-8"
            )
            with handle:
                handle.write(self.params_yaml(*param))
            cmd += ["--params-file", handle.name]
        for src, dst in self.remaps:
            cmd += ["-r", f"{src}:={dst}"]
        return cmd

    def describe(self) -> list[str]:
        """Lines that show this node: where, what, its parameters and remappings."""
        lines = [f"{self.where}: {self.package or '-'}/{self.exec_name} -> {self.executable}"]
        lines.append(f"  name {self.name or '(its own)'}, namespace {self.namespace or '/'}")
        for param in self.params:
            if isinstance(param, Path):
                lines.append(f"  --params-file {param}")
            else:
                lines.append(f"  param {param[0]} = {param[1]!r}  ({self.params_key()})")
        lines += [f"  remap {src} -> {dst}" for src, dst in self.remaps]
        return lines
