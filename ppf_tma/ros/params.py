"""The rclpy side of the parameter schema: declare, describe, validate, apply.

:func:`declare` declares every parameter of a :class:`~ppf_tma.interface.params.NodeSchema`
with a ``ParameterDescriptor`` generated from it (description with the choices, integer or
floating-point range, read-only).  :func:`watch` installs the run-time pattern of the ROS 2
demos: the on-set callback only *validates* a change (the whole configuration is rebuilt with
the schema and rejected with the reason), the post-set callback *applies* it.  Parameters that
every rclpy node has (``use_sim_time``, ...) are not part of a schema and are left to rclpy.

**Integers for doubles.**  rclpy types a parameter by its default and refuses a value of
another type: ``time_scale:=100`` (a launch argument, ``-p``, a params file's ``nu: 5``) stops
the node at start-up (``Trying to set parameter 'time_scale' to '100' of type 'INTEGER',
expecting type 'DOUBLE'``) and ``ros2 param set /sim time_scale 100`` is refused, in Jazzy and
Kilted alike.  The schema knows the type, so an integer given for a double (and a list of
integers for a ``double[]``) is taken as that double: at start-up :func:`declare` reads the
given value and declares the parameter with it as a double, keeping the static type and the
range of its descriptor; at run time a pre-set callback (rclpy's hook that may change the
parameters before they are checked) turns it into a double before rclpy checks the type.  Any
other wrong type is refused as before, with the parameter, the value and the expected type.
"""

from __future__ import annotations

