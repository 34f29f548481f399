"""Write a ROS 2 bag (rosbag2 format 9, mcap or sqlite3) that opens in the standard tools.

Every topic is registered with its standard type name, the full ``ros2msg`` definition (all
nested types, the text ``ros2 bag`` embeds as the mcap schema / sqlite3 ``message_definitions``),
its RIHS01 type hash and the offered QoS.  ``metadata.yaml`` is written when the bag is closed;
the writer is closed on success and on Ctrl-C, so an interrupted recording is a readable bag.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path

from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer, WriterError

from ppf_tma.bag.errors import BagError, one_line
from ppf_tma.bag.integrity import seal_files
from ppf_tma.bag.reader import STORAGES
from ppf_tma.bag.typestore import add_types_from_share, definition, is_complete, typestore
from ppf_tma.core.closing import OpensOnEnter

_PLUGINS = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
_SUFFIXES = {"mcap": ".mcap", "sqlite3": ".db3"}
#: How rosbag2 (Jazzy and later) writes an infinite QoS duration: RMW_DURATION_INFINITE.
_INFINITE = QosTime(9223372036, 854775807)


def qos_profile(*, reliable: bool = True, transient_local: bool = False, depth: int = 10) -> Qos:
    """A rosbags QoS profile (keep-last *depth*, automatic liveliness, infinite durations).

    :param reliable: reliable (True) or best effort.
    :param transient_local: transient-local (True) or volatile durability.
    :param depth: history depth; 0 = unknown (what a recorder sees of another publisher).
    :returns: the profile, as stored in ``offered_qos_profiles``.
    """
    return Qos(
        history=QosHistory.KEEP_LAST if depth > 0 else QosHistory.UNKNOWN,
        depth=int(depth),
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=_INFINITE,
        lifespan=_INFINITE,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_INFINITE,
        avoid_ros_namespace_conventions=False,
    )


def serialize(message: object, msgtype: str) -> bytes:
    """CDR (little endian, with the 4-byte header) of a typestore message, zero-padded to a
    multiple of 4 bytes like ``rmw_fastrtps``.

    :param message: an instance of the typestore class of *msgtype*.
    :param msgtype: its type name.
    """
    data = bytes(typestore().serialize_cdr(message, msgtype))
    return data + b"\x00" * (-len(data) % 4)


def check_storage(storage: str) -> str:
    """Validate a ``--storage`` value.

    :param storage: the user's value.
    :returns: it, when supported.
    :raises BagError: for an unknown storage.
    """
    if storage not in STORAGES:
        raise BagError(f"unknown storage format {storage!r} (supported: {', '.join(STORAGES)})")
    return storage


class BagWriter(OpensOnEnter):
    """A new bag; use as a context manager.

    :param path: the bag directory to create (must not exist).
    :param storage: ``mcap`` or ``sqlite3``.
    :param custom_data: strings stored in ``metadata.yaml``'s ``custom_data``.
    :param compress: mcap only: zstd-compress the chunks (the standard mcap chunk compression,
        read by every mcap reader; odometry's zero covariances shrink about tenfold).
    :param discard_on_error: when the ``with`` block fails (not by Ctrl-C), delete the bag
        instead of closing it (for generated bags; a recording is always kept).
    """

    def __init__(
        self,
        path: str | Path,
        storage: str = "mcap",
        custom_data: Mapping[str, str] | None = None,
        compress: bool = True,
        discard_on_error: bool = False,
    ) -> None:
        self.path = Path(path)
        self.storage = check_storage(storage)
        if self.path.exists():
            raise BagError(f"{self.path}: already exists, not overwriting")
        self._writer = Writer(
            self.path, version=Writer.VERSION_LATEST, storage_plugin=_PLUGINS[storage]
        )
        if compress and storage == "mcap":
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(key, value)
        self._conns: dict[str, Connection] = {}
        self._types: dict[str, str] = {}
        self._open = False
        self._discard_on_error = discard_on_error
        self.count = 0

    def _leave(self, exc: BaseException | None) -> None:
        """Close the bag, or with *discard_on_error* discard it when the block failed (not by
        Ctrl-C).

        :param exc: the exception that ends the block, or None.
        """
        failed = exc is not None and not isinstance(exc, KeyboardInterrupt)
        if failed and self._discard_on_error:
            self.discard()
        else:
            self.close()

    def discard(self) -> None:
        """Abandon the bag and delete its directory."""
        if self._open:
            self._open = False
            self._writer.abort()
        shutil.rmtree(self.path, ignore_errors=True)

    def open(self) -> None:
        """Create the directory and the storage file."""
        try:
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise BagError(f"{self.path}: cannot create bag ({one_line(exc)})") from None
        self._open = True

    def close(self) -> None:
        """Write the index and ``metadata.yaml``, then the mcap CRCs (idempotent).

        rosbags writes every CRC of an mcap file as 0; :func:`~ppf_tma.bag.integrity.seal_files`
        fills in the chunk, data section and summary CRCs, so a damaged chunk is found on read.
        """
        if self._open:
            self._open = False
            self._writer.close()
            seal_files(self.storage, sorted(self.path.glob(f"*{_SUFFIXES[self.storage]}")))

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> type name of the topics added so far."""
        return dict(self._types)

    def add_topic(
        self,
        topic: str,
        msgtype: str,
        qos: Sequence[Qos] = (),
        type_hash: str | None = None,
    ) -> None:
        """Register a topic (once; adding it again with the same type does nothing).

        :param topic: topic name.
        :param msgtype: standard type name, ``pkg/msg/Name``.
        :param qos: offered QoS profiles (default: one reliable, volatile, depth 10).
        :param type_hash: the publisher's RIHS01 hash (default: computed from the definition).
        :raises BagError: unknown type, or the topic already has another type.
        """
        if topic in self._types:
            if self._types[topic] != msgtype:
                raise BagError(f"{topic}: type {msgtype} differs from {self._types[topic]}")
            return
        store = typestore()
        if not is_complete(store, msgtype) and msgtype not in add_types_from_share([msgtype]):
            raise BagError(f"{topic}: unknown message type {msgtype} (no definition found)")
        text, rihs01 = definition(msgtype, store)
        self._conns[topic] = self._writer.add_connection(
            topic,
            msgtype,
            msgdef=text,
            rihs01=type_hash or rihs01,
            offered_qos_profiles=list(qos) or [qos_profile()],
        )
        self._types[topic] = msgtype

    def write(self, topic: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """Append one raw CDR message.

        :param topic: a topic added with :meth:`add_topic`.
        :param stamp_ns: the bag timestamp, ns.
        :param data: CDR-serialised message (with the 4-byte encapsulation header).
        """
        self._writer.write(self._conns[topic], int(stamp_ns), data)
        self.count += 1

    def write_message(self, topic: str, stamp_ns: int, message: object) -> None:
        """Serialise a typestore message object and append it.

        The CDR is padded with zeros to a multiple of 4 bytes, as ``rmw_fastrtps`` pads what
        an rclpy publisher sends, so the bag holds the very bytes a live recording holds.

        :param topic: a topic added with :meth:`add_topic`.
        :param stamp_ns: the bag timestamp, ns.
        :param message: an instance of the typestore class of the topic's type.
        """
        self.write(topic, stamp_ns, serialize(message, self._types[topic]))
