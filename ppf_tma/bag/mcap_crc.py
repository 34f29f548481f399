"""The CRCs of an mcap file: write them into a closed file (:func:`seal`), check them
(:func:`verify`).

rosbags writes every CRC of the mcap format as 0 ("not available"), so a damaged chunk goes
unnoticed unless zstd or the CDR decoder happens to trip over it.  The format has three:

* each **chunk**'s ``uncompressed_crc``: CRC-32 of the chunk's records before compression;
* the **data section** CRC in the ``DataEnd`` record: CRC-32 of every byte from the leading
  magic up to that record (chunk headers, message indexes, the header and metadata records);
* the **summary** CRC in the footer: CRC-32 from the start of the summary section through the
  footer's ``summary_offset_start`` field (schemas, channels, chunk indexes, statistics).

All three fields have a fixed width, so :func:`seal` patches them in place: the layout and
every message stay byte for byte what rosbags wrote.  :func:`verify` checks the file the way
it is read: the summary first (whose chunk index is then trusted), then each chunk (its header
against the chunk index, decompression, size, CRC, the message index records after it against
the chunk's messages), then the data section CRC, which covers the remaining records.  Any
damage is one :class:`~ppf_tma.bag.errors.BagError` line that names the file and the chunk.
"""

from __future__ import annotations

import mmap
import os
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


def damaged(path: Path, text: str) -> BagError:
    """The one-line error of a damaged file: ``<file>: corrupt bag: <text>``."""
    return BagError(f"{path}: corrupt bag: {text}")


class _Cursor:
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


def _records(data: Buffer, start: int, end: int, stop_at_data_end: bool) -> list[Record]:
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
        layout.records = _records(layout.data, len(MAGIC), stop, stop_at_data_end=True)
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


def _read_summary(layout: Layout) -> None:
    """Fill the topics and the chunk index from the summary section."""
    if not layout.summary_start:
        return
    try:
        for rec in _records(layout.data, layout.summary_start, layout.footer, False):
            cur = _Cursor(layout.data, rec.body, rec.end)
            if rec.opcode == OP_CHANNEL:
                cid = cur.u16()
                cur.u16()
                layout.topics[cid] = cur.string()
            elif rec.opcode == OP_CHUNK_INDEX:
                offset, entry = _chunk_index_entry(cur)
                layout.chunk_index[offset] = entry
    except (ValueError, UnicodeDecodeError) as exc:
        raise layout.error(f"damaged summary ({exc})") from None


def _chunk_index_entry(cur: _Cursor) -> tuple[int, ChunkIndex]:
    start_ns, end_ns, offset, length = cur.u64(), cur.u64(), cur.u64(), cur.u64()
    index_bytes = cur.u32()
    channels = tuple(
        struct.unpack_from("<H", entry)[0] for entry in _split(cur.take(index_bytes), 10)
    )
    cur.u64()  # message_index_length
    compression = cur.string()
    compressed, uncompressed = cur.u64(), cur.u64()
    entry = ChunkIndex(start_ns, end_ns, length, channels, compression, compressed, uncompressed)
    return offset, entry


def _split(data: bytes, size: int) -> list[bytes]:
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
    cur = _Cursor(layout.data, rec.body, rec.end)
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


def seal(path: str | Path) -> int:
    """Write the chunk, data section and summary CRCs into a closed mcap file, in place.

    :param path: the ``.mcap`` file (rewritten through a temporary file and a rename).
    :returns: the number of chunks.
    :raises BagError: when the file is not a well-formed mcap file.
    """
    path = Path(path)
    data = bytearray(path.read_bytes())
    layout = parse(path, bytes(data))
    walk_data(layout)
    chunks = layout.chunks
    for rec in chunks:
        try:
            chunk = read_chunk(layout, rec)
            raw = decompress(chunk)
        except ValueError as exc:
            raise layout.error(f"cannot seal chunk at offset {rec.offset} ({exc})") from None
        struct.pack_into("<I", data, chunk.crc_offset, zlib.crc32(raw))
    end = layout.data_end
    if end is not None:
        struct.pack_into("<I", data, end.body, crc32(data, 0, end.offset))
    start, stop = summary_crc_range(layout)
    struct.pack_into("<I", data, layout.footer + PREFIX + 16, crc32(data, start, stop))
    tmp = path.with_name(path.name + ".crc-tmp")
    tmp.write_bytes(bytes(data))
    os.replace(tmp, path)
    return len(chunks)


