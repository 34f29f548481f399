"""A node's parameter schema, generated from the settings of its configuration dataclasses.

A :class:`NodeSchema` lists the dataclasses a node's parameters fill (the core's
configuration, then the node-only options); each field declared with
:func:`ppf_tma.core.settings.setting` becomes one :class:`ParamSpec`.  The schema turns
parameter values (from a params file, ``--ros-args`` or a run-time set) into those dataclasses,
and the ROS glue, the shipped YAML files and docs/ros.md's tables are generated from its specs:
each parameter's default, range, choices and description have this one source.
"""

from __future__ import annotations

import array
import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from ppf_tma.core.settings import Setting, SettingValue, settings_of

ParamValue = bool | int | float | str | list[str] | list[float]
"""A ROS parameter value (a string or double array is a list)."""


class ConfigError(ValueError):
    """Invalid parameters: the message names the parameter, the value and the reason."""


@dataclass(frozen=True, kw_only=True)
class ParamSpec(Setting):
    """One ROS parameter: a field's :class:`~ppf_tma.core.settings.Setting` (its
    description, range, choices, ``read_only`` and the element type of an array, whose
    bounds then hold for every element) with its name, its default as a ROS value and
    whether it is the node's own.

    :param name: parameter name (equal to the config field it fills).
    :param default: default value; its type is the parameter's type.
    :param node_only: shapes the node only (not part of the core's configuration).
    """

    name: str
    default: ParamValue
    node_only: bool = False

    @property
    def is_double_array(self) -> bool:
        """Whether the parameter is a ``double[]`` (its default may be empty)."""
        return isinstance(self.default, list) and self.items is float

    @property
    def type_name(self) -> str:
        """The ROS parameter type: ``bool``, ``integer``, ``double``, ``string``,
        ``string[]``, ``double[]``."""
        if isinstance(self.default, bool):
            return "bool"
        if isinstance(self.default, int):
            return "integer"
        if isinstance(self.default, float):
            return "double"
        if isinstance(self.default, str):
            return "string"
        return "double[]" if self.is_double_array else "string[]"

    @property
    def full_description(self) -> str:
        """The description with the choices appended (ROS descriptors have no choices field)."""
        if not self.choices:
            return self.description
        return f"{self.description} One of: {' | '.join(self.choices)}."

    def check(self, value: Any) -> ParamValue:
        """Check a value's type and range as the node's descriptor does; return it.

        :param value: the given value (an int is accepted for a double).
        :raises ConfigError: naming the parameter and the value.
        """
        kind = type(self.default)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if kind is list and isinstance(value, tuple):
            value = list(value)
        if self.is_double_array:
            return self._check_doubles(value)
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise ConfigError(
                f"parameter {self.name}: expected {kind.__name__}, got "
                f"{type(value).__name__} {value!r}"
            )
        if isinstance(value, int | float) and not isinstance(value, bool):
            low = -math.inf if self.low is None else self.low
            high = math.inf if self.high is None else self.high
            if not (math.isfinite(value) and low <= value <= high):
                raise ConfigError(
                    f"parameter {self.name}: {value!r} is outside [{low:g}, {high:g}]"
                )
        return value

    def _check_doubles(self, value: Any) -> list[float]:
        numbers = isinstance(value, list) and all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value
        )
        if not numbers:
            raise ConfigError(
                f"parameter {self.name}: expected a list of doubles, got "
                f"{type(value).__name__} {value!r}"
            )
        low = -math.inf if self.low is None else self.low
        high = math.inf if self.high is None else self.high
        for i, v in enumerate(value):
            if not (math.isfinite(v) and low <= v <= high):
                raise ConfigError(
                    f"parameter {self.name}[{i}]: {v!r} is outside [{low:g}, {high:g}]"
                )
        return [float(v) for v in value]


def _ros_value(value: SettingValue) -> ParamValue:
    return _fresh(value) if isinstance(value, tuple) else value


