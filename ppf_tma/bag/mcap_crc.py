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
against the chunk index; decompression and CRC by the ``mcap`` library's validating reader;
size; the message index records after it against the chunk's messages), then the data section
CRC, which covers the remaining records.  Any damage is one
:class:`~ppf_tma.bag.errors.BagError` line that names the file and the chunk.

What the ``mcap`` library (1.6.0) does and does not do: its readers validate a chunk's CRC
(``validate_crcs=True``, :func:`mcap.stream_reader.get_chunk_data_stream`, which
:func:`_library_chunk` calls once per chunk) and, when streaming a whole file, the data
section CRC; no reader checks the footer's summary CRC, and nothing writes CRCs into a file
that another writer left without them, so :func:`check_summary` and :func:`seal` are ours.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Chunk as LibraryChunk
from mcap.stream_reader import CRCValidationError, StreamReader, get_chunk_data_stream

from ppf_tma.bag.mcap_layout import (
    COMPRESSIONS,
    OP_CHUNK,
    OP_DATA_END,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    PREFIX,
    Chunk,
    ChunkIndex,
    Cursor,
    Layout,
    Record,
    crc32,
    decompress,
    mapped,
    parse,
    read_chunk,
    read_summary,
    records_between,
    split_fields,
    summary_crc_range,
    walk_data,
)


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
    read_summary(layout)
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
    for rec in records_between(raw, 0, len(raw), stop_at_data_end=False):
        if rec.opcode == OP_MESSAGE:
            if rec.end - rec.body < 22:
                raise ValueError(f"message record at offset {rec.offset} is too short")
            channel, _, log_time = struct.unpack_from("<HIQ", raw, rec.body)
            out.setdefault(channel, []).append((log_time, rec.offset))
    return {c: sorted(v) for c, v in out.items()}


def _library_chunk(layout: Layout, rec: Record) -> LibraryChunk:
    """The chunk record as the ``mcap`` library reads it (from this record's bytes only; the
    library's reader reads on to a footer, so only its first record is taken)."""
    data = io.BytesIO(bytes(layout.data[rec.offset : rec.end]))
    record = next(iter(StreamReader(data, skip_magic=True, emit_chunks=True).records))
    if not isinstance(record, LibraryChunk):
        raise ValueError(f"not a chunk record ({type(record).__name__})")
    return record


def _check_chunk(layout: Layout, rec: Record) -> tuple[bool, dict[int, list[tuple[int, int]]]]:
    """Check one chunk; whether it had a CRC, and its messages by channel.

    The header is compared with the chunk index first (by our parser); the library then
    decompresses the chunk and validates its CRC, and the size is checked.

    :raises ValueError: naming what is wrong with it.
    """
    chunk = read_chunk(layout, rec)
    _check_header(chunk, rec, layout.chunk_index.get(rec.offset))
    if chunk.compression not in COMPRESSIONS:  # the library would take it as uncompressed
        raise ValueError(f"unknown compression {chunk.compression!r}")
    try:
        library_chunk = _library_chunk(layout, rec)
    except Exception as exc:  # whatever the library raises on a record it cannot parse
        raise ValueError(f"the mcap library cannot read it ({exc})") from None
    try:
        stream, size = get_chunk_data_stream(library_chunk, validate_crc=True)
        raw = stream.read(size)
    except CRCValidationError as exc:
        raise ValueError(
            f"CRC mismatch (stored {exc.expected:#010x}, computed {exc.actual:#010x})"
        ) from None
    except Exception as exc:  # zstandard.ZstdError, lz4's RuntimeError, mcap's EndOfFile, …
        raise ValueError(f"{chunk.compression} data does not decompress ({exc})") from None
    if len(raw) != chunk.uncompressed_size:
        raise ValueError(
            f"{len(raw)} bytes after decompression, header says {chunk.uncompressed_size}"
        )
    return bool(chunk.crc), _messages(raw)


def _check_message_index(
    layout: Layout, rec: Record, messages: dict[int, list[tuple[int, int]]]
) -> None:
    """Compare a message index record with the messages of the chunk before it."""
    cur = Cursor(layout.data, rec.body, rec.end)
    channel = cur.u16()
    entries = sorted(struct.unpack("<QQ", e) for e in split_fields(cur.take(cur.u32()), 16))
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
