"""Run a ROS 2 launch XML file's description: arguments, scopes, namespaces, includes, nodes.

``ppf-tma launch`` runs the subset of the launch XML that ppf_tma's files use, with the
semantics of ros2/launch and ros2/launch_ros (the class named on each line is the one whose
``execute`` this follows)::

    <launch>                          the root (LaunchDescription)
    <arg name= default= description=> DeclareLaunchArgument: a launch configuration, set from
                                      the command line (name:=value) or its default; none and
                                      no default is an error
    <let name= value=>                SetLaunchConfiguration
    <group scoped=>                   GroupAction: scoped (the default) restores every launch
                                      configuration, ros_namespace included, at its end
    <push-ros-namespace namespace=>   PushROSNamespace (also push_ros_namespace): the
                                      configuration ros_namespace, relative ones nest
    <include file=> <arg name= value=> IncludeLaunchDescription: sets the args as launch
                                      configurations of the current scope (not scoped: wrap it
                                      in a group) and runs the file; a required argument of the
                                      file that is not given is an error
    <node pkg= exec= name= namespace= output= ros_args= respawn= respawn_delay=
          respawn_max_retries=> <param name= value=/> <param from=/> <remap from= to=/>
                                      launch_ros Node (see :mod:`ppf_tma.launch.node_action`;
                                      respawn: ExecuteProcess, run by
                                      :class:`ppf_tma.launch.session.LaunchSession`)

and the substitutions of :mod:`ppf_tma.launch.substitutions`.  Anything else (an element, an
attribute, a substitution) is an error naming it and its line, before any process starts:
the whole description is evaluated first (there are no events, conditions or timers in the
subset), so a plan is a plain list of nodes.  Two things are stricter than ros2 launch: a
``<param from=>`` file that does not exist is an error (ros2 launch warns and skips it), and
so is a command-line argument that no ``<arg>`` declares (ros2 launch ignores it).
"""

from __future__ import annotations

import math
import os
import shlex
import shutil
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ppf_tma.launch.ament import PackageNotFound, package_executable
from ppf_tma.launch.node_action import (
    OUTPUTS,
    NodeLaunch,
    ParamValue,
    check_node_name,
    make_absolute,
    namespace_problem,
    prefix_namespace,
    typed_value,
)
from ppf_tma.launch.substitutions import SubstitutionError, substitute
from ppf_tma.launch.xml_tree import Element, LaunchFileError, load_xml

ROS_NAMESPACE = "ros_namespace"
"""The launch configuration that holds the pushed namespace (as in launch_ros)."""
DEFAULT_OUTPUT = "log"
"""A node's ``output`` when the file gives none (launch's ``ExecuteLocal`` default)."""
MAX_INCLUDE_DEPTH = 20


@dataclass(frozen=True)
class ArgDecl:
    """A declared launch argument.

    :param name: its name.
    :param default: its default as written (substitutions unperformed), None: required.
    :param description: its description.
    :param where: ``FILE:LINE``.
    """

    name: str
    default: str | None
    description: str
    where: str


@dataclass
class LaunchPlan:
    """What a launch file starts, and what it declares.

    :param path: the file.
    :param nodes: the nodes, in the order ros2 launch would start them.
    :param args: the arguments declared by the file and its includes, as they ran.
    :param configurations: the launch configurations at the end of the file's top scope.
    :param warnings: things ros2 launch would warn about (a node name used twice).
    """

    path: Path
    nodes: list[NodeLaunch] = field(default_factory=list)
    args: list[ArgDecl] = field(default_factory=list)
    configurations: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


