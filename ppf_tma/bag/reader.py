"""Open a ROS 2 bag (mcap or sqlite3) with rosbags; every failure becomes one :class:`BagError`.

A bag is a rosbag2 directory (``metadata.yaml`` + storage files) or a single ``.mcap`` /
``.db3`` file.  Messages come out in timestamp order (ties in recording order), as raw CDR
bytes or decoded with the shared typestore.
"""

from __future__ import annotations

from collections.abc import Collection, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.interfaces import Connection, ConnectionExtRosbag2, Qos
from rosbags.rosbag2 import Reader
from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError

from ppf_tma.bag.errors import BagError, one_line
from ppf_tma.bag.integrity import check_files
from ppf_tma.bag.typestore import add_types_from_definition, typestore
from ppf_tma.core.closing import OpensOnEnter

STORAGES = ("mcap", "sqlite3")
_SUFFIX_STORAGE = {".mcap": "mcap", ".db3": "sqlite3"}


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag.

    :param name: topic name, e.g. ``/bearing``.
    :param msgtype: type name, e.g. ``ppf_tma_msgs/msg/Bearing``.
    :param count: number of messages.
    :param definition: the embedded message definition ('' if the bag has none).
    :param qos: the offered QoS profiles recorded with the topic.
    :param type_hash: the recorded RIHS01 type hash ('' if none).
    """

    name: str
    msgtype: str
    count: int
    definition: str
    qos: tuple[Qos, ...]
    type_hash: str


def storage_of(path: Path) -> str:
    """The storage id of a bag: from ``metadata.yaml``, or from a bare file's suffix.

    :param path: bag directory or file.
    :returns: ``mcap`` or ``sqlite3``.
    :raises BagError: missing bag, unreadable metadata or unknown storage.
    """
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if path.is_file():
        storage = _SUFFIX_STORAGE.get(path.suffix)
        if storage is None:
            raise BagError(f"{path}: unknown storage format {path.suffix!r} (mcap, sqlite3)")
        return storage
    meta = read_metadata(path)
    storage = str(meta.get("storage_identifier", ""))
    if storage not in STORAGES:
        raise BagError(f"{path}: unknown storage format {storage!r} (supported: mcap, sqlite3)")
    return storage


def read_metadata(path: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a bag directory's ``metadata.yaml``.

    :param path: bag directory.
    :returns: the mapping.
    :raises BagError: file missing, not YAML, or without that key.
    """
    meta = path / "metadata.yaml"
    if not meta.is_file():
        raise BagError(f"{path}: not a ROS 2 bag (no metadata.yaml)")
    try:
        data = YAML(typ="safe").load(meta.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, YAMLError) as exc:
        raise BagError(f"{meta}: unreadable metadata ({one_line(exc)})") from None
    info = data.get("rosbag2_bagfile_information") if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{meta}: not rosbag2 metadata (no rosbag2_bagfile_information)")
    return info


@contextmanager
def corrupt_as_bag_error(path: Path, what: str) -> Iterator[None]:
    """Turn the exceptions of a damaged bag into one :class:`BagError` line.

    Only rosbags calls run inside it.  A damaged bag makes rosbags and the libraries under it
    (apsw, zstd, struct, the CDR deserialiser) raise almost any exception type
    (``OverflowError``, ``ZstdError``, ``KeyError``, …), so every ``Exception`` is caught.

    :param path: the bag, named in the message.
    :param what: what was being done (``opening``, ``reading``, …).
    """
    try:
        yield
    except BagError:
        raise
    except Exception as exc:  # rosbags, apsw, zstd, struct, … on damaged data
        text = one_line(exc) or type(exc).__name__
        raise BagError(f"{path}: truncated or corrupt bag ({what}: {text})") from None


