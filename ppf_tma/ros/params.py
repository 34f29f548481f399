"""Every ROS parameter of the nodes, declared in one place and read into the core configs.

:data:`TRACKER_PARAMS` and :data:`SIM_PARAMS` list each parameter with its default, its
description and its range (a ``ParameterDescriptor`` with ``FloatingPointRange`` or
``IntegerRange``).  :func:`declare` declares them on a node; :func:`tracker_config` and
:func:`sim_config` turn the values into :class:`~ppf_tma.core.tracking.TrackerConfig` and
:class:`~ppf_tma.core.simulation.SimConfig`, whose checks give the reason of any invalid
value; :func:`reject_invalid_changes` installs the run-time check.

The specs and readers are plain Python (the bag tools read YAML params files with
:func:`load_params_file`); rclpy is imported only inside the functions that need a node.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ppf_tma.core.simulation import NOISES, REFERENCES, SimConfig
from ppf_tma.core.tracking import FILTER_NAMES, MAX_SEED, TrackerConfig

ParamValue = bool | int | float | str | list[str]


class ConfigError(ValueError):
    """Invalid parameters: the message names the parameter, the value and the reason."""


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter.

    :param name: parameter name (equal to the config field it fills).
    :param default: default value; its type is the parameter's type.
    :param description: what it is, with units and choices.
    :param low: lower bound of a numeric parameter (None: unbounded).
    :param high: upper bound of a numeric parameter.
    :param read_only: cannot change after start-up.
    """

    name: str
    default: ParamValue
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False


def _choices(values: Sequence[str]) -> str:
    return " | ".join(values)


TRACKER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("filter", "ppf", f"Filter of every contact: {_choices(FILTER_NAMES)}."),
    ParamSpec("particles", 5000, "Particles per contact.", 1, 10_000_000),
    ParamSpec(
        "bearing_sigma_deg",
        1.0,
        "Bearing 1-sigma of the likelihood and the prior, degrees, used when a message's "
        "sigma is 0.",
        1e-6,
        90.0,
    ),
    ParamSpec("process_noise", 5e-5, "Filter process noise q, m^2/s^3.", 1e-12, 1e6),
    ParamSpec("prior_range_m", 10_000.0, "Prior range from the first bearing, m.", 1.0, 1e8),
    ParamSpec("prior_range_sigma_m", 3_500.0, "Prior range standard deviation, m.", 1e-3, 1e8),
    ParamSpec(
        "prior_velocity_sigma",
        2.0,
        "Prior velocity standard deviation per axis, m/s (mean = -ownship velocity).",
        1e-6,
        1e4,
    ),
    ParamSpec(
        "transition_weighting",
        False,
        "PPF: weight particles by the transition possibility (Algorithm 1 line 6 literally).",
    ),
    ParamSpec("init_sampling", "gaussian", "PPF prior sampling: gaussian | max_entropy."),
    ParamSpec(
        "prediction_sampling", "gaussian", "PPF process-noise sampling: gaussian | max_entropy."
    ),
    ParamSpec("estimate", "mean", "PPF point estimate: mean | map."),
    ParamSpec("world_frame", "map", "Frame of the published estimates (ENU, REP 103)."),
    ParamSpec(
        "max_odom_age",
        2.0,
        "Largest distance, s, between a bearing's stamp and the nearest ownship odometry.",
        0.0,
        3600.0,
    ),
    ParamSpec(
        "odom_wait_s",
        0.5,
        "Wall seconds a bearing newer than the newest odometry waits for it (0: no wait).",
        0.0,
        3600.0,
    ),
    ParamSpec(
        "max_held_bearings", 1000, "Most bearings waiting for odometry at once.", 1, 1_000_000
    ),
    ParamSpec("odom_buffer_s", 120.0, "Odometry history kept, s.", 1e-3, 86_400.0),
    ParamSpec(
        "contact_timeout",
        300.0,
        "A contact without a bearing for this long (stamp time, s) is dropped.",
        1e-3,
        1e7,
    ),
    ParamSpec("max_contacts", 64, "Most contacts tracked at once.", 1, 100_000),
    ParamSpec(
        "max_published_particles",
        500,
        "Most particles on track/particles (0: do not publish particles).",
        0,
        1_000_000,
    ),
    ParamSpec(
        "seed",
        0,
        "Tracker seed; a contact's seed derives from it and the contact id.",
        0,
        MAX_SEED,
    ),
    ParamSpec("odom_queue_depth", 50, "Queue depth of ownship/odom.", 1, 100_000, read_only=True),
    ParamSpec("bearing_queue_depth", 100, "Queue depth of bearing.", 1, 100_000, read_only=True),
    ParamSpec(
        "publish_queue_depth",
        50,
        "Queue depth of the track/* publications.",
        1,
        100_000,
        read_only=True,
    ),
)