@dataclass(frozen=True)
class Verified:
    """What :func:`verify` checked.

    :param chunks: chunks in the file.
    :param chunks_with_crc: chunks that carry a CRC (the others were only decompressed).
    :param data_crc: whether the data section CRC was present (and so verified).
    :param summary_crc: whether the summary CRC was present (and so verified).
    :param full: whether the chunks and the data section were checked (False: the summary).
    """

    chunks: int
    chunks_with_crc: int
    data_crc: bool
    summary_crc: bool
    full: bool = True

    @property
    def complete(self) -> bool:
        """Whether every CRC the format offers was there and matched."""
        return self.chunks_with_crc == self.chunks and self.data_crc and self.summary_crc

    def describe(self) -> str:
        """One line: what was verified and what could not be."""
        if not self.full:
            return "summary CRC ok" if self.summary_crc else "no summary CRC"
        done = [f"{self.chunks_with_crc} of {self.chunks} chunk CRCs"]
        done.append("data section CRC" if self.data_crc else "no data section CRC")
        done.append("summary CRC" if self.summary_crc else "no summary CRC")
        head = "ok" if self.complete else "ok, partly unverifiable (written without CRCs)"
        return f"{head}: {', '.join(done)}"


def check_summary(layout: Layout) -> bool:
    """Check the footer's summary CRC and read the summary.

    :returns: whether the file has a summary CRC.
    :raises BagError: on a mismatch or a damaged summary.
    """
    stored = struct.unpack_from("<I", layout.data, layout.footer + PREFIX + 16)[0]
    if stored:
        start, stop = summary_crc_range(layout)
        computed = crc32(layout.data, start, stop)
        if computed != stored:
            raise layout.error(
                f"summary is damaged (bytes {start}-{stop}: CRC mismatch, stored "
                f"{stored:#010x}, computed {computed:#010x})"
            )
    _read_summary(layout)
    return bool(stored)


def _chunk_name(layout: Layout, rec: Record, number: int, total: int) -> str:
    entry = layout.chunk_index.get(rec.offset)
    if entry is not None:
        topics = sorted({layout.topics.get(c, f"channel {c}") for c in entry.channels})
        span = f"bag time {_stamp(entry.start_ns)}-{_stamp(entry.end_ns)}"
    else:
        topics, span = [], "not in the chunk index"
    what = ", ".join(topics) or "no topics"
    return f"chunk {number} of {total} (offset {rec.offset}, {what}; {span})"


def _stamp(ns: int) -> str:
    sec, frac = divmod(ns, 1_000_000_000)
    return f"{sec}.{frac:09d}"


def _check_header(chunk: Chunk, rec: Record, entry: ChunkIndex | None) -> None:
    """Compare a chunk's header with its chunk index entry (the summary is CRC-checked)."""
    if entry is None:
        return
    pairs = {
        "record length": (rec.end - rec.offset, entry.length),
        "message start time": (chunk.start_ns, entry.start_ns),
        "message end time": (chunk.end_ns, entry.end_ns),
        "compression": (chunk.compression, entry.compression),
        "compressed size": (len(chunk.compressed), entry.compressed_size),
        "uncompressed size": (chunk.uncompressed_size, entry.uncompressed_size),
    }
    for name, (have, want) in pairs.items():
        if have != want:
            raise ValueError(f"header field {name} is {have!r}, the chunk index says {want!r}")