class _Context:
    """Launch configurations (a stack of scopes), the environment, what was found so far."""

    def __init__(self, path: Path, environment: Mapping[str, str]) -> None:
        self.configurations: dict[str, str] = {}
        self._stack: list[dict[str, str]] = []
        self.environment = environment
        self.plan = LaunchPlan(path)
        self.files: list[Path] = []

    def push(self) -> None:
        self._stack.append(dict(self.configurations))

    def pop(self) -> None:
        self.configurations = self._stack.pop()

    def sub(self, element: Element, attr: str) -> str:
        """An attribute's value with its substitutions performed."""
        try:
            return substitute(element.attrs[attr], self)
        except SubstitutionError as exc:
            raise element.error(f"{attr}: {exc}") from None

    def optional(self, element: Element, attr: str) -> str | None:
        return self.sub(element, attr) if attr in element.attrs else None

    @property
    def ament_prefix_path(self) -> str:
        return self.environment.get("AMENT_PREFIX_PATH", "")


def describe(
    path: str | Path, arguments: Mapping[str, str], environment: Mapping[str, str]
) -> LaunchPlan:
    """Evaluate a launch file: its nodes with their command-line pieces, its arguments.

    :param path: the launch XML file.
    :param arguments: command-line launch arguments (``name:=value``), name -> value.
    :param environment: the environment the nodes will get (``$(env)``; its
        ``AMENT_PREFIX_PATH`` is the index of ``$(find-pkg-share)`` and ``pkg``).
    :raises LaunchFileError: naming the file, line, element and cause of the first problem.
    """
    file = Path(os.path.abspath(path))
    ctx = _Context(file, environment)
    ctx.configurations.update(arguments)
    _run_file(file, ctx)
    declared = {a.name for a in ctx.plan.args}
    undeclared = [name for name in arguments if name not in declared]
    if undeclared:
        raise LaunchFileError(
            f"{file}: launch argument(s) {', '.join(undeclared)} not declared by the file "
            f"(it declares: {', '.join(sorted(declared)) or 'none'})"
        )
    ctx.plan.configurations = dict(ctx.configurations)
    return ctx.plan


def declared_args(path: str | Path, environment: Mapping[str, str]) -> list[ArgDecl]:
    """The arguments a launch file declares (itself and the files it includes).

    The file runs with every required argument set to an empty placeholder, so that the
    includes (whose paths may use arguments) are found.

    :param path: the launch XML file.
    :param environment: as for :func:`describe`.
    """
    root = load_xml(Path(path))
    required = {
        el.attrs["name"]: "" for el in _walk(root) if el.tag == "arg" and "default" not in el.attrs
    }
    return describe(path, required, environment).args


def _walk(element: Element) -> list[Element]:
    out = [element]
    for child in element.children:
        if child.tag != "include":
            out += _walk(child)
    return out


def _run_file(path: Path, ctx: _Context) -> None:
    if path.resolve() in [p.resolve() for p in ctx.files]:
        chain = " -> ".join(str(p) for p in [*ctx.files, path])
        raise LaunchFileError(f"launch file includes itself: {chain}")
    if len(ctx.files) >= MAX_INCLUDE_DEPTH:
        raise LaunchFileError(f"{path}: includes nested deeper than {MAX_INCLUDE_DEPTH}")
    root = load_xml(path)
    if root.tag != "launch":
        raise root.error("the root element of a launch file must be <launch>")
    root.check(frozenset())
    ctx.files.append(path)
    try:
        _run_actions(root, ctx)
    finally:
        ctx.files.pop()


def _run_actions(parent: Element, ctx: _Context) -> None:
    parent.check_children(frozenset(ACTIONS))
    for element in parent.children:
        ACTIONS[element.tag](element, ctx)


def _arg(el: Element, ctx: _Context) -> None:
    el.check(frozenset({"name", "default", "description"}), frozenset({"name"}))
    el.check_children(frozenset())
    name = el.attrs["name"]
    default = el.attrs.get("default")
    description = el.attrs.get("description", "")
    ctx.plan.args.append(ArgDecl(name, default, description, el.where))
    if name in ctx.configurations:
        return
    if default is None:
        raise el.error(
            f"required launch argument '{name}' (description: '{description}') was not "
            f"provided: give it as {name}:=VALUE"
        )
    ctx.configurations[name] = ctx.sub(el, "default")


def _let(el: Element, ctx: _Context) -> None:
    el.check(frozenset({"name", "value"}), frozenset({"name", "value"}))
    el.check_children(frozenset())
    ctx.configurations[ctx.sub(el, "name")] = ctx.sub(el, "value")