SIM_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("preset", "paper", "Scenario preset (ownship, scan times, target).", read_only=True),
    ParamSpec(
        "contacts",
        ["target"],
        "Contacts, 'id' or 'id:preset'; contact i's target is rotated by i*contact_spread_deg.",
        read_only=True,
    ),
    ParamSpec("noise", "gaussian", f"Bearing noise: {_choices(NOISES)}.", read_only=True),
    ParamSpec("nu", 3.0, "Student-t degrees of freedom.", 1e-3, 1e6, read_only=True),
    ParamSpec(
        "sigma_deg",
        0.0,
        "Bearing noise sigma (scale for Student-t), degrees; 0: the preset's.",
        0.0,
        179.0,
        read_only=True,
    ),
    ParamSpec("seed", 0, "Seed of every random number.", 0, 2**31 - 1, read_only=True),
    ParamSpec(
        "odom_rate_hz",
        1.0,
        "Ownship odometry rate (scenario time), Hz.",
        1e-3,
        1000.0,
        read_only=True,
    ),
    ParamSpec("publish_clock", False, "Publish /clock (scenario stamps).", read_only=True),
    ParamSpec("world_frame", "map", "Frame of odometry and truth poses (ENU).", read_only=True),
    ParamSpec("ownship_frame", "base_link", "Child frame of ownship/odom.", read_only=True),
    ParamSpec(
        "bearing_reference",
        "true_north",
        f"Reference of the published bearings: {_choices(REFERENCES)}.",
        read_only=True,
    ),
    ParamSpec(
        "contact_spread_deg",
        40.0,
        "Rotation between consecutive contacts' targets, degrees.",
        -360.0,
        360.0,
        read_only=True,
    ),
    ParamSpec(
        "start_time_s",
        0.0,
        "Stamp of scenario time 0, s; 0: the wall clock at start-up (whole seconds).",
        0.0,
        1e11,
        read_only=True,
    ),
    ParamSpec(
        "loop_gap_s",
        600.0,
        "Scenario seconds between two loop cycles (more than the tracker's contact_timeout "
        "makes it drop the old tracks).",
        1e-3,
        1e7,
        read_only=True,
    ),
    ParamSpec(
        "time_scale",
        1.0,
        "Scenario seconds per wall second (changeable at run time).",
        1e-3,
        1e4,
    ),
    ParamSpec(
        "loop", False, "Restart the scenario at its end instead of exiting.", read_only=True
    ),
    ParamSpec("presets_file", "", "Preset TOML file; empty: the package's.", read_only=True),
    ParamSpec("queue_depth", 100, "Queue depth of the publications.", 1, 100_000, read_only=True),
    ParamSpec(
        "start_delay_s",
        0.5,
        "Wall seconds to wait before the first message.",
        0.0,
        3600.0,
        read_only=True,
    ),
    ParamSpec(
        "wait_for_subscribers",
        0,
        "Wait (up to wait_timeout_s) until the bearing topic has this many subscribers.",
        0,
        1000,
        read_only=True,
    ),
    ParamSpec(
        "wait_timeout_s",
        30.0,
        "Longest wait for subscribers, wall s.",
        0.0,
        3600.0,
        read_only=True,
    ),
    ParamSpec(
        "linger_s",
        1.0,
        "Wall seconds to keep running after the last message.",
        0.0,
        3600.0,
        read_only=True,
    ),
)

SIM_NODE_ONLY = (
    "queue_depth",
    "start_delay_s",
    "wait_for_subscribers",
    "wait_timeout_s",
    "linger_s",
)
"""Sim parameters that are not part of :class:`SimConfig` (they shape the live node only)."""


def spec_names(specs: Sequence[ParamSpec]) -> tuple[str, ...]:
    """The names of *specs*."""
    return tuple(s.name for s in specs)


def defaults(specs: Sequence[ParamSpec]) -> dict[str, ParamValue]:
    """Default values of *specs*, by name."""
    return {s.name: (list(s.default) if isinstance(s.default, list) else s.default) for s in specs}


def _check_ranges(specs: Sequence[ParamSpec], values: Mapping[str, Any]) -> None:
    """Check the types and ranges of *values* against *specs* (as rclpy would)."""
    for spec in specs:
        if spec.name not in values:
            continue
        value = values[spec.name]
        kind = type(spec.default)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise ConfigError(
                f"parameter {spec.name}: expected {kind.__name__}, got "
                f"{type(value).__name__} {value!r}"
            )
        if spec.low is not None and spec.high is not None and isinstance(value, int | float):
            if not (math.isfinite(value) and spec.low <= value <= spec.high):
                raise ConfigError(
                    f"parameter {spec.name}: {value!r} is outside [{spec.low:g}, {spec.high:g}]"
                )


