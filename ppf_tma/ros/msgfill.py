"""Fill an rclpy message from the nested dict of field values that the conversions build.

``fill(Odometry(), odometry_fields(...))`` sets each field: a dict goes into the nested
message, a list of dicts becomes a sequence of messages of the field's element type (looked
up in the message's ``get_fields_and_field_types()``), anything else is assigned as is
(rclpy checks types and ranges; numpy float64 arrays take its fast path).  No message module
is imported here at import time.

rclpy constructs every default sub-message in a message's ``__init__`` (an ``Odometry`` is a
dozen objects; rclpy's nested messages are slow, https://github.com/ros2/rclpy/issues/836), so
a node publishing often refills one instance per topic instead
(:class:`Refill`): publishing serialises the message at once, so the instance is free again
when ``publish`` returns.
"""

from __future__ import annotations

import functools
import importlib
import re
from collections.abc import Mapping
from typing import Any, Generic, TypeVar

M = TypeVar("M")

_SEQUENCE_RE = re.compile(r"^sequence<(?P<pkg>[\w]+)/(?P<name>[\w]+)(?:, \d+)?>$")
_ARRAY_RE = re.compile(r"^(?P<pkg>[\w]+)/(?P<name>[\w]+)\[\d+\]$")


@functools.cache
def _element_class(msg_type: type, field: str) -> type:
    """The message class of the elements of a sequence (or array) field."""
    kind = msg_type.get_fields_and_field_types()[field]  # type: ignore[attr-defined]
    match = _SEQUENCE_RE.match(kind) or _ARRAY_RE.match(kind)
    if match is None:
        raise ValueError(f"{msg_type.__name__}.{field} ({kind}) is not a sequence of messages")
    module = importlib.import_module(f"{match['pkg']}.msg")
    cls: type = getattr(module, match["name"])
    return cls


_SCALARS = (float, int, bool, str)
"""Field values assigned as they are (checked first: most values are scalars)."""


@functools.cache
def _field_names(msg_type: type) -> frozenset[str]:
    return frozenset(msg_type.get_fields_and_field_types())  # type: ignore[attr-defined]


def _element(cls: type, item: Mapping[str, Any]) -> Any:
    """One element of a sequence field: a flat dict of known scalar fields (a ``Point``, a
    ``ColorRGBA``) goes to the constructor at once, anything else through :func:`fill`."""
    if item.keys() <= _field_names(cls) and all(type(v) in _SCALARS for v in item.values()):
        return cls(**item)
    return fill(cls(), item)


def _is_mapping(value: object) -> bool:
    """Whether *value* is a field dict (a plain ``dict`` checked first: ``isinstance`` of an
    ABC is slow, and every nested message of the writers is one)."""
    return type(value) is dict or isinstance(value, Mapping)


def fill(msg: M, fields: Mapping[str, Any], _same: dict[tuple[int, str], Any] | None = None) -> M:
    """Set the fields of *msg* from *fields* (nested dicts and lists of dicts); return it.

    :param msg: an rclpy message instance.
    :param fields: field values, e.g. from :mod:`ppf_tma.interface.messages`.
    :param _same: :class:`Refill`'s memory of the lists of dicts already in place (a list
        that is the very same object as last time is not rebuilt).
    :raises AttributeError: for a field the message does not have.
    """
    msg_type: type = type(msg)
    names = _field_names(msg_type)  # a set lookup, not hasattr's property read
    for name, value in fields.items():
        if name not in names:
            raise AttributeError(f"{msg_type.__name__} has no field {name!r}")
        if type(value) in _SCALARS:
            setattr(msg, name, value)
        elif _is_mapping(value):
            fill(getattr(msg, name), value, _same)
        elif isinstance(value, list) and value and _is_mapping(value[0]):
            key = (id(msg), name)
            if _same is not None and _same.get(key) is value:
                continue
            cls = _element_class(msg_type, name)
            setattr(msg, name, [_element(cls, item) for item in value])
            if _same is not None:
                _same[key] = value
        else:
            setattr(msg, name, value)
    return msg


def build(cls: type[M], fields: Mapping[str, Any]) -> M:
    """A new message of class *cls* filled from *fields*.

    :param cls: the rclpy message class.
    :param fields: field values.
    """
    return fill(cls(), fields)


class Refill(Generic[M]):
    """One message instance of *cls*, refilled from complete field dicts for each publication.

    :param cls: the rclpy message class.
    """

    def __init__(self, cls: type[M]) -> None:
        self.msg: M = cls()
        self._same: dict[tuple[int, str], Any] = {}

    def __call__(self, fields: Mapping[str, Any]) -> M:
        """The instance, with every field of *fields* set (the previous values are replaced:
        *fields* must name them all, as the writers of :mod:`ppf_tma.interface.messages` do).

        :param fields: field values.
        """
        return fill(self.msg, fields, self._same)