class BagReader(OpensOnEnter):
    """A bag opened for reading; use as a context manager.

    Opening checks the storage files first (:mod:`ppf_tma.bag.integrity`): always what is
    cheap (an mcap file's summary CRC), and with *verify* everything (every mcap chunk's CRC,
    the data section CRC; sqlite3's ``PRAGMA integrity_check``).

    :param path: bag directory or ``.mcap`` / ``.db3`` file.
    :param verify: check every storage file in full before reading.
    """

    def __init__(self, path: str | Path, verify: bool = False) -> None:
        self.path = Path(path)
        self.storage = storage_of(self.path)
        self.verify = verify
        self.integrity: list[str] = []
        """What opening verified: one line per storage file."""
        self._reader: Reader | None = None

    def open(self) -> None:
        """Check the storage files, then open them (reads the index and the definitions)."""
        self.integrity = check_files(self.storage, self.files(), self.verify)
        with corrupt_as_bag_error(self.path, "opening"):
            reader = Reader(self.path)
            reader.open()
        self._reader = reader

    def close(self) -> None:
        """Close the bag (idempotent)."""
        reader, self._reader = self._reader, None
        if reader is not None and reader.is_open:
            with corrupt_as_bag_error(self.path, "closing"):
                reader.close()

    @property
    def reader(self) -> Reader:
        """The open rosbags reader."""
        if self._reader is None:
            raise BagError(f"{self.path}: bag is not open")
        return self._reader

    @property
    def start_ns(self) -> int:
        """Timestamp of the first message, ns (0 for an empty bag)."""
        return self.reader.start_time if self.reader.message_count else 0

    @property
    def end_ns(self) -> int:
        """Timestamp of the last message, ns (0 for an empty bag)."""
        return self.reader.end_time - 1 if self.reader.message_count else 0

    @property
    def message_count(self) -> int:
        """Number of messages."""
        return int(self.reader.message_count)

    def files(self) -> list[Path]:
        """The storage files of the bag."""
        if self.path.is_file():
            return [self.path]
        meta = read_metadata(self.path)
        return [self.path / Path(str(p)).name for p in meta.get("relative_file_paths", [])]

    def topics(self) -> dict[str, TopicInfo]:
        """Topic name -> :class:`TopicInfo`, in the order of the bag."""
        out: dict[str, TopicInfo] = {}
        for c in self.reader.connections:
            ext = c.ext
            qos = tuple(ext.offered_qos_profiles) if isinstance(ext, ConnectionExtRosbag2) else ()
            old = out.get(c.topic)
            count = c.msgcount + (old.count if old else 0)
            out[c.topic] = TopicInfo(c.topic, c.msgtype, count, c.msgdef.data, qos, c.digest)
        return out

    def _connections(self, topics: Collection[str] | None) -> list[Connection]:
        conns = self.reader.connections
        return [c for c in conns if topics is None or c.topic in topics]

    def raw_messages(
        self, topics: Collection[str] | None = None, start_ns: int | None = None
    ) -> Iterator[tuple[str, str, int, bytes]]:
        """Raw messages ``(topic, msgtype, timestamp_ns, cdr_bytes)`` in timestamp order.

        :param topics: only these topics (default: all).
        :param start_ns: only messages at or after this bag time.
        """
        conns = self._connections(topics)
        if not conns:
            return
        with corrupt_as_bag_error(self.path, "reading"):
            for conn, stamp, data in self.reader.messages(conns, start=start_ns):
                yield conn.topic, conn.msgtype, int(stamp), bytes(data)

    def decodable(self, topic: TopicInfo) -> bool:
        """Whether the typestore knows *topic*'s type (after adding its embedded definition)."""
        return add_types_from_definition(topic.msgtype, topic.definition, typestore())

    def messages(self, topics: Collection[str] | None = None) -> Iterator[tuple[str, int, object]]:
        """Decoded messages ``(topic, timestamp_ns, message)`` in timestamp order.

        :param topics: only these topics (default: all); their types must be decodable.
        """
        store = typestore()
        for info in self.topics().values():
            if (topics is None or info.name in topics) and not self.decodable(info):
                raise BagError(f"{self.path}: topic {info.name} has unknown type {info.msgtype}")
        for topic, msgtype, stamp, data in self.raw_messages(topics):
            with corrupt_as_bag_error(self.path, f"decoding {msgtype} on {topic}"):
                msg = store.deserialize_cdr(data, msgtype)
            yield topic, stamp, msg


def read_raw(path: str | Path) -> dict[str, list[tuple[int, bytes]]]:
    """Every message of a bag: topic -> ``[(timestamp_ns, cdr_bytes), …]`` in bag order.

    :param path: the bag.
    """
    out: dict[str, list[tuple[int, bytes]]] = {}
    with BagReader(path) as bag:
        for topic in bag.topics():
            out[topic] = []
        for topic, _, stamp, data in bag.raw_messages():
            out[topic].append((stamp, data))
    return out
