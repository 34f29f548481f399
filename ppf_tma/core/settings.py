"""Settings: dataclass fields that carry their own documentation, range and choices.

A configuration dataclass declares each field with :func:`setting`: its default, a
description (with units), an inclusive range for numbers, the choices of a string, and
whether it may change at run time.  That metadata is the one home of those facts:
:func:`check_settings` validates an instance from it, and the interface layer generates the
ROS parameter descriptors, the shipped parameter files and the tables of docs/ros.md from it.

Value types follow the default's type: ``bool``, ``int``, ``float`` (an ``int`` is accepted and
stored as ``float``), ``str`` and tuples: ``tuple[str, ...]``, or ``tuple[float, ...]`` when the
setting says ``items=float`` (its ``low``/``high`` then bound every element).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

SETTING_KEY = "ppf_tma.setting"
"""Key of the :class:`Setting` in a dataclass field's metadata."""

SettingValue = bool | int | float | str | tuple[str, ...] | tuple[float, ...]


@dataclass(frozen=True)
class Setting:
    """What a configuration field means and which values it takes.

    :param description: one sentence (or two) with the units and the meaning of special values.
    :param low: smallest value of a number (inclusive; None: unbounded below).
    :param high: largest value of a number (inclusive; None: unbounded above).
    :param choices: the allowed values of a string (empty: any string).
    :param read_only: fixed at start-up (a node refuses run-time changes).
    :param non_empty: a string (or list) that must not be empty.
    :param items: the element type of a tuple setting, ``str`` or ``float``.
    """

    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    non_empty: bool = False
    items: type = str


def setting(
    default: SettingValue | Sequence[str],
    description: str,
    *,
    low: float | None = None,
    high: float | None = None,
    choices: Sequence[str] = (),
    read_only: bool = False,
    non_empty: bool = False,
    items: type = str,
) -> Any:
    """A dataclass field with its :class:`Setting` (see the module doc).

    :param default: the default value (a list becomes a tuple).
    :param description: what it is, with units.
    :param low: inclusive lower bound of a number.
    :param high: inclusive upper bound of a number.
    :param choices: allowed values of a string.
    :param read_only: fixed at start-up.
    :param non_empty: the string or list must not be empty.
    :param items: the element type of a tuple (list) setting: ``str`` or ``float``.
    """
    if items not in (str, float):
        raise TypeError(f"items must be str or float, got {items!r}")
    meta = {
        SETTING_KEY: Setting(description, low, high, tuple(choices), read_only, non_empty, items)
    }
    value = tuple(default) if isinstance(default, list | tuple) else default
    return dataclasses.field(default=value, metadata=meta)


def option_setting(options: type, name: str, default: SettingValue | None = None) -> Any:
    """The field of a flat configuration (``TrackerConfig``) that spells option *name* of the
    options dataclass *options* (``mle_window_s``: ``MLEOptions.window_s``): that option's
    :class:`Setting`, its one home, and its default (or *default*, where the flat
    configuration's differs).

    :param options: a dataclass whose field *name* was declared with :func:`setting`.
    :param name: the option's field.
    :param default: the flat field's default, when not the option's.
    :raises TypeError: when *options* has no such field declared with :func:`setting`.
    """
    for field_name, option_default, spec in settings_of(options):
        if field_name == name:
            value = option_default if default is None else default
            return dataclasses.field(default=value, metadata={SETTING_KEY: spec})
    raise TypeError(f"{options.__name__} has no setting {name!r}")


def settings_of(cls: type) -> Iterator[tuple[str, SettingValue, Setting]]:
    """``(name, default, setting)`` of every field of a settings dataclass, in order.

    :param cls: a dataclass whose fields were declared with :func:`setting`.
    :raises TypeError: for a field without a :class:`Setting`.
    """
    for f in dataclasses.fields(cls):
        spec = f.metadata.get(SETTING_KEY)
        if spec is None:
            raise TypeError(f"{cls.__name__}.{f.name} is not declared with setting()")
        yield f.name, f.default, spec  # type: ignore[misc]


