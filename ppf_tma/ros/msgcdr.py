"""Serialise a message's field dict straight to its CDR bytes, for ``publish``.

The tracker publishes ``track/estimate`` (and ``track/odom`` to whoever subscribes) for every
bearing.  Filling an rclpy message (:mod:`ppf_tma.ros.msgfill`) runs one checking property
setter per field, and ``publish`` then reads every field back into a C struct before
serialising it; :class:`CdrEncoder` writes the same field dict
(:mod:`ppf_tma.interface.messages`) as the serialised message at once, and ``publish`` of
``bytes`` hands them to the middleware as they are (``publish_raw``).  The bytes are rmw's:
the encapsulation header of little-endian plain CDR, then each field in declaration order,
aligned to its size from the start of the data, the padding zeros
(``test/test_ros_msgcdr.py`` holds them to ``rclpy.serialization.serialize_message`` of the
filled message, byte for byte but the padding, where rmw leaves what its reused buffer held).

The plan of a message type is read from its ``get_fields_and_field_types()`` once:
basic types, strings, fixed arrays of basic types and nested messages of those.  Sequences,
bounded strings and wide strings are not planned (:class:`CdrEncoder` refuses the type by
name; :class:`~ppf_tma.ros.msgfill.Refill` fills those).
"""

from __future__ import annotations

import importlib
import operator
import re
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

ENCAPSULATION = b"\x00\x01\x00\x00"
"""``CDR_LE``: little-endian plain CDR, the options zero."""

_BASIC = {
    "double": ("d", 8),
    "float": ("f", 4),
    "int8": ("b", 1),
    "uint8": ("B", 1),
    "octet": ("B", 1),
    "char": ("B", 1),
    "boolean": ("?", 1),
    "int16": ("h", 2),
    "uint16": ("H", 2),
    "int32": ("i", 4),
    "uint32": ("I", 4),
    "int64": ("q", 8),
    "uint64": ("Q", 8),
}
"""rosidl's basic type names: their ``struct`` code and CDR size (= alignment)."""

_LENGTH = struct.Struct("<I").pack


@dataclass(frozen=True)
class _Leaf:
    """One field that holds a value (not a nested message): where it is, what it holds.

    :param path: the keys from the message's field dict down to it.
    :param where: ``Type.field`` for the errors.
    :param typename: rosidl's basic type name, or ``string``.
    :param count: the array's size (0: a scalar).
    """

    path: tuple[str, ...]
    where: str
    typename: str
    count: int = 0

    def value(self, fields: Mapping[str, Any]) -> Any:
        """The leaf's value in *fields*."""
        value: Any = fields
        for key in self.path:
            value = value[key]
        return value

    def check(self, value: Any) -> None:
        """Raise for a value rclpy's setter refuses (the slow path of a refused block)."""
        if self.typename == "string":
            if not isinstance(value, str):
                raise TypeError(f"{self.where} must be a str, got {value!r}")
            return
        code, _ = _BASIC[self.typename]
        values = list(value) if self.count else [value]
        if self.count and len(values) != self.count:
            raise ValueError(f"{self.where} must hold {self.count} values, got {len(values)}")
        for one in values:
            try:
                struct.pack("<" + code, one)
            except struct.error as exc:
                raise (ValueError if isinstance(one, int | float) else TypeError)(
                    f"{self.where} = {one!r} is not a {self.typename}: {exc}"
                ) from None


_ARRAY = re.compile(r"^(?P<type>\w+)\[(?P<size>\d+)\]$")
_NESTED = re.compile(r"^(?P<pkg>\w+)/(?P<name>\w+)$")


def _nested_class(kind: str) -> type | None:
    """The message class of a nested field's type (``std_msgs/Header``), else None."""
    match = _NESTED.match(kind)
    if match is None:
        return None
    cls: type = getattr(importlib.import_module(f"{match['pkg']}.msg"), match["name"])
    return cls


