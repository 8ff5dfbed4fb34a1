"""A lean MCAP writer for the recorder's hot path (the ``mcap`` package's writer costs ~10 us a message in Python).

Message records go straight into a bytearray with one ``struct.pack``, with their message-index entries in lists;
everything else (header, schemas, channels, chunk and message indexes, statistics, summary offsets, footer with its
CRC) is written with the ``mcap`` package's own record classes, so the file is what its writer would make, except
that schemas and channels sit in the data section before the chunks that use them (the specification allows both)
and each chunk is closed when its owner says (:meth:`flush`) or when it holds ``chunk_size`` bytes. Chunks are zstd-
compressed at ``level`` and carry their CRC. The tests read these files with the ``mcap`` reader and the official
TypeScript one (scripts/check_mcap_ts).

Channels registered ``apart`` (the raw MAVLink channels: binary, mostly random bytes) have chunks of their own: at
each close the chunk of the other channels is written first, then theirs. zstd codes a chunk's literals with one
Huffman table, and random bytes in it spread that table thin for the JSON text (about 700 bytes a chunk at PX4
rates, against some 170 bytes for the second chunk's framing and index). Messages stay in log-time order through
the file: a message on another channel after one apart closes both chunks first.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict, deque
from collections.abc import Callable
from typing import IO

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
_MSG = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time
_MSG_FIXED = 2 + 4 + 8 + 8
_CHUNK_HEAD = struct.Struct("<BQQQQI")  # opcode, length, start, end, uncompressed size, uncompressed crc
# zstd sizes its match tables by the input: above 256 KiB level 9 takes a 5.8 MB context, which the allocator keeps
# or returns from one chunk to the next (the SITL's truth.mcap, 256 KiB chunks: RSS swung by 5-6 MB over a soak).
# The parameters are fixed for inputs of at most this size, so the context stays about 1 MB whatever the chunk.
ZSTD_SOURCE_CAP = 128 * 1024
# The summary's chunk index records are held until the file ends (about 100 bytes a chunk, and the SITL's truth.mcap
# closes two chunks a second: 1.4 MB over a two-hour soak); they are kept zlib-compressed in blocks of this many
# bytes (about 4x smaller: the records differ in a few offsets and sizes).
INDEX_BLOCK = 64 * 1024


class _Lane:
    """An open chunk: its records, their message-index entries per channel, its time span and count."""

    __slots__ = ("chunk", "end", "index", "n", "start")

    def __init__(self) -> None:
        self.chunk = bytearray()
        self.index: dict[int, list[int]] = {}
        self.start = self.end = 0
        self.n = 0

    def clear(self) -> None:
        self.chunk = bytearray()
        self.index = {}
        self.n = 0


def _bytes(b: RecordBuilder) -> bytes:
    end: Callable[[], bytes] = b.end  # untyped in mcap
    return end()


class LeanWriter:
    def __init__(self, stream: IO[bytes], chunk_size: int = 128 * 1024, level: int = 9) -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        params = zstandard.ZstdCompressionParameters.from_level(level, source_size=min(chunk_size, ZSTD_SOURCE_CAP))
        self._zstd = zstandard.ZstdCompressor(compression_params=params)
        self._lanes = (_Lane(), _Lane())  # the other channels' open chunk, and the channels apart's
        self._apart: set[int] = set()
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes = bytearray()  # the summary's chunk index records, serialised: the open block
        self._chunk_index_blocks: list[bytes] = []  # the full blocks, zlib-compressed
        self._chunk_count = 0
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: defaultdict[int, int] = defaultdict(int)
        self._messages = 0
        self._first = self._last = 0
        self.complete_pos = 0  # the file offset just past the last complete record written
        self.boundaries: deque[int] = deque(maxlen=256)  # recent such offsets (a failed write is cut back to one)

    def _record(self, rec: Header | Schema | Channel | Metadata | DataEnd) -> int:
        b = RecordBuilder()
        rec.write(b)
        data = _bytes(b)
        self._stream.write(data)
        self.complete_pos = self._stream.tell()
        self.boundaries.append(self.complete_pos)
        return len(data)

    def start(self, profile: str, library: str) -> None:
        self._stream.write(MAGIC)
        self._record(Header(profile, library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        self.flush_chunk()
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas.append(schema)
        self._record(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None, apart: bool = False) -> int:
        """A channel; ``apart``: its messages go into chunks of their own (see the module's docstring)."""
        self.flush_chunk()
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata=metadata or {})
        self._channels.append(channel)
        if apart:
            self._apart.add(channel.id)
        self._record(channel)
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self.flush_chunk()
        offset = self._stream.tell()
        length = self._record(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int) -> None:
        """One message; ``log_time`` must not go back (the layout's writer sees to it)."""
        if channel_id in self._apart:
            lane = self._lanes[1]
        else:
            lane = self._lanes[0]
            if self._lanes[1].n:  # keep log-time order through the file
                self.flush_chunk()
        chunk = lane.chunk
        idx = lane.index.get(channel_id)
        if idx is None:
            idx = lane.index[channel_id] = []
        idx.append(log_time)
        idx.append(len(chunk))
        chunk += _MSG.pack(5, _MSG_FIXED + len(data), channel_id, 0, log_time, publish_time)
        chunk += data
        if not lane.n:
            lane.start = log_time
        lane.end = log_time
        lane.n += 1
        self._counts[channel_id] += 1
        if len(chunk) >= self._chunk_size:
            self.flush_chunk()

    def flush_chunk(self) -> None:
        """Write the open chunks (if any: the other channels', then the channels apart's) and their message
        indexes."""
        for lane in self._lanes:
            if lane.n:
                self._write_chunk(lane)

    def _write_chunk(self, lane: _Lane) -> None:
        raw = bytes(lane.chunk)
        data = self._zstd.compress(raw)
        comp = b"zstd"
        body = 8 + 8 + 8 + 4 + 4 + len(comp) + 8 + len(data)
        offset = self._stream.tell()
        head = _CHUNK_HEAD.pack(Opcode.CHUNK, body, lane.start, lane.end, len(raw), zlib.crc32(raw))
        self._stream.write(head + struct.pack("<I", len(comp)) + comp + struct.pack("<Q", len(data)) + data)
        chunk_length = 9 + body
        index_start = offset + chunk_length
        offsets: dict[int, int] = {}
        parts = []
        pos = index_start
        for cid, flat in lane.index.items():
            entries = struct.pack(f"<{len(flat)}Q", *flat)
            rec = struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 2 + 4 + len(entries), cid, len(entries)) + entries
            offsets[cid] = pos
            pos += len(rec)
            parts.append(rec)
        index = b"".join(parts)
        self._stream.write(index)
        self.complete_pos = self._stream.tell()
        self.boundaries.append(self.complete_pos)
        b = RecordBuilder()
        ChunkIndex(message_start_time=lane.start, message_end_time=lane.end, chunk_start_offset=offset,
                   chunk_length=chunk_length, message_index_offsets=offsets, message_index_length=len(index),
                   compression="zstd", compressed_size=len(data), uncompressed_size=len(raw)).write(b)
        self._chunk_indexes += _bytes(b)
        if len(self._chunk_indexes) >= INDEX_BLOCK:
            self._chunk_index_blocks.append(zlib.compress(self._chunk_indexes, 6))
            self._chunk_indexes = bytearray()
        self._chunk_count += 1
        self._first = min(self._first, lane.start) if self._messages else lane.start
        self._last = max(self._last, lane.end) if self._messages else lane.end
        self._messages += lane.n
        lane.clear()

    def flush(self) -> None:
        """Close the open chunk and flush the stream (not fsync)."""
        self.flush_chunk()
        self._stream.flush()

    def finish(self) -> None:
        """Data end, summary (schemas, channels, statistics, chunk and metadata indexes), offsets, footer."""
        self.flush_chunk()
        self._record(DataEnd(0))
        summary_start = self._stream.tell()
        b = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode: int, records: list[Schema] | list[Channel] | list[Statistics] | list[MetadataIndex]
                  ) -> None:
            start = b.count
            for r in records:
                r.write(b)
            if records:
                offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                             group_length=b.count - start))

        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        group(Opcode.STATISTICS, [Statistics(
            attachment_count=0, channel_count=len(self._channels), channel_message_counts=dict(self._counts),
            chunk_count=self._chunk_count, message_count=self._messages,
            message_end_time=self._last, message_start_time=self._first,
            metadata_count=len(self._metadata_indexes), schema_count=len(self._schemas))])
        if self._chunk_count:
            start = b.count
            for block in self._chunk_index_blocks:
                b.write(zlib.decompress(block))
            b.write(bytes(self._chunk_indexes))
            offsets.append(SummaryOffset(group_opcode=Opcode.CHUNK_INDEX, group_start=summary_start + start,
                                         group_length=b.count - start))
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        offset_start = summary_start + b.count
        for o in offsets:
            o.write(b)
        summary = _bytes(b)
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, offset_start), crc)
        self._stream.write(summary)
        fb = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc).write(fb)
        self._stream.write(_bytes(fb))
        self._stream.write(MAGIC)
        self._stream.flush()
