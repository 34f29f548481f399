"""Compare two bags message by message (``ppf-tma bag compare A B [--rtol R]``).

Both bags must hold the same topics with the same types, the same number of messages per topic
and the same timestamps.  A message whose CDR bytes differ is decoded and compared field by
field: every integer, string and byte array equal, every float within *rtol*
(:func:`ppf_tma.core.tolerance.close`: relative to max(1, the larger magnitude), an array's
elements to the array's largest).  With *rtol* 0 the bytes must be equal, which is what the
same CPU kind and numpy build give; between CPUs whose numpy and OpenBLAS dispatch other SIMD
kernels (AVX2, AVX-512) the floats differ by a few ulp and
:data:`~ppf_tma.core.tolerance.BAG_RTOL` applies.  Either way the result says which fields
differ and by how much (relative, and in ulp).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ppf_tma.bag.reader import BagReader, TopicInfo
from ppf_tma.bag.typestore import typestore
from ppf_tma.core.tolerance import relative_difference, ulp_distance


@dataclass
class FieldDifference:
    """How one field of one topic differs between two bags.

    :param topic: the topic.
    :param field: the field's path in the message (``pose.pose.position.x``, ``covariance``).
    :param values: floats of the field compared (in the messages whose bytes differ).
    :param differing: floats that differ.
    :param largest_relative: the largest relative difference (see the module doc).
    :param largest_ulp: the largest difference in ulp of its scale
        (:func:`~ppf_tma.core.tolerance.ulp_distance`; float64 fields, 0 for others).
    """

    topic: str
    field: str
    values: int = 0
    differing: int = 0
    largest_relative: float = 0.0
    largest_ulp: float = 0.0

    def line(self) -> str:
        """One line for a person."""
        ulp = f", {self.largest_ulp:.3g} ulp" if self.largest_ulp else ""
        return (
            f"{self.topic} {self.field}: {self.differing} floats differ (of {self.values} in "
            f"the messages whose bytes differ), the largest by {self.largest_relative:.2g} "
            f"(relative{ulp})"
        )


@dataclass
class BagComparison:
    """What :func:`compare_bags` found.

    :param messages: messages compared.
    :param differing_messages: messages whose CDR bytes differ.
    :param problems: one line per difference beyond the tolerance (empty: the bags agree).
    :param fields: the float fields that differ, by topic and field.
    """

    messages: int = 0
    differing_messages: int = 0
    problems: list[str] = field(default_factory=list)
    fields: dict[tuple[str, str], FieldDifference] = field(default_factory=dict)

    @property
    def agree(self) -> bool:
        """Whether the bags agree within the tolerance."""
        return not self.problems


def leaves(value: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    """The scalar and array fields of a decoded message, with their paths.

    :param value: a rosbags message (a dataclass), a list of them, an array or a scalar.
    :param path: the path so far.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            if f.name != "__msgtype__":
                yield from leaves(getattr(value, f.name), f"{path}.{f.name}" if path else f.name)
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            yield from leaves(item, f"{path}[{i}]")
    else:
        yield path, value


def _is_float(value: Any) -> bool:
    if isinstance(value, np.ndarray):
        return value.dtype.kind == "f"
    return isinstance(value, float)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))
    return bool(a == b) and type(a) is type(b)


class _Comparer:
    def __init__(self, rtol: float) -> None:
        self.rtol = rtol
        self.out = BagComparison()
        self.store = typestore()
        self.first_differing: str | None = None

    def finish(self) -> BagComparison:
        """The comparison; with *rtol* 0 a byte difference is a problem."""
        if self.rtol == 0 and self.first_differing is not None:
            self.out.problems.append(
                f"{self.out.differing_messages} of {self.out.messages} messages differ in "
                f"their CDR bytes (the first: {self.first_differing})"
            )
        return self.out

    def topics(self, first: dict[str, TopicInfo], second: dict[str, TopicInfo]) -> bool:
        if set(first) != set(second):
            self.out.problems.append(f"topics differ: {sorted(first)} != {sorted(second)}")
            return False
        for name, info in first.items():
            other = second[name]
            if (info.msgtype, info.count) != (other.msgtype, other.count):
                self.out.problems.append(
                    f"{name}: {info.count} {info.msgtype} != {other.count} {other.msgtype}"
                )
        return not self.out.problems

    def message(self, topic: str, msgtype: str, stamp: int, data: bytes, other: bytes) -> None:
        self.out.messages += 1
        if data == other:
            return
        self.out.differing_messages += 1
        first = dict(leaves(self.store.deserialize_cdr(data, msgtype)))
        second = dict(leaves(self.store.deserialize_cdr(other, msgtype)))
        if self.first_differing is None:
            self.first_differing = f"{topic} at {stamp} ns"
        for path in first:
            self.leaf(topic, stamp, path, first[path], second.get(path))

    def leaf(self, topic: str, stamp: int, path: str, a: Any, b: Any) -> None:
        if not (_is_float(a) and _is_float(b)):
            if not _same(a, b) and len(self.out.problems) < 10:
                self.out.problems.append(f"{topic} at {stamp} ns: {path}: {a!r} != {b!r}")
            return
        x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        if x.shape != y.shape:
            self.out.problems.append(f"{topic} at {stamp} ns: {path}: {x.shape} != {y.shape}")
            return
        entry = self.out.fields.setdefault((topic, path), FieldDifference(topic, path))
        entry.values += x.size
        diff = relative_difference(x, y)
        changed = int(np.count_nonzero((x != y) & ~(np.isnan(x) & np.isnan(y))))
        if not changed:
            return
        entry.differing += changed
        entry.largest_relative = max(entry.largest_relative, diff)
        if np.asarray(a).dtype == np.float64:
            entry.largest_ulp = max(entry.largest_ulp, ulp_distance(x, y))
        if diff > self.rtol and self.rtol > 0 and len(self.out.problems) < 10:
            self.out.problems.append(
                f"{topic} at {stamp} ns: {path} differs by {diff:.2g} (relative), beyond "
                f"--rtol {self.rtol:g}"
            )


def compare_bags(first: str | Path, second: str | Path, rtol: float = 0.0) -> BagComparison:
    """Compare two bags (module doc).

    :param first: a bag (directory or file).
    :param second: the other.
    :param rtol: 0: every message's bytes equal; above 0: floats within this tolerance.
    :returns: the comparison; at most 10 problems are listed.
    :raises BagError: for a bag that cannot be read.
    """
    comparer = _Comparer(rtol)
    with BagReader(first) as a, BagReader(second) as b:
        topics = a.topics()
        if not comparer.topics(topics, b.topics()):
            return comparer.out
        for info in topics.values():
            a.decodable(info)
        pairs = zip(a.raw_messages(), b.raw_messages(), strict=True)
        for (topic, msgtype, stamp, data), (other_topic, _, other_stamp, other) in pairs:
            if (topic, stamp) != (other_topic, other_stamp):
                comparer.out.problems.append(
                    f"message {comparer.out.messages + 1}: {topic} at {stamp} ns != "
                    f"{other_topic} at {other_stamp} ns"
                )
                break
            comparer.message(topic, msgtype, stamp, data, other)
    return comparer.finish()
