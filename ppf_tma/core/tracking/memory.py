"""The tracker's memory: what its parameters let it hold, against ``memory_budget_mb``.

Every structure whose size a parameter sets is an :class:`MemoryItem` (how many, bytes
each): the contacts' filters (``max_contacts`` times what the filter class states with
:meth:`~ppf_tma.core.filters.BearingFilter.memory_bytes`, plus the Python objects of a
contact), the odometry buffer and the bearings held for odometry; the node adds its queues
and its messages (:mod:`ppf_tma.interface.memory_plan`).  A configuration whose items do not
fit in the budget is refused with the arithmetic (:func:`memory_problem`), and at run time a
new contact that would take the contacts' filters past what the other items leave of the
budget is refused (:class:`~ppf_tma.core.tracking.Tracker`, rejection ``memory_budget``):
contacts created under an older, larger configuration keep their filters.

The byte counts are upper bounds of what ``tracemalloc`` measures (the test suite checks
them); the process's resident size adds the interpreter, numpy and the middleware (about
120 MB for the ``tracker`` node) and the allocator's slack.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from ppf_tma.core.filters import FILTERS, FilterConfig
from ppf_tma.core.tracking.config import TrackerConfig

MB = 1024 * 1024
"""Bytes in a megabyte of ``memory_budget_mb`` (MiB)."""
CONTACT_OVERHEAD_BYTES = 32 * 1024
"""Python objects of one contact beside its filter's arrays: its entry, generator, statistics
and the ring of its processing times (measured: about 4 kB, 11 kB with a full ring)."""
BEARING_BYTES = 640
"""One queued or held bearing without its strings (the object and its floats)."""
STRING_OVERHEAD_BYTES = 80
"""A Python string's header; its characters take at most as many bytes as their UTF-8."""
MAX_ODOM_RATE_HZ = 1000.0
"""The odometry buffer keeps at most ``odom_buffer_s`` times this many samples (faster
odometry keeps less history than ``odom_buffer_s``)."""
ODOM_SAMPLE_BYTES = 6 * 8 * 6
"""One odometry sample's six floats, times six: the buffer's arrays grow by doubling to at
most four times the samples kept, plus the copy made while they grow."""


@dataclass(frozen=True)
class MemoryItem:
    """A structure the parameters size: *count* times *each_bytes*.

    :param name: what it is, with the parameters that size it.
    :param count: how many.
    :param each_bytes: bytes of one.
    """

    name: str
    count: int
    each_bytes: int

    @property
    def total_bytes(self) -> int:
        """``count * each_bytes``."""
        return self.count * self.each_bytes


def megabytes(size_bytes: float) -> str:
    """A size for the messages, in MB (MiB, e.g. ``'216.4 MB'``), kB below 1 MB.

    :param size_bytes: bytes.
    """
    if abs(size_bytes) < MB:
        return f"{size_bytes / 1024:.1f} kB"
    return f"{size_bytes / MB:.1f} MB"


def string_bytes(utf8_bytes: int) -> int:
    """Most bytes a Python string of *utf8_bytes* UTF-8 bytes holds (its characters and the
    UTF-8 copy CPython may cache beside them).

    :param utf8_bytes: the longest accepted string, UTF-8 bytes.
    """
    return STRING_OVERHEAD_BYTES + 2 * utf8_bytes


def bearing_bytes(max_id_bytes: int) -> int:
    """Most bytes of one stored bearing: the object, its contact id and its sensor frame,
    each at most *max_id_bytes* long.

    :param max_id_bytes: ``max_contact_id_bytes``.
    """
    return BEARING_BYTES + 2 * string_bytes(max_id_bytes)


def contact_bytes(filter_name: str, config: FilterConfig) -> int:
    """Bytes of one contact: its filter at its peak and its Python objects.

    :param filter_name: one of :data:`~ppf_tma.core.filters.FILTERS`.
    :param config: its filter configuration.
    """
    return FILTERS[filter_name].memory_bytes(config) + CONTACT_OVERHEAD_BYTES


def odometry_samples(keep_s: float) -> int:
    """Most odometry samples buffered: ``keep_s`` at :data:`MAX_ODOM_RATE_HZ`, and the two
    newest.

    :param keep_s: ``odom_buffer_s``.
    """
    return math.ceil(keep_s * MAX_ODOM_RATE_HZ) + 2