import array
from collections.abc import Callable
from functools import partial
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from ppf_tma.interface.params import ConfigError, NodeSchema, ParamSpec
from ppf_tma.interface.params.schema import changed_values


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ``ParameterDescriptor`` of one parameter.

    :param spec: the parameter.
    """
    desc = ParameterDescriptor(description=spec.full_description, read_only=spec.read_only)
    if spec.choices:
        desc.additional_constraints = "one of: " + ", ".join(spec.choices)
    if spec.low is None or spec.high is None or isinstance(spec.default, bool):
        return desc
    if isinstance(spec.default, int):
        desc.integer_range = [
            IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)
        ]
    elif isinstance(spec.default, float):
        desc.floating_point_range = [
            FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)
        ]
    return desc


def declare(node: Node, schema: NodeSchema) -> dict[str, Any]:
    """Declare the schema's parameters on *node* (values from ``--ros-args``, files, defaults).

    :param node: the node.
    :param schema: its parameters.
    :returns: their values, by name.
    :raises ConfigError: when a given value has the wrong type or is out of range.
    """
    values: dict[str, Any] = {}
    for spec in schema.specs:
        try:
            param = _declare_one(node, spec)
        except InvalidParameterValueException as exc:
            raise ConfigError(f"parameter {spec.name}: {exc}") from None
        if param.value is None and spec.default == []:  # declared by type, not given
            # (a read-only one refuses the set and stays unset: _plain reads it as [])
            node.set_parameters([Parameter(spec.name, _array_type(spec), [])])
        values[spec.name] = _plain(param.value, spec)
    node.add_pre_set_parameters_callback(partial(_integers_as_doubles, schema))
    return values


def _declare_one(node: Node, spec: ParamSpec) -> Parameter:
    """Declare one parameter; an integer given for a double is declared as that double.

    :raises ConfigError: when the given value has another wrong type.
    """
    try:
        return node.declare_parameter(spec.name, _declared_default(spec), descriptor(spec))
    except InvalidParameterTypeException as exc:
        refused = ConfigError(f"parameter {spec.name}: wrong type ({exc}); {_expected(spec)}")
        as_double = _as_double(spec, _given_value(node, spec))
        if as_double is None:
            raise refused from None
        return node.declare_parameter(spec.name, as_double, descriptor(spec), ignore_override=True)


def _given_value(node: Node, spec: ParamSpec) -> Any:
    """The value ``--ros-args`` or a params file gave *spec*, in the type it was given: the
    parameter declared with dynamic typing (which takes any type), read, and undeclared."""
    loose = ParameterDescriptor(dynamic_typing=True)
    value = node.declare_parameter(spec.name, _plain(None, spec), loose).value
    node.undeclare_parameter(spec.name)
    return value


def _as_double(spec: ParamSpec, value: Any) -> float | list[float] | None:
    """*value* as the double (or ``double[]``) *spec* wants when it is an integer (a list of
    integers), else None: only integers become doubles, nothing else changes type."""

    def is_int(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    if isinstance(spec.default, float) and is_int(value):
        return float(value)
    if spec.is_double_array and isinstance(value, list | tuple | array.array) and value:
        if all(is_int(v) for v in value):
            return [float(v) for v in value]
    return None


_DOUBLE_TYPES = {
    Parameter.Type.INTEGER: Parameter.Type.DOUBLE,
    Parameter.Type.INTEGER_ARRAY: Parameter.Type.DOUBLE_ARRAY,
}


def _integers_as_doubles(schema: NodeSchema, params: list[Parameter]) -> list[Parameter]:
    """The pre-set callback: each integer (integer array) set for a double (``double[]``)
    parameter of *schema* becomes that double, before rclpy checks the type; the rest as is."""
    out = []
    for param in params:
        spec = schema.spec(param.name) if param.name in schema.names else None
        as_double = None
        if spec is not None and param.type_ in _DOUBLE_TYPES:
            as_double = _as_double(spec, _plain(param.value, spec))
        out.append(
            param
            if as_double is None
            else Parameter(param.name, _DOUBLE_TYPES[param.type_], as_double)
        )
    return out


def _array_type(spec: ParamSpec) -> Parameter.Type:
    return Parameter.Type.DOUBLE_ARRAY if spec.is_double_array else Parameter.Type.STRING_ARRAY


def _declared_default(spec: ParamSpec) -> Any:
    """What a parameter is declared with: its default, but an empty list by its type, a
    string or a double array (rclpy would type an empty list as a byte array, refusing the
    list a params file or ``ros2 param set`` gives); :func:`declare` then sets it to the
    empty list."""
    return _array_type(spec) if spec.default == [] else spec.default


def _expected(spec: ParamSpec) -> str:
    if spec.is_double_array:
        return "expected a list of doubles (write 600.0, not 600)"
    return f"expected {type(spec.default).__name__} like {spec.default!r}"


def _plain(value: Any, spec: ParamSpec) -> Any:
    if value is None:  # declared by type and never given a value (rcl leaves [] unset)
        return list(spec.default) if isinstance(spec.default, list) else spec.default
    return list(value) if isinstance(value, tuple | list | array.array) else value


def current_values(node: Node, schema: NodeSchema) -> dict[str, Any]:
    """The node's current values of the schema's parameters.

    :param node: the node.
    :param schema: its parameters.
    """
    out: dict[str, Any] = {}
    for spec in schema.specs:
        try:
            value = node.get_parameter(spec.name).value
        except ParameterUninitializedException:
            value = None
        out[spec.name] = _plain(value, spec)
    return out


def watch(
    node: Node,
    schema: NodeSchema,
    build: Callable[[dict[str, Any]], Any],
    apply: Callable[[Any], None],
    on_refused: Callable[[str], None] | None = None,
) -> None:
    """Validate run-time changes in the on-set callback, apply them in the post-set callback.

    :param node: the node.
    :param schema: its parameters.
    :param build: values -> configuration (raises ``ValueError`` with the reason).
    :param apply: called with the new configuration after an accepted change of the schema's
        parameters.
    :param on_refused: called with the reason of a refused change (e.g. to log it).
    """

    def on_set(params: list[Parameter]) -> SetParametersResult:
        values = changed_values(
            current_values(node, schema), [(p.name, p.value) for p in params], schema
        )
        try:
            build(values)
        except ValueError as exc:
            if on_refused is not None:
                on_refused(str(exc))
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True, reason="")

    def post_set(params: list[Parameter]) -> None:
        if any(p.name in schema.names for p in params):
            apply(build(current_values(node, schema)))

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(post_set)
