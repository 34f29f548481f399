"""The record layout of an mcap file, read without rosbags: the records of the data and
summary sections, the chunk index, a chunk's header and its decompressed records.  Used by
:mod:`ppf_tma.bag.mcap_crc` to write and check the CRCs; any damage found while parsing is
one :class:`~ppf_tma.bag.errors.BagError` line that names the file.
"""

from __future__ import annotations

import mmap
import struct
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import lz4.frame
import zstandard

from ppf_tma.bag.errors import BagError

Buffer = bytes | bytearray | mmap.mmap
MAGIC = b"\x89MCAP0\r\n"
OP_FOOTER, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX = 0x02, 0x04, 0x05, 0x06, 0x07
OP_CHUNK_INDEX, OP_DATA_END = 0x08, 0x0F
#: opcode (1) + record length (8): the prefix of every record.
PREFIX = 9
#: The footer record: prefix + summary_start (8) + summary_offset_start (8) + summary_crc (4).
FOOTER_SIZE = PREFIX + 20
_CHUNK_HEAD = struct.Struct("<QQQI")  # message start/end time, uncompressed size, CRC
_DECOMPRESS: dict[str, Callable[[bytes, int], bytes]] = {
    "": lambda data, _: bytes(data),
    "zstd": lambda data, size: zstandard.ZstdDecompressor().decompress(data, max_output_size=size),
    "lz4": lambda data, _: bytes(lz4.frame.decompress(data)),
}
COMPRESSIONS = frozenset(_DECOMPRESS)
"""The chunk compressions of the mcap format (``""`` is none)."""


def damaged(path: Path, text: str) -> BagError:
    """The one-line error of a damaged file: ``<file>: corrupt bag: <text>``."""
    return BagError(f"{path}: corrupt bag: {text}")


class Cursor:
    """Little-endian reads from a byte range; running past its end is a :class:`ValueError`."""

    def __init__(self, data: Buffer, start: int, end: int) -> None:
        self.data, self.pos, self.end = data, start, end

    def take(self, size: int) -> bytes:
        if size < 0 or self.pos + size > self.end:
            raise ValueError(f"field at offset {self.pos} runs past its record")
        out = bytes(self.data[self.pos : self.pos + size])
        self.pos += size
        return out

    def u16(self) -> int:
        return int(struct.unpack("<H", self.take(2))[0])

    def u32(self) -> int:
        return int(struct.unpack("<I", self.take(4))[0])

    def u64(self) -> int:
        return int(struct.unpack("<Q", self.take(8))[0])

    def string(self) -> str:
        return self.take(self.u32()).decode("utf-8")


@dataclass(frozen=True)
class Record:
    """One record of the file.

    :param offset: offset of its opcode byte.
    :param opcode: the record type.
    :param end: offset just past it.
    """

    offset: int
    opcode: int
    end: int

    @property
    def body(self) -> int:
        """Offset of the record's content (after opcode and length)."""
        return self.offset + PREFIX


@dataclass(frozen=True)
class ChunkIndex:
    """A chunk as the summary describes it.

    :param start_ns: earliest message log time.
    :param end_ns: latest message log time.
    :param length: length of the chunk record, bytes.
    :param channels: ids of the channels that have messages in the chunk.
    :param compression: compression name.
    :param compressed_size: bytes of compressed data.
    :param uncompressed_size: bytes after decompression.
    """

    start_ns: int
    end_ns: int
    length: int
    channels: tuple[int, ...]
    compression: str
    compressed_size: int
    uncompressed_size: int