def _messages(raw: bytes) -> dict[int, list[tuple[int, int]]]:
    """Channel id -> sorted ``(log_time, offset)`` of the message records of a chunk."""
    out: dict[int, list[tuple[int, int]]] = {}
    for rec in _records(raw, 0, len(raw), stop_at_data_end=False):
        if rec.opcode == OP_MESSAGE:
            if rec.end - rec.body < 22:
                raise ValueError(f"message record at offset {rec.offset} is too short")
            channel, _, log_time = struct.unpack_from("<HIQ", raw, rec.body)
            out.setdefault(channel, []).append((log_time, rec.offset))
    return {c: sorted(v) for c, v in out.items()}


def _check_chunk(layout: Layout, rec: Record) -> tuple[bool, dict[int, list[tuple[int, int]]]]:
    """Check one chunk; whether it had a CRC, and its messages by channel.

    :raises ValueError: naming what is wrong with it.
    """
    chunk = read_chunk(layout, rec)
    _check_header(chunk, rec, layout.chunk_index.get(rec.offset))
    raw = decompress(chunk)
    if chunk.crc:
        computed = zlib.crc32(raw)
        if computed != chunk.crc:
            raise ValueError(f"CRC mismatch (stored {chunk.crc:#010x}, computed {computed:#010x})")
    return bool(chunk.crc), _messages(raw)


def _check_message_index(
    layout: Layout, rec: Record, messages: dict[int, list[tuple[int, int]]]
) -> None:
    """Compare a message index record with the messages of the chunk before it."""
    cur = _Cursor(layout.data, rec.body, rec.end)
    channel = cur.u16()
    entries = sorted(struct.unpack("<QQ", e) for e in _split(cur.take(cur.u32()), 16))
    if entries != messages.get(channel, []):
        topic = layout.topics.get(channel, f"channel {channel}")
        raise ValueError(
            f"its message index for {topic} (offset {rec.offset}) does not match its messages"
        )


def _check_data_crc(layout: Layout) -> bool:
    end = layout.data_end
    stored = struct.unpack_from("<I", layout.data, end.body)[0] if end else 0
    if not stored or end is None:
        return False
    computed = crc32(layout.data, 0, end.offset)
    if computed != stored:
        others = [
            f"{r.opcode:#04x} at {r.offset}"
            for r in layout.records
            if r.opcode not in (OP_CHUNK, OP_MESSAGE_INDEX, OP_DATA_END)
        ]
        raise layout.error(
            "data section is damaged outside the chunks and their message indexes, in one of "
            f"the records {', '.join(others) or '(none)'} (CRC mismatch, stored "
            f"{stored:#010x}, computed {computed:#010x})"
        )
    return True


def verify(path: str | Path, full: bool = True) -> Verified:
    """Check an mcap file's framing and CRCs; with *full*, every chunk too.

    :param path: the ``.mcap`` file.
    :param full: check the chunks and the data section (False: the summary only, cheap).
    :returns: what was checked.
    :raises BagError: one line naming the file and the damaged chunk or section.
    """
    path = Path(path)
    with mapped(path) as data:
        layout = parse(path, data)
        summary_crc = check_summary(layout)
        if not full:
            return Verified(len(layout.chunk_index), 0, False, summary_crc, full=False)
        walk_data(layout)
        return _verify_data(layout, summary_crc)


def _verify_data(layout: Layout, summary_crc: bool) -> Verified:
    """The full check of :func:`verify`, after the summary's."""
    chunks = layout.chunks
    with_crc = 0
    messages: dict[int, list[tuple[int, int]]] = {}
    number = 0
    for rec in layout.records:
        try:
            if rec.opcode == OP_CHUNK:
                number += 1
                had_crc, messages = _check_chunk(layout, rec)
                with_crc += had_crc
            elif rec.opcode == OP_MESSAGE_INDEX and number:
                _check_message_index(layout, rec, messages)
        except (ValueError, UnicodeDecodeError) as exc:
            name = _chunk_name(layout, chunks[number - 1], number, len(chunks))
            raise layout.error(f"{name} is damaged: {exc}") from None
    return Verified(len(chunks), with_crc, _check_data_crc(layout), summary_crc)