def _leaves(msg_type: type, path: tuple[str, ...] = ()) -> list[_Leaf]:
    """The value fields of *msg_type*, depth first in declaration order (its CDR order),
    from its ``get_fields_and_field_types()``."""
    leaves: list[_Leaf] = []
    for name, kind in msg_type.get_fields_and_field_types().items():  # type: ignore[attr-defined]
        where = f"{msg_type.__name__}.{name}"
        here = (*path, name)
        array = _ARRAY.match(kind)
        if kind in _BASIC or kind == "string":
            leaves.append(_Leaf(here, where, kind))
        elif array is not None and array["type"] in _BASIC:
            leaves.append(_Leaf(here, where, array["type"], int(array["size"])))
        elif (nested := _nested_class(kind)) is not None:
            leaves += _leaves(nested, here)
        else:
            raise TypeError(f"{where}: {kind} fields are not encoded here")
    return leaves


def _shape(msg_type: type) -> dict[str, Any]:
    """The nesting of *msg_type*'s field dict: each nested message's dict of the same form,
    a value field None."""
    fields = msg_type.get_fields_and_field_types()  # type: ignore[attr-defined]
    return {
        name: None if (nested := _nested_class(kind)) is None else _shape(nested)
        for name, kind in fields.items()
    }


def _check_keys(shape: Mapping[str, Any], fields: Any, where: str) -> None:
    """Raise, naming them, for the missing and unknown fields of a field dict."""
    if not isinstance(fields, Mapping):
        raise TypeError(f"{where} must be a dict of its message's fields, got {fields!r}")
    missing = [name for name in shape if name not in fields]
    extra = sorted(set(fields) - set(shape))
    if missing or extra:
        raise ValueError(
            f"{where}: the fields must name every field: missing {missing}, unknown {extra}"
        )
    for name, inner in shape.items():
        if inner is not None:
            _check_keys(inner, fields[name], f"{where}.{name}")


class _Block:
    """Consecutive fixed-size leaves, packed by one ``struct`` call; the format (its padding)
    depends on where the block starts modulo 8, one compiled format per start."""

    def __init__(self, leaves: list[_Leaf]) -> None:
        self.leaves = leaves
        self._formats: dict[int, struct.Struct] = {}
        # consecutive leaves of one nested dict read by one itemgetter: (its path, the
        # getter, the leaves)
        self._groups: list[tuple[tuple[str, ...], Any, list[_Leaf]]] = []
        for leaf in leaves:
            parent = leaf.path[:-1]
            if self._groups and self._groups[-1][0] == parent:
                self._groups[-1][2].append(leaf)
            else:
                self._groups.append((parent, None, [leaf]))
        self._groups = [
            (parent, operator.itemgetter(*(leaf.path[-1] for leaf in group)), group)
            for parent, _, group in self._groups
        ]

    def _format(self, start: int) -> struct.Struct:
        codes, offset = ["<"], start
        for leaf in self.leaves:
            code, size = _BASIC[leaf.typename]
            pad = -offset % size
            codes.append("x" * pad + (f"{leaf.count}{code}" if leaf.count else code))
            offset += pad + size * max(leaf.count, 1)
        return struct.Struct("".join(codes))

    def write(self, buf: bytearray, fields: Mapping[str, Any]) -> None:
        start = (len(buf) - 4) % 8
        packer = self._formats.get(start)
        if packer is None:
            packer = self._formats[start] = self._format(start)
        values: list[Any] = []
        for parent, getter, group in self._groups:
            got = getter(_at(fields, parent))
            for leaf, value in zip(group, got if len(group) > 1 else (got,), strict=True):
                if leaf.count:
                    if len(value) != leaf.count:
                        raise ValueError(
                            f"{leaf.where} must hold {leaf.count} values, got {len(value)}"
                        )
                    values.extend(value)
                else:
                    values.append(value)
        try:
            buf.extend(packer.pack(*values))
        except struct.error:
            for leaf in self.leaves:  # which one: rclpy's refusal, by name
                leaf.check(leaf.value(fields))
            raise