@dataclass
class Layout:
    """Where everything is in an mcap file.

    :param path: the file.
    :param data: its bytes (or a read-only memory map of it).
    :param records: the data section's records, in file order (``DataEnd`` last, if any;
        filled by :func:`walk_data`).
    :param summary_start: offset of the summary section (0: none).
    :param summary_offset_start: offset of the summary offset section (0: none).
    :param topics: channel id -> topic name.
    :param chunk_index: chunk offset -> its entry in the summary.
    """

    path: Path
    data: Buffer
    summary_start: int
    summary_offset_start: int
    records: list[Record] = field(default_factory=list)
    topics: dict[int, str] = field(default_factory=dict)
    chunk_index: dict[int, ChunkIndex] = field(default_factory=dict)

    @property
    def footer(self) -> int:
        """Offset of the footer record."""
        return len(self.data) - len(MAGIC) - FOOTER_SIZE

    @property
    def chunks(self) -> list[Record]:
        """The chunk records, in file order."""
        return [r for r in self.records if r.opcode == OP_CHUNK]

    @property
    def data_end(self) -> Record | None:
        """The ``DataEnd`` record (None in a file that has none)."""
        last = self.records[-1] if self.records else None
        return last if last is not None and last.opcode == OP_DATA_END else None

    def error(self, text: str) -> BagError:
        """A one-line error naming the file (:func:`damaged`)."""
        return damaged(self.path, text)


def records_between(data: Buffer, start: int, end: int, stop_at_data_end: bool) -> list[Record]:
    """The records between *start* and *end*; a length that overruns *end* is a ValueError."""
    out: list[Record] = []
    pos = start
    while pos < end:
        if pos + PREFIX > end:
            raise ValueError(f"record at offset {pos} is cut off")
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if length > end - pos - PREFIX:
            raise ValueError(
                f"record at offset {pos} (opcode {data[pos]:#04x}) overruns "
                f"its section ({length} bytes)"
            )
        out.append(Record(pos, data[pos], pos + PREFIX + length))
        pos += PREFIX + length
        if stop_at_data_end and out[-1].opcode == OP_DATA_END:
            break
    return out


def parse(path: Path, data: Buffer) -> Layout:
    """The magic and the footer of an mcap file.

    :param path: the file (named in errors).
    :param data: its bytes.
    :raises BagError: bad magic or footer.
    """
    if len(data) < 2 * len(MAGIC) + FOOTER_SIZE or data[: len(MAGIC)] != MAGIC:
        raise damaged(path, "not an mcap file (bad leading magic or too short)")
    if data[-len(MAGIC) :] != MAGIC:
        raise damaged(path, "truncated mcap file (no trailing magic)")
    footer = len(data) - len(MAGIC) - FOOTER_SIZE
    if data[footer] != OP_FOOTER:
        raise damaged(path, f"damaged footer (opcode {data[footer]:#04x} at offset {footer})")
    summary_start, summary_offset_start = struct.unpack_from("<QQ", data, footer + PREFIX)
    data_stop = summary_start if summary_start else footer
    if not len(MAGIC) <= data_stop <= footer:
        raise damaged(path, f"damaged footer (summary start {summary_start})")
    return Layout(path, data, summary_start, summary_offset_start)


def walk_data(layout: Layout) -> None:
    """Fill ``layout.records`` with the records of the data section.

    :raises BagError: when a record's length overruns the section.
    """
    stop = layout.summary_start or layout.footer
    try:
        layout.records = records_between(layout.data, len(MAGIC), stop, stop_at_data_end=True)
    except ValueError as exc:
        raise layout.error(f"damaged data section ({exc})") from None


@contextmanager
def mapped(path: Path) -> Iterator[Buffer]:
    """The bytes of *path* as a read-only memory map (pages are read when touched).

    :raises BagError: when it cannot be read or is empty.
    """
    try:
        with path.open("rb") as f:
            m = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    except ValueError:  # mmap of an empty file
        raise damaged(path, "not an mcap file (empty)") from None
    except OSError as exc:
        raise BagError(f"{path}: cannot read ({exc.strerror or exc})") from None
    with m:
        yield m


