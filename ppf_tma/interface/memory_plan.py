"""The tracker node's whole memory plan: the core's items and the node's own, checked
against ``memory_budget_mb`` whenever its parameters are built (start-up, a run-time set,
``bag track``).

The node adds to :func:`~ppf_tma.core.tracking.memory.tracker_items` its bounded queues, the
reorder window (its bearings and the sensors it has seen per contact) and the bearings parked
while a time jump waits for agreement, the rate limiter's buckets, the middleware's queues
and the particles it publishes.  What the node's items take is *reserved*: the contacts'
filters get the rest (:func:`reserved_bytes`).
"""

from __future__ import annotations

from typing import Protocol

from ppf_tma.core.tracking import TrackerConfig
from ppf_tma.core.tracking.memory import (
    MemoryItem,
    bearing_bytes,
    budget_problem,
    fit_hints,
    string_bytes,
    tracker_items,
)
from ppf_tma.interface.intake import RATE_LIMITER_IDS
from ppf_tma.interface.reorder import SENSORS_PER_CONTACT, sensor_log_contacts

DDS_ODOMETRY_BYTES = 1024
"""One ``nav_msgs/Odometry`` waiting in the subscription's queue (about 720 bytes of CDR)."""
DDS_BEARING_BYTES = 512
"""One ``ppf_tma_msgs/Bearing`` waiting in the subscription's queue, without its strings."""
SENSOR_LOG_BYTES = 1024
"""One contact's entry of the reorder window's sensor log without its strings (its dict and
up to :data:`~ppf_tma.interface.reorder.SENSORS_PER_CONTACT` stamps)."""
RATE_BUCKET_BYTES = 256
"""One token bucket of the rate limiter, without its key's strings."""
PUBLISHED_PARTICLE_BYTES = 256
"""One published particle: the strided copy, its absolute state and weight, and the
``PointCloud2`` bytes on the way out (measured with ``tracemalloc``: 81 bytes at the peak)."""
POSE_BYTES = 1536
"""One particle as a ``geometry_msgs/Pose`` (``publish_particle_poses``; measured: 921
bytes at the peak)."""


class NodeSizes(Protocol):
    """The node options that size its memory (a
    :class:`~ppf_tma.interface.params.TrackerNodeOptions`)."""

    @property
    def contact_queue_depth(self) -> int: ...
    @property
    def new_contact_queue_depth(self) -> int: ...
    @property
    def odom_queue_depth(self) -> int: ...
    @property
    def bearing_queue_depth(self) -> int: ...
    @property
    def max_published_particles(self) -> int: ...
    @property
    def publish_particle_poses(self) -> bool: ...


def node_items(config: TrackerConfig, opts: NodeSizes) -> list[MemoryItem]:
    """The node's items beside the core's.

    :param config: the tracker's configuration.
    :param opts: its node options.
    """
    bearing = bearing_bytes(config.max_contact_id_bytes)
    name = string_bytes(config.max_contact_id_bytes)
    queued = config.max_contacts * opts.contact_queue_depth + opts.new_contact_queue_depth
    particle = PUBLISHED_PARTICLE_BYTES + (POSE_BYTES if opts.publish_particle_poses else 0)
    return [
        MemoryItem(
            "queued bearings (contact_queue_depth, new_contact_queue_depth)",
            queued,
            bearing,
        ),
        MemoryItem(
            "reorder window and time-jump parking (max_held_bearings)",
            2 * config.max_held_bearings,
            bearing,
        ),
        MemoryItem(
            "sensors of each contact (reorder window)",
            sensor_log_contacts(config.max_contacts),
            SENSOR_LOG_BYTES + (1 + SENSORS_PER_CONTACT) * name,
        ),
        MemoryItem(
            "rate limits",
            RATE_LIMITER_IDS,
            RATE_BUCKET_BYTES + 2 * name,
        ),
        MemoryItem(
            "odometry in DDS (odom_queue_depth)",
            opts.odom_queue_depth,
            DDS_ODOMETRY_BYTES,
        ),
        MemoryItem(
            "bearings in DDS (bearing_queue_depth)",
            opts.bearing_queue_depth,
            DDS_BEARING_BYTES + 2 * name,
        ),
        MemoryItem(
            "published particles (max_published_particles)",
            opts.max_published_particles,
            particle,
        ),
    ]


def reserved_bytes(config: TrackerConfig, options: NodeSizes) -> int:
    """Bytes of the budget the node's items take (not available to the filters).

    :param config: the tracker's configuration.
    :param options: its node options.
    """
    return sum(item.total_bytes for item in node_items(config, options))


def memory_problem(config: TrackerConfig, options: NodeSizes) -> str | None:
    """Why the parameters cannot fit in ``memory_budget_mb`` (the arithmetic and what would
    fit), or None.

    :param config: the tracker's configuration.
    :param options: its node options.
    """
    core = tracker_items(config)
    items = core + node_items(config, options)
    others = sum(item.total_bytes for item in items[1:])
    return budget_problem(items, config.memory_budget_mb, fit_hints(config, others))