def _padding(buf: bytearray, start: int, leaves: list[_Leaf]) -> list[int]:
    """The positions of the padding bytes a block starting at *start* (of *buf*) wrote."""
    pads: list[int] = []
    offset = start - 4
    for leaf in leaves:
        _, size = _BASIC[leaf.typename]
        pad = -offset % size
        pads += range(offset + 4, offset + 4 + pad)
        offset += pad + size * max(leaf.count, 1)
    return pads


def _string(buf: bytearray, leaf: _Leaf, fields: Mapping[str, Any]) -> list[int]:
    """Append a string leaf (its 4-byte length with the terminating NUL, the UTF-8 bytes and
    the NUL); return the padding's positions."""
    value = leaf.value(fields)
    if not isinstance(value, str):
        raise TypeError(f"{leaf.where} must be a str, got {value!r}")
    data = value.encode("utf-8")
    count = -(len(buf) - 4) % 4
    pads = list(range(len(buf), len(buf) + count))
    buf.extend(b"\0" * count)
    buf.extend(_LENGTH(len(data) + 1))
    buf.extend(data)
    buf.append(0)
    return pads


class CdrEncoder:
    """The serialised message of *msg_type* from a complete field dict (module doc).

    :param msg_type: the rclpy message class.
    :raises TypeError: for a type with a field this encoder does not write (a sequence, a
        bounded or wide string).
    """

    def __init__(self, msg_type: type) -> None:
        self.msg_type = msg_type
        self._shape = _shape(msg_type)
        self._sizes = _sizes(self._shape)
        segments: list[_Leaf | _Block] = []
        run: list[_Leaf] = []
        for leaf in _leaves(msg_type):
            if leaf.typename == "string":
                if run:
                    segments.append(_Block(run))
                    run = []
                segments.append(leaf)
            else:
                run.append(leaf)
        if run:
            segments.append(_Block(run))
        self._segments = segments

    def _checked(self, fields: Mapping[str, Any]) -> None:
        """Refuse a field dict that does not name every field, and no other, at each level
        (counted first: the full check only when a count differs)."""
        try:
            same = all(len(_at(fields, path)) == size for path, size in self._sizes)
        except (KeyError, TypeError):
            same = False
        if not same:
            _check_keys(self._shape, fields, self.msg_type.__name__)

    def __call__(self, fields: Mapping[str, Any]) -> bytes:
        """The CDR bytes of the message whose fields are *fields* (every field named, nested
        messages as dicts, arrays as sequences of their values).

        :param fields: field values, e.g. from :mod:`ppf_tma.interface.messages`.
        :raises ValueError: for a missing or unknown field, or a value out of its range.
        :raises TypeError: for a value of the wrong type.
        """
        self._checked(fields)
        buf = bytearray(ENCAPSULATION)
        for segment in self._segments:
            if type(segment) is _Block:
                segment.write(buf, fields)
            else:
                _string(buf, segment, fields)  # type: ignore[arg-type]
        return bytes(buf)

    def padding(self, fields: Mapping[str, Any]) -> list[int]:
        """The positions of the padding bytes in :meth:`__call__`'s bytes of *fields* (zeros
        here; rmw leaves whatever its reused buffer held there).

        :param fields: field values.
        """
        self._checked(fields)
        buf = bytearray(ENCAPSULATION)
        pads: list[int] = []
        for segment in self._segments:
            if type(segment) is _Block:
                start = len(buf)
                segment.write(buf, fields)
                pads += _padding(buf, start, segment.leaves)
            else:
                pads += _string(buf, segment, fields)  # type: ignore[arg-type]
        return pads


def _sizes(
    shape: Mapping[str, Any], path: tuple[str, ...] = ()
) -> list[tuple[tuple[str, ...], int]]:
    """Each nested field dict's path and its number of fields."""
    sizes = [(path, len(shape))]
    for name, inner in shape.items():
        if inner is not None:
            sizes += _sizes(inner, (*path, name))
    return sizes


def _at(fields: Mapping[str, Any], path: tuple[str, ...]) -> Any:
    value: Any = fields
    for key in path:
        value = value[key]
    return value