def crc32(data: Buffer, start: int, stop: int, block: int = 1 << 20) -> int:
    """CRC-32 of ``data[start:stop]``, a block at a time (a memory map is not copied whole)."""
    crc = 0
    for pos in range(start, stop, block):
        crc = zlib.crc32(data[pos : min(pos + block, stop)], crc)
    return crc


def summary_crc_range(layout: Layout) -> tuple[int, int]:
    """The bytes the footer's summary CRC covers: summary start .. ``summary_offset_start``."""
    start = layout.summary_start or layout.footer
    return start, layout.footer + PREFIX + 16


def read_summary(layout: Layout) -> None:
    """Fill the topics and the chunk index from the summary section."""
    if not layout.summary_start:
        return
    try:
        for rec in records_between(layout.data, layout.summary_start, layout.footer, False):
            cur = Cursor(layout.data, rec.body, rec.end)
            if rec.opcode == OP_CHANNEL:
                cid = cur.u16()
                cur.u16()
                layout.topics[cid] = cur.string()
            elif rec.opcode == OP_CHUNK_INDEX:
                offset, entry = _chunk_index_entry(cur)
                layout.chunk_index[offset] = entry
    except (ValueError, UnicodeDecodeError) as exc:
        raise layout.error(f"damaged summary ({exc})") from None


def _chunk_index_entry(cur: Cursor) -> tuple[int, ChunkIndex]:
    start_ns, end_ns, offset, length = cur.u64(), cur.u64(), cur.u64(), cur.u64()
    index_bytes = cur.u32()
    channels = tuple(
        struct.unpack_from("<H", entry)[0] for entry in split_fields(cur.take(index_bytes), 10)
    )
    cur.u64()  # message_index_length
    compression = cur.string()
    compressed, uncompressed = cur.u64(), cur.u64()
    entry = ChunkIndex(start_ns, end_ns, length, channels, compression, compressed, uncompressed)
    return offset, entry


def split_fields(data: bytes, size: int) -> list[bytes]:
    if len(data) % size:
        raise ValueError(f"array of {len(data)} bytes is not a multiple of {size}")
    return [data[i : i + size] for i in range(0, len(data), size)]


@dataclass(frozen=True)
class Chunk:
    """A chunk record's header and compressed data.

    :param start_ns: earliest message log time.
    :param end_ns: latest message log time.
    :param uncompressed_size: bytes after decompression.
    :param crc: the stored CRC-32 of the uncompressed records (0: none).
    :param crc_offset: file offset of that CRC field.
    :param compression: compression name.
    :param compressed: the compressed bytes.
    """

    start_ns: int
    end_ns: int
    uncompressed_size: int
    crc: int
    crc_offset: int
    compression: str
    compressed: bytes


def read_chunk(layout: Layout, rec: Record) -> Chunk:
    """The header and data of a chunk record.

    :raises ValueError: when its fields run past the record.
    """
    cur = Cursor(layout.data, rec.body, rec.end)
    start_ns, end_ns, size, crc = _CHUNK_HEAD.unpack(cur.take(_CHUNK_HEAD.size))
    compression = cur.string()
    compressed = cur.take(cur.u64())
    return Chunk(start_ns, end_ns, size, crc, rec.body + 24, compression, compressed)


def decompress(chunk: Chunk) -> bytes:
    """The chunk's records, uncompressed.

    :raises ValueError: unknown compression, undecodable data or a size mismatch.
    """
    if chunk.compression not in _DECOMPRESS:
        raise ValueError(f"unknown compression {chunk.compression!r}")
    try:
        raw = _DECOMPRESS[chunk.compression](chunk.compressed, chunk.uncompressed_size)
    except Exception as exc:  # zstandard.ZstdError, lz4's RuntimeError, MemoryError, …
        raise ValueError(f"{chunk.compression} data does not decompress ({exc})") from None
    if len(raw) != chunk.uncompressed_size:
        raise ValueError(
            f"{len(raw)} bytes after decompression, header says {chunk.uncompressed_size}"
        )
    return raw