def check_value(name: str, value: Any, default: SettingValue, spec: Setting) -> SettingValue:
    """Validate one value against its setting; return it (an int for a float as float).

    :param name: the field's name (named in the error).
    :param value: the value.
    :param default: the field's default (gives the type).
    :param spec: the field's setting.
    :raises ValueError: naming the field, the value and the rule.
    """
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be a bool, got {value!r}")
        return value
    if isinstance(default, int):
        return _check_int(name, value, spec)
    if isinstance(default, float):
        return _check_float(name, value, spec)
    if isinstance(default, str):
        return _check_str(name, value, spec)
    if spec.items is float:
        return _check_floats(name, value, spec)
    return _check_strings(name, value, spec)


def _check_int(name: str, value: Any, spec: Setting) -> int:
    low = -math.inf if spec.low is None else spec.low
    high = math.inf if spec.high is None else spec.high
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(
            f"{name} must be an integer in [{_bound(spec.low)}, {_bound(spec.high)}], "
            f"got {value!r}"
        )
    return value


def _check_float(name: str, value: Any, spec: Setting) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} must be a number, got {value!r}")
    low = -math.inf if spec.low is None else spec.low
    high = math.inf if spec.high is None else spec.high
    if not math.isfinite(value) or not low <= value <= high:
        raise ValueError(
            f"{name} must be in [{_bound(spec.low)}, {_bound(spec.high)}], got {value!r}"
        )
    return float(value)


def _check_str(name: str, value: Any, spec: Setting) -> str:
    if spec.choices and value not in spec.choices:
        raise ValueError(f"{name} must be one of {', '.join(spec.choices)}; got {value!r}")
    if not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {value!r}")
    if spec.non_empty and not value:
        raise ValueError(f"{name} must be a non-empty string, got {value!r}")
    return value


def _check_strings(name: str, value: Any, spec: Setting) -> tuple[str, ...]:
    if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
        raise ValueError(f"{name} must be a tuple (or list) of strings, got {value!r}")
    if spec.non_empty and not value:
        raise ValueError(f"{name} must be a non-empty tuple (or list) of strings, got {value!r}")
    return tuple(value)


def _check_floats(name: str, value: Any, spec: Setting) -> tuple[float, ...]:
    numbers = isinstance(value, list | tuple) and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    )
    if not numbers:
        raise ValueError(f"{name} must be a tuple (or list) of numbers, got {value!r}")
    if spec.non_empty and not value:
        raise ValueError(f"{name} must be a non-empty tuple (or list) of numbers, got {value!r}")
    for i, v in enumerate(value):
        _check_float(f"{name}[{i}]", v, spec)
    return tuple(float(v) for v in value)


def _bound(value: float | None) -> str:
    if value is None:
        return "-inf"
    return f"{value:g}" if isinstance(value, float) else str(value)


def check_settings(instance: Any) -> None:
    """Validate every field of a settings dataclass instance (call from ``__post_init__``).

    Ints given for float fields are stored as floats, lists for list fields as tuples.

    :param instance: a frozen dataclass instance.
    :raises ValueError: for the first invalid field, naming it and its value.
    """
    for name, default, spec in settings_of(type(instance)):
        value = check_value(name, getattr(instance, name), default, spec)
        if value is not getattr(instance, name):
            object.__setattr__(instance, name, value)


# The checks of the filters' and the leg detector's option dataclasses (their own, wider
# bounds than a node's parameter: what the core takes; MLEOptions and LegOptions also carry the
# settings their flat parameters are declared from, :func:`option_setting`): one message each,
# naming the field and the value.


def require_finite(name: str, value: float) -> None:
    """:raises ValueError: unless *value* is a finite number (a bool is none)."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")


def require_positive(name: str, value: float) -> None:
    """:raises ValueError: unless *value* is a finite number > 0."""
    if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def require_non_negative(name: str, value: float) -> None:
    """:raises ValueError: unless *value* is a finite number >= 0."""
    require_finite(name, value)
    if value < 0.0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


def require_integer(name: str, value: int, low: int, high: int | None = None) -> None:
    """:raises ValueError: unless *value* is an integer (a bool is none) >= *low* (and <= *high*
    when given)."""
    if isinstance(value, bool) or not isinstance(value, int):
        bad = True
    else:
        bad = value < low if high is None else not low <= value <= high
    if bad:
        rule = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{name} must be an integer {rule}, got {value!r}")