def _group(el: Element, ctx: _Context) -> None:
    el.check(frozenset({"scoped"}))
    scoped = _bool(el, "scoped", True)
    if scoped:
        ctx.push()
    _run_actions(el, ctx)
    if scoped:
        ctx.pop()


def _bool(el: Element, attr: str, default: bool) -> bool:
    text = el.attrs.get(attr)
    if text is None:
        return default
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    raise el.error(f"{attr} must be true or false, not {text!r}")


def _push_ros_namespace(el: Element, ctx: _Context) -> None:
    el.check(frozenset({"namespace"}), frozenset({"namespace"}))
    el.check_children(frozenset())
    pushed = ctx.sub(el, "namespace")
    previous = ctx.configurations.get(ROS_NAMESPACE)
    namespace = make_absolute(prefix_namespace(previous, pushed)) or "/"
    problem = namespace_problem(namespace)
    if problem:
        raise el.error(
            f"the resulting namespace {namespace!r} is invalid ({problem}): previous "
            f"{previous!r}, pushed {pushed!r}"
        )
    ctx.configurations[ROS_NAMESPACE] = namespace


def _include(el: Element, ctx: _Context) -> None:
    el.check(frozenset({"file"}), frozenset({"file"}))
    el.check_children(frozenset({"arg"}))
    path = Path(os.path.abspath(ctx.sub(el, "file")))
    if not path.name.endswith(".xml"):
        raise el.error(f"{path}: ppf-tma launch includes XML launch files only")
    given: list[tuple[str, Element]] = []
    for arg in el.children:
        arg.check(frozenset({"name", "value"}), frozenset({"name", "value"}))
        arg.check_children(frozenset())
        given.append((ctx.sub(arg, "name"), arg))
    if not path.is_file():
        raise el.error(f"included launch file {path} does not exist")
    names = [n for n, _ in given]
    for decl in _walk(load_xml(path)):
        if decl.tag == "arg" and "default" not in decl.attrs and decl.attrs.get("name"):
            if decl.attrs["name"] not in names:
                raise el.error(
                    f"included launch file {path} misses required argument "
                    f"'{decl.attrs['name']}' (description: "
                    f"'{decl.attrs.get('description', '')}'), given: [{', '.join(names)}]"
                )
    for name, arg in given:
        ctx.configurations[name] = ctx.sub(arg, "value")
    _run_file(path, ctx)


NODE_ATTRIBUTES = frozenset(
    {
        "pkg",
        "exec",
        "name",
        "namespace",
        "output",
        "ros_args",
        "respawn",
        "respawn_delay",
        "respawn_max_retries",
    }
)
"""The ``<node>`` attributes ``ppf-tma launch`` runs."""


def _node(el: Element, ctx: _Context) -> None:
    el.check(NODE_ATTRIBUTES, frozenset({"exec"}))
    el.check_children(frozenset({"param", "remap"}))
    package = ctx.optional(el, "pkg")
    exec_name = ctx.sub(el, "exec")
    try:
        executable = _executable(package, exec_name, ctx)
    except PackageNotFound as exc:
        raise el.error(str(exc)) from None
    name = ctx.optional(el, "name")
    if name is not None and (problem := check_node_name(name)):
        raise el.error(f"name {name!r}: {problem}")
    own = ctx.optional(el, "namespace")
    base = ctx.configurations.get(ROS_NAMESPACE)
    namespace = make_absolute(prefix_namespace(base, own))
    if namespace is not None and (problem := namespace_problem(namespace)):
        raise el.error(f"namespace {namespace!r} is invalid ({problem})")
    output = ctx.optional(el, "output") or DEFAULT_OUTPUT
    if output not in OUTPUTS:
        raise el.error(f"output {output!r}: ppf-tma launch knows {', '.join(OUTPUTS)}")
    params: list[Path | tuple[str, ParamValue]] = []
    remaps: list[tuple[str, str]] = []
    for child in el.children:
        if child.tag == "remap":
            child.check(frozenset({"from", "to"}), frozenset({"from", "to"}))
            child.check_children(frozenset())
            remaps.append((ctx.sub(child, "from"), ctx.sub(child, "to")))
        else:
            params.append(_param(child, ctx))
    node = NodeLaunch(
        executable,
        exec_name,
        package,
        name,
        namespace,
        tuple(params),
        tuple(remaps),
        output,
        el.where,
        ros_args=_ros_args(el, ctx),
        respawn=_sub_bool(el, ctx, "respawn", False),
        respawn_delay=_sub_number(el, ctx, "respawn_delay", 0.0, float),
        respawn_max_retries=int(_sub_number(el, ctx, "respawn_max_retries", -1, int)),
    )
    full = node.full_name
    if full is not None and any(n.full_name == full for n in ctx.plan.nodes):
        ctx.plan.warnings.append(f"{el.where}: there are now at least 2 nodes named {full}")
    ctx.plan.nodes.append(node)