def budget_problem(
    items: Sequence[MemoryItem], budget_mb: float, hints: Sequence[str] = ()
) -> str | None:
    """Why *items* do not fit in *budget_mb*, or None: the first item's arithmetic, the sum
    of the others (the largest named), the total, then *hints*.

    :param items: the structures, the principal one (the filters) first.
    :param budget_mb: ``memory_budget_mb``.
    :param hints: what would make them fit.
    """
    total = sum(item.total_bytes for item in items)
    if total <= budget_mb * MB or not items:
        return None
    first, rest = items[0], sorted(items[1:], key=lambda item: -item.total_bytes)
    named = ", ".join(f"{item.name} {megabytes(item.total_bytes)}" for item in rest[:3])
    buffers = sum(item.total_bytes for item in rest)
    text = (
        f"memory_budget_mb = {budget_mb:g} MB is too small: {first.name}: {first.count} x "
        f"{megabytes(first.each_bytes)} = {megabytes(first.total_bytes)}, + "
        f"{megabytes(buffers)} of buffers ({named}{', ...' if len(rest) > 3 else ''}) = "
        f"{megabytes(total)} > {budget_mb:g} MB"
    )
    return text + ("; " + ", ".join(hints) if hints else "")


def tracker_items(config: TrackerConfig) -> list[MemoryItem]:
    """The tracker core's items: the filters of ``max_contacts`` contacts, the odometry
    buffer, the bearings held for odometry and those tentative contacts hold
    (``init_scans``).

    :param config: the tracker's configuration.
    """
    per_contact = contact_bytes(config.filter, config.filter_config())
    return [
        MemoryItem(
            f"the filters of max_contacts = {config.max_contacts} contacts ({config.filter}, "
            f"particles = {config.particles})",
            config.max_contacts,
            per_contact,
        ),
        MemoryItem(
            f"odometry (odom_buffer_s at up to {MAX_ODOM_RATE_HZ:g} Hz)",
            odometry_samples(config.odom_buffer_s),
            ODOM_SAMPLE_BYTES,
        ),
        MemoryItem(
            "bearings held for odometry (max_held_bearings)",
            config.max_held_bearings,
            bearing_bytes(config.max_contact_id_bytes),
        ),
        MemoryItem(
            "bearings of tentative contacts (max_contacts x init_scans)",
            config.max_contacts * config.init_scans,
            BEARING_BYTES,
        ),
    ]


def _filters_fit(config: TrackerConfig, particles: int, room_bytes: float) -> bool:
    cfg = replace(config.filter_config(), particles=particles)
    return config.max_contacts * contact_bytes(config.filter, cfg) <= room_bytes


def fit_hints(config: TrackerConfig, other_bytes: int) -> list[str]:
    """What would make the items fit: the largest ``particles`` (for a particle filter) and
    ``max_contacts`` the budget allows with the other settings, and the budget needed.

    :param config: the tracker's configuration.
    :param other_bytes: every item's bytes but the filters'.
    """
    room = config.memory_budget_mb * MB - other_bytes
    per_contact = contact_bytes(config.filter, config.filter_config())
    hints = []
    if FILTERS[config.filter].memory_bytes(replace(config.filter_config(), particles=2)) > (
        FILTERS[config.filter].memory_bytes(replace(config.filter_config(), particles=1))
    ):
        low, high = 0, config.particles  # the largest count that fits is in [low, high)
        while high - low > 1:
            mid = (low + high) // 2
            low, high = (mid, high) if _filters_fit(config, mid, room) else (low, mid)
        if low >= 1:
            hints.append(f"particles <= {low} fits with max_contacts = {config.max_contacts}")
    contacts = int(room // per_contact) if room > 0 else 0
    if contacts >= 1:
        hints.append(f"max_contacts <= {contacts} fits with particles = {config.particles}")
    needed = math.ceil((config.max_contacts * per_contact + other_bytes) / MB)
    hints.append(f"or raise memory_budget_mb to >= {needed}")
    return hints


def filters_room_bytes(config: TrackerConfig, reserved_bytes: int) -> int:
    """Bytes the contacts' filters may take at run time: the budget less the core's other
    items and *reserved_bytes* (the caller's: the node's queues and messages).

    :param config: the tracker's configuration.
    :param reserved_bytes: bytes the caller holds beside the core.
    """
    others = sum(item.total_bytes for item in tracker_items(config)[1:])
    return int(config.memory_budget_mb * MB) - others - reserved_bytes
