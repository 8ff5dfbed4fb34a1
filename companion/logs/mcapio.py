"""Reading our MCAP files, complete or not, and recovering the leftovers of a crash.

:func:`scan` reads records in file order with the ``mcap`` package's stream reader (CRCs checked) and stops
quietly at the first record it cannot read, so a file without footer (a killed writer) yields everything up to its
last complete chunk; :class:`ScanReport` says how far it got and what was lost. :func:`recover` rewrites such a file
as a valid one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
import struct
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

from companion.errors import CompanionError


class LogError(CompanionError):
    """A log file that cannot be read at all (not MCAP, missing)."""


@dataclasses.dataclass
class ScanReport:
    path: str
    file_bytes: int = 0
    read_bytes: int = 0  # up to the end of the last complete record
    complete: bool = False  # the footer was read
    error: str = ""  # why reading stopped early
    messages: int = 0
    damaged_chunks: int = 0  # complete chunk records whose content could not be read (CRC, compression): skipped
    damaged_bytes: int = 0  # their compressed size
    first_damage: str = ""  # what was wrong with the first of them, and where
    first_log_ns: int | None = None  # the earliest log time read (another writer's file may not be in order)
    last_log_ns: int | None = None  # the latest
    schemas: dict[str, bytes] = dataclasses.field(default_factory=dict)  # name -> schema data, as read

    def saw(self, log_ns: int) -> None:
        """One message read, at this log time."""
        self.messages += 1
        if self.first_log_ns is None or self.last_log_ns is None:
            self.first_log_ns = self.last_log_ns = log_ns
        elif log_ns < self.first_log_ns:
            self.first_log_ns = log_ns
        elif log_ns > self.last_log_ns:
            self.last_log_ns = log_ns

    @property
    def tail_lost_bytes(self) -> int:
        """The bytes after the last complete record (a crash's unfinished chunk, or a cut)."""
        return 0 if self.complete else self.file_bytes - self.read_bytes

    @property
    def lost_bytes(self) -> int:
        return self.tail_lost_bytes + self.damaged_bytes

    def damage_text(self) -> str:
        if not self.damaged_chunks:
            return ""
        return (f"{self.damaged_chunks} damaged chunk{'s' * (self.damaged_chunks != 1)} skipped ({self.damaged_bytes} "
                f"bytes; the first: {self.first_damage}), the chunks around them read")

    def lost_text(self) -> str:
        damage = self.damage_text()
        if self.complete:
            return "complete (footer present)" + (f"; {damage}" if damage else "")
        if not self.tail_lost_bytes:
            return ("truncated at the end of a complete record (no footer; nothing after it was lost); "
                    + (damage or "the data is intact"))
        return (f"truncated: {self.tail_lost_bytes} bytes after the last complete record were unreadable "
                f"({self.error or 'end of file'}); " + (f"{damage}" if damage else "the data before them is intact"))


@dataclasses.dataclass(frozen=True, slots=True)
class Record:
    topic: str
    schema_name: str
    encoding: str
    log_ns: int
    publish_ns: int
    data: bytes

    def json(self) -> Any:
        return json.loads(self.data)


PROGRESS_EVERY_BYTES = 1 << 20  # how often scan() reports progress
# what reading a record or a chunk's content can raise on bad bytes
_UNREADABLE = (McapError, ValueError, struct.error, EOFError, KeyError, MemoryError, RuntimeError, zstandard.ZstdError)
_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise LogError(f"unknown chunk compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f"chunk decompresses to {len(data)} bytes, not {chunk.uncompressed_size}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("chunk CRC mismatch")
    return data


def _chunk_records(data: bytes) -> Iterator[Schema | Channel | tuple[int, int, int, bytes]]:
    """The records of a decompressed chunk: schemas and channels as mcap records, messages as tuples (fast)."""
    i, n = 0, len(data)
    while i + 9 <= n:
        opcode, length = _REC.unpack_from(data, i)
        body = i + 9
        if body + length > n:
            raise ValueError("record runs past the end of its chunk")
        if opcode == Opcode.MESSAGE:
            cid, _seq, log_ns, pub_ns = _MSG.unpack_from(data, body)
            yield cid, log_ns, pub_ns, data[body + 22 : body + length]
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            stream = ReadDataStream(io.BytesIO(data[body : body + length]))
            yield Schema.read(stream) if opcode == Opcode.SCHEMA else Channel.read(stream)
        i = body + length


def scan(path: Path | str, report: ScanReport | None = None,
         progress: Callable[[float], None] | None = None, topics: frozenset[str] | None = None) -> Iterator[Record]:
    """Every message record of the file in order (only those of ``topics`` if given); ``report`` is filled as
    reading goes (final at the end)."""
    rep = report if report is not None else ScanReport(str(path))
    try:
        f = open(path, "rb")  # noqa: SIM115 (closed in finally: a generator)
    except OSError as exc:
        raise LogError(f"{path}: {exc.strerror or exc}") from exc
    try:
        rep.file_bytes = os.fstat(f.fileno()).st_size
        reader = StreamReader(f, validate_crcs=True, emit_chunks=True)
        schemas: dict[int, Schema] = {}
        channels: dict[int, tuple[str, str, str]] = {}
        last_progress = 0
        records = reader.records

        def learn(rec: Schema | Channel) -> None:
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
                rep.schemas[rec.name] = rec.data
            else:
                sch = schemas.get(rec.schema_id)
                channels[rec.id] = (rec.topic, sch.name if sch else "", rec.message_encoding)

        while True:
            start = f.tell()
            try:
                rec = next(records)
            except StopIteration:
                break
            except _UNREADABLE as exc:
                if rep.read_bytes == 0 and f.tell() <= 8:
                    raise LogError(f"{path}: " + ("an empty file" if rep.file_bytes == 0 else
                                                  f"not an MCAP file ({exc or type(exc).__name__})")) from exc
                rep.error = f"{type(exc).__name__}: {exc}" if str(exc) else "end of file"
                break
            inner = None
            if isinstance(rec, Chunk):
                try:
                    inner = list(_chunk_records(_decompress(rec)))
                except _UNREADABLE as exc:  # (not LogError: an unknown compression fails the file, said once)
                    # the chunk record itself is whole (its length framed it): a flipped bit inside, not the end of
                    # the file; skipped, and reading goes on with the next record
                    if not rep.damaged_chunks:
                        rep.first_damage = f"at byte {start}: {type(exc).__name__}: {exc}"
                    rep.damaged_chunks += 1
                    rep.damaged_bytes += len(rec.data)
                    inner = []
            if inner is not None:
                for item in inner:
                    if not isinstance(item, tuple):
                        learn(item)
                        continue
                    ch = channels.get(item[0])
                    if ch is None:
                        continue
                    rep.saw(item[1])
                    if topics is not None and ch[0] not in topics:
                        continue
                    yield Record(ch[0], ch[1], ch[2], item[1], item[2], item[3])
            elif isinstance(rec, Message):
                ch = channels.get(rec.channel_id)
                if ch is not None:
                    rep.saw(rec.log_time)
                    if topics is None or ch[0] in topics:
                        yield Record(ch[0], ch[1], ch[2], rec.log_time, rec.publish_time, rec.data)
            elif isinstance(rec, (Schema, Channel)):
                learn(rec)
            elif isinstance(rec, Footer):
                rep.complete = True
            rep.read_bytes = f.tell()
            if progress is not None and rep.file_bytes and f.tell() - last_progress > PROGRESS_EVERY_BYTES:
                last_progress = f.tell()
                progress(f.tell() / rep.file_bytes)
        if rep.complete and rep.error:  # the footer was read, but not the magic after it: the file was cut there
            rep.complete = False
        if not rep.complete and not rep.error:
            rep.error = "no footer"
        if rep.complete:
            rep.read_bytes = rep.file_bytes
    finally:
        f.close()


def read_metadata(path: Path | str) -> dict[str, str]:
    """The first ``companion`` metadata record (the configuration the file was recorded with), or {}."""
    try:
        with open(path, "rb") as f:
            for rec in StreamReader(f).records:
                if isinstance(rec, Metadata) and rec.name == "companion":
                    return dict(rec.metadata)
                if isinstance(rec, Message):
                    break
    except (McapError, ValueError, struct.error, EOFError, OSError):
        return {}
    return {}


RECOVERING = ".recovering"  # the suffix of a recovery's file until it is complete


def recover(src: Path | str, dst: Path | str, *, fsync: bool = False) -> ScanReport:
    """Rewrite what is readable of ``src`` (for instance a file without footer) as a valid MCAP file ``dst``.

    The new file is written as ``dst`` + ``.recovering`` and renamed to ``dst`` only once complete (with ``fsync``,
    after its data and before the rename's directory entry reach the disk), so ``dst`` is never a half-written file:
    a recovery cut short (a power cut at start, say) leaves ``src`` and at most that temporary file, which the next
    recovery writes over. ``src`` is left as it is: the caller deletes it once ``dst`` is there."""
    dst = Path(dst)
    tmp = dst.with_name(dst.name + RECOVERING)
    try:
        rep = _rewrite(src, tmp, fsync)
        os.replace(tmp, dst)
    except Exception:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    if fsync:
        fsync_dir(dst.parent)
    return rep


def fsync_dir(path: Path) -> None:
    """Make a rename or creation in the folder ``path`` durable (where the platform can)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


def _rewrite(src: Path | str, dst: Path, fsync: bool) -> ScanReport:
    rep = ScanReport(str(src))
    meta = read_metadata(src)
    with open(dst, "wb") as out:
        writer = Writer(out)
        writer.start(profile="companion-nav", library="companion-nav recover")
        if meta:
            writer.add_metadata("companion", meta)
        schema_ids: dict[tuple[str, str], int] = {}
        channel_ids: dict[str, int] = {}
        for r in scan(src, rep):
            cid = channel_ids.get(r.topic)
            if cid is None:
                sid = 0
                if r.schema_name:
                    key = (r.schema_name, r.encoding)
                    sid = schema_ids.get(key, 0)
                    if not sid:
                        sid = schema_ids[key] = writer.register_schema(r.schema_name, "jsonschema",
                                                                       rep.schemas.get(r.schema_name, b"{}"))
                cid = channel_ids[r.topic] = writer.register_channel(r.topic, r.encoding, sid)
            writer.add_message(cid, r.log_ns, r.data, r.publish_ns)
        finish: Callable[[], None] = writer.finish  # untyped in mcap
        finish()
        if fsync:
            out.flush()
            os.fsync(out.fileno())
    return rep