def _ros_args(el: Element, ctx: _Context) -> tuple[str, ...]:
    """The ``ros_args`` attribute split like a shell line (``ExecuteProcess._parse_cmdline``)."""
    text = ctx.optional(el, "ros_args")
    if text is None:
        return ()
    try:
        return tuple(shlex.split(text))
    except ValueError as exc:
        raise el.error(f"ros_args {text!r}: {exc}") from None


def _sub_bool(el: Element, ctx: _Context, attr: str, default: bool) -> bool:
    """A boolean attribute that may hold substitutions (``respawn="$(var respawn)"``)."""
    text = ctx.optional(el, attr)
    if text is None:
        return default
    if text.strip().lower() in ("true", "false"):
        return text.strip().lower() == "true"
    raise el.error(f"{attr} must be true or false, not {text!r}")


def _sub_number(
    el: Element, ctx: _Context, attr: str, default: float, kind: type[float] | type[int]
) -> float:
    """A number attribute that may hold substitutions; a delay may not be negative."""
    text = ctx.optional(el, attr)
    if text is None:
        return default
    try:
        value = kind(text.strip())
    except ValueError:
        raise el.error(
            f"{attr} must be {'a number' if kind is float else 'an integer'}, not {text!r}"
        ) from None
    if kind is float and not (math.isfinite(value) and value >= 0.0):
        raise el.error(f"{attr} must be a finite number >= 0, not {text!r}")
    return value


def _param(el: Element, ctx: _Context) -> Path | tuple[str, ParamValue]:
    el.check(frozenset({"name", "value", "from"}))
    el.check_children(frozenset())
    if "from" in el.attrs:
        if "name" in el.attrs or "value" in el.attrs:
            raise el.error("'from' and 'name'/'value' are mutually exclusive")
        path = Path(os.path.abspath(ctx.sub(el, "from")))
        if not path.is_file():
            raise el.error(f"params file {path} does not exist")
        return path
    if "name" not in el.attrs:
        raise el.error("a <param> needs 'name' and 'value', or 'from'")
    if "value" not in el.attrs:
        raise el.error("a <param name=...> needs a 'value' (nested <param>s are not supported)")
    name = ctx.sub(el, "name")
    text = ctx.sub(el, "value")
    try:
        return name, typed_value(text, name, literal="$(" not in el.attrs["value"])
    except ValueError as exc:
        raise el.error(str(exc)) from None


def _executable(package: str | None, exec_name: str, ctx: _Context) -> Path:
    if package is not None:
        return package_executable(package, exec_name, ctx.ament_prefix_path)
    found = shutil.which(exec_name, path=ctx.environment.get("PATH"))
    if found is None:
        raise PackageNotFound(f"executable '{exec_name}' not found on PATH")
    return Path(found)


ACTIONS: dict[str, Callable[[Element, _Context], None]] = {
    "arg": _arg,
    "let": _let,
    "group": _group,
    "push-ros-namespace": _push_ros_namespace,
    "push_ros_namespace": _push_ros_namespace,
    "include": _include,
    "node": _node,
}
"""The elements ``ppf-tma launch`` runs, by tag."""