def _complete(specs: Sequence[ParamSpec], values: Mapping[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(values) - set(spec_names(specs)))
    if unknown:
        raise ConfigError(f"unknown parameter(s): {', '.join(unknown)}")
    merged: dict[str, Any] = defaults(specs)
    merged.update(values)
    _check_ranges(specs, merged)
    for spec in specs:
        if isinstance(spec.default, float):
            merged[spec.name] = float(merged[spec.name])
    return merged


def tracker_config(values: Mapping[str, Any]) -> TrackerConfig:
    """The tracker's configuration from parameter values (missing ones: defaults).

    :param values: parameter name -> value.
    :raises ConfigError: naming the parameter, its value and the reason.
    """
    merged = _complete(TRACKER_PARAMS, values)
    try:
        return TrackerConfig(**merged)
    except ValueError as exc:
        raise ConfigError(f"invalid tracker parameter: {exc}") from None


def sim_config(values: Mapping[str, Any], now_s: float | None = None) -> SimConfig:
    """The simulator's configuration from parameter values (missing ones: defaults).

    Node-only parameters (:data:`SIM_NODE_ONLY`) are checked and ignored.  ``sigma_deg`` 0
    means the preset's; ``start_time_s`` 0 means *now_s* (default: the wall clock), floored
    to whole seconds; ``presets_file`` "" means the package's.

    :param values: parameter name -> value.
    :param now_s: the time used for ``start_time_s = 0``.
    :raises ConfigError: naming the parameter, its value and the reason.
    """
    merged = _complete(SIM_PARAMS, values)
    for name in SIM_NODE_ONLY:
        merged.pop(name)
    merged["contacts"] = tuple(merged["contacts"])
    merged["sigma_deg"] = merged["sigma_deg"] or None
    merged["presets_file"] = merged["presets_file"] or None
    if merged["start_time_s"] == 0.0:
        merged["start_time_s"] = float(math.floor(time.time() if now_s is None else now_s))
    try:
        return SimConfig(**merged)
    except ValueError as exc:
        raise ConfigError(f"invalid sim parameter: {exc}") from None


def load_params_file(path: str | Path, node_name: str) -> dict[str, Any]:
    """The ``ros__parameters`` of *node_name* (or ``/**``) in a ROS 2 YAML params file.

    :param path: the YAML file.
    :param node_name: the node's name (with or without a leading ``/``).
    :raises ConfigError: for an unreadable file or a missing section.
    """
    import yaml  # type: ignore[import-untyped]

    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"cannot read params file {path}: {exc}") from None
    values: dict[str, Any] = {}
    found = False
    for key in ("/**", node_name.lstrip("/"), "/" + node_name.lstrip("/")):
        section = data.get(key) if isinstance(data, dict) else None
        if isinstance(section, dict) and isinstance(section.get("ros__parameters"), dict):
            values.update(section["ros__parameters"])
            found = True
    if not found:
        raise ConfigError(f"params file {path}: no '{node_name}: ros__parameters:' section")
    return values


# -- rclpy side ------------------------------------------------------------------------------


def _descriptor(spec: ParamSpec) -> Any:
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    descriptor = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.low is not None and spec.high is not None:
        if isinstance(spec.default, bool):
            pass
        elif isinstance(spec.default, int):
            descriptor.integer_range = [
                IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)
            ]
        elif isinstance(spec.default, float):
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)
            ]
    return descriptor


def declare(node: Any, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Declare *specs* on *node* (values from ``--ros-args``, params files or defaults).

    :param node: an ``rclpy.node.Node``.
    :param specs: the parameters.
    :returns: their values, by name.
    :raises ConfigError: when a given value has the wrong type or is out of range.
    """
    from rclpy.exceptions import (
        InvalidParameterTypeException,
        InvalidParameterValueException,
    )

    values: dict[str, Any] = {}
    for spec in specs:
        try:
            param = node.declare_parameter(spec.name, spec.default, _descriptor(spec))
        except InvalidParameterValueException as exc:
            raise ConfigError(f"parameter {spec.name}: {exc}") from None
        except InvalidParameterTypeException as exc:
            raise ConfigError(
                f"parameter {spec.name}: wrong type ({exc}); expected "
                f"{type(spec.default).__name__} like {spec.default!r}"
            ) from None
        values[spec.name] = param.value
    return values


def current_values(node: Any, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """The node's current values of *specs*.

    :param node: the node.
    :param specs: the parameters.
    """
    return {s.name: node.get_parameter(s.name).value for s in specs}


def reject_invalid_changes(
    node: Any,
    specs: Sequence[ParamSpec],
    build: Callable[[Mapping[str, Any]], Any],
    apply: Callable[[Any], None],
) -> None:
    """Check every run-time change with *build*; reject it with the reason or *apply* it.

    :param node: the node.
    :param specs: its parameters.
    :param build: values -> config (raises ``ValueError`` with the reason).
    :param apply: called with the new config once the change is accepted.
    """
    from rcl_interfaces.msg import SetParametersResult

    def on_set(params: list[Any]) -> Any:
        values = current_values(node, specs)
        for p in params:
            values[p.name] = list(p.value) if isinstance(p.value, tuple | list) else p.value
        try:
            config = build(values)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        apply(config)
        return SetParametersResult(successful=True, reason="")

    node.add_on_set_parameters_callback(on_set)
