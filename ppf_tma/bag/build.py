"""Build rosbags message objects from plain nested dicts, and turn them back into dicts.

The ROS layer's conversion functions return plain dicts of field values (the same dicts feed an
rclpy message or a bag); :func:`build_message` makes the typestore's message object from such a
dict, so that a bag holds exactly what a node would publish.  Missing fields take the ROS
default (0, ``""``, False, zeros); unknown keys are an error (they are typos).
"""

from __future__ import annotations

import array
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.interfaces.typing import FieldDesc
from rosbags.typesys.base import normalize_fieldname
from rosbags.typesys.store import Typestore

from ppf_tma.bag.typestore import typestore

_NUMPY = {
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "int8": np.int8,
    "int16": np.int16,
    "int32": np.int32,
    "int64": np.int64,
    "uint8": np.uint8,
    "uint16": np.uint16,
    "uint32": np.uint32,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}


def build_message(
    typename: str, fields: Mapping[str, Any] | None = None, store: Typestore | None = None
) -> object:
    """Make a message object of *typename* from a nested dict of field values.

    :param typename: e.g. ``nav_msgs/msg/Odometry``.
    :param fields: field name -> value; nested messages as dicts (or ready message objects),
        arrays as sequences or numpy arrays.
    :param store: the typestore (default: the shared one).
    :returns: an instance of the typestore's class for *typename*.
    :raises ValueError: for an unknown field or an array of the wrong length.
    """
    store = store or typestore()
    fields = fields or {}
    layout = _layout(typename, store)
    unknown = fields.keys() - layout.names
    if unknown:
        raise ValueError(f"{typename} has no field(s) {', '.join(sorted(unknown))}")
    if layout.floats:
        return layout.cls(
            **{attr: float(fields.get(name, 0.0)) for name, attr, _ in layout.fields}
        )
    kwargs = {
        attr: _value(typename, name, desc, fields.get(name), store)
        for name, attr, desc in layout.fields
    }
    return layout.cls(**kwargs)


@dataclass(frozen=True)
class _Layout:
    """A message type's fields as :func:`build_message` walks them.

    :param cls: the typestore's class.
    :param fields: ``(field, attribute, description)`` in order.
    :param names: the field names.
    :param floats: whether every field is a float (``Point``, ``Vector3``, ``ColorRGBA`` ...:
        built without the generic walk; a ``MarkerArray`` holds hundreds of points).
    """

    cls: type
    fields: tuple[tuple[str, str, FieldDesc], ...]
    names: frozenset[str]
    floats: bool


_LAYOUTS: dict[tuple[int, str], _Layout] = {}
"""Per (store, type name); a registered type's fields never change."""


def _layout(typename: str, store: Typestore) -> _Layout:
    key = (id(store), typename)
    layout = _LAYOUTS.get(key)
    if layout is None:
        defs = store.fielddefs[typename][1]
        fields = tuple((name, normalize_fieldname(name), desc) for name, desc in defs)
        floats = bool(fields) and all(
            d[0] == Nodetype.BASE and d[1][0] in ("float32", "float64") for _, _, d in fields
        )
        layout = _Layout(store.types[typename], fields, frozenset(n for n, _ in defs), floats)
        _LAYOUTS[key] = layout
    return layout


def _value(typename: str, name: str, desc: FieldDesc, value: Any, store: Typestore) -> Any:
    if desc[0] == Nodetype.BASE:
        return _base(desc[1][0], value)
    if desc[0] == Nodetype.NAME:
        return _nested(desc[1], value, store)
    sub, length = desc[1]
    items = [] if value is None else value
    if desc[0] == Nodetype.ARRAY and value is None:
        items = None
    if sub[0] == Nodetype.BASE and sub[1][0] in _NUMPY:
        dtype = _NUMPY[sub[1][0]]
        arr: np.ndarray[Any, Any] = (
            np.zeros(length, dtype) if items is None else np.asarray(items, dtype=dtype)
        )
        if arr.ndim != 1 or (desc[0] == Nodetype.ARRAY and arr.shape[0] != length):
            raise ValueError(f"{typename}.{name}: expected {length} values, got shape {arr.shape}")
        return arr.copy()
    count = length if items is None else len(items)
    seq: Sequence[Any] = [None] * count if items is None else items
    if desc[0] == Nodetype.ARRAY and count != length:
        raise ValueError(f"{typename}.{name}: expected {length} values, got {count}")
    if sub[0] == Nodetype.BASE:
        return [_base(sub[1][0], v) for v in seq]
    return [_nested(sub[1], v, store) for v in seq]


def _nested(typename: str, value: Any, store: Typestore) -> object:
    if value is not None and isinstance(value, store.types[typename]):
        return value
    return build_message(typename, value, store)


def _base(basename: str, value: Any) -> Any:
    if basename in ("string", "wstring"):
        return "" if value is None else str(value)
    if basename == "bool":
        return bool(value) if value is not None else False
    if basename.startswith("float"):
        return float(value) if value is not None else 0.0
    return int(value) if value is not None else 0


def message_to_dict(message: object) -> Any:
    """A plain nested dict (lists for arrays) of any message object's fields.

    Works on rosbags objects (dataclasses) and on rclpy messages (``get_fields_and_field_types``),
    so that a bag's content can be compared with what a node published.

    :param message: a message object, or a field value.
    :returns: dicts for messages, lists for arrays, Python scalars otherwise.
    """
    if isinstance(message, np.ndarray):
        return message.tolist()
    if isinstance(message, (list, tuple, array.array)):
        return [message_to_dict(v) for v in message]
    names = _field_names(message)
    if names is None:
        return message.item() if isinstance(message, np.generic) else message
    return {n: message_to_dict(getattr(message, n)) for n in names}


def _field_names(message: object) -> list[str] | None:
    getter = getattr(type(message), "get_fields_and_field_types", None)
    if getter is not None:
        return list(getter())
    if hasattr(message, "__msgtype__") and hasattr(message, "__dataclass_fields__"):
        return [
            n for n in message.__dataclass_fields__ if not n.startswith("__") and not n.isupper()
        ]
    return None