def _fresh(value: ParamValue | tuple[str, ...] | tuple[float, ...]) -> ParamValue:
    """A fresh copy of an array value (a list of the same element type), else the value."""
    if isinstance(value, list | tuple):
        if all(isinstance(v, str) for v in value):
            return [str(v) for v in value]
        return [float(v) for v in value]
    return value


def specs_of(cls: type, node_only: bool) -> tuple[ParamSpec, ...]:
    """The parameters of a settings dataclass.

    :param cls: a dataclass declared with :func:`ppf_tma.core.settings.setting`.
    :param node_only: whether its fields shape the node only.
    """
    return tuple(
        ParamSpec(
            name=name,
            default=_ros_value(default),
            node_only=node_only,
            **{f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)},
        )
        for name, default, spec in settings_of(cls)
    )


@dataclass(frozen=True)
class NodeSchema:
    """The parameters of one node: its core configuration and its node-only options.

    :param node: the node's default name (the params file section).
    :param core: the core configuration dataclass.
    :param node_options: the node-only dataclass.
    :param title: one line for generated files.
    """

    node: str
    core: type
    node_options: type
    title: str

    @cached_property
    def specs(self) -> tuple[ParamSpec, ...]:
        """Every parameter, the core's first."""
        return specs_of(self.core, False) + specs_of(self.node_options, True)

    @cached_property
    def names(self) -> tuple[str, ...]:
        """Every parameter name, in order."""
        return tuple(s.name for s in self.specs)

    def spec(self, name: str) -> ParamSpec:
        """The spec of one parameter.

        :param name: its name.
        :raises KeyError: for an unknown name.
        """
        return next(s for s in self.specs if s.name == name)

    def defaults(self) -> dict[str, ParamValue]:
        """Default values by name (fresh lists)."""
        return {s.name: _fresh(s.default) for s in self.specs}

    def complete(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """*values* checked against the specs and completed with the defaults.

        :param values: parameter name -> value (a subset).
        :raises ConfigError: for an unknown name, a wrong type or a value out of range.
        """
        unknown = sorted(set(values) - set(self.names))
        if unknown:
            raise ConfigError(f"unknown parameter(s): {', '.join(unknown)}")
        merged: dict[str, Any] = self.defaults()
        for name, value in values.items():
            merged[name] = self.spec(name).check(value)
        return merged

    def build(self, values: Mapping[str, Any]) -> tuple[Any, Any]:
        """The core configuration and the node options from parameter values.

        :param values: parameter name -> value (missing ones: defaults).
        :returns: ``(core_config, node_options)``.
        :raises ConfigError: naming the parameter, its value and the reason.
        """
        merged = self.complete(values)
        return self._make(self.core, merged, False), self._make(self.node_options, merged, True)

    def _make(self, cls: type, merged: Mapping[str, Any], node_only: bool) -> Any:
        names = [s.name for s in self.specs if s.node_only == node_only]
        try:
            return cls(**{n: merged[n] for n in names})
        except ValueError as exc:
            raise ConfigError(f"invalid {self.node} parameter: {exc}") from None

    def values_of(self, *configs: Any) -> dict[str, ParamValue]:
        """Parameter values of built configurations (the inverse of :meth:`build`).

        :param configs: the core configuration and/or the node options.
        """
        out: dict[str, ParamValue] = {}
        for cfg in configs:
            for name, _, _ in settings_of(type(cfg)):
                out[name] = _ros_value(getattr(cfg, name))
        return out


def changed_values(
    current: Mapping[str, Any], changes: Sequence[tuple[str, Any]], schema: NodeSchema
) -> dict[str, Any]:
    """The schema's parameter values after a run-time set of *changes*.

    Changes of parameters outside the schema (``use_sim_time`` and the other parameters every
    rclpy node has) are left to rclpy.

    :param current: the schema's current values.
    :param changes: ``(name, value)`` pairs of the set request.
    :param schema: the node's schema.
    """
    values = dict(current)
    for name, value in changes:
        if name in schema.names:
            values[name] = list(value) if isinstance(value, tuple | list | array.array) else value
    return values
