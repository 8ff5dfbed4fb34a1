"""The lean MCAP writer keeps the raw MAVLink channels in chunks of their own (companion/logs/mcapwrite.py), and the
file stays what readers expect: messages in log-time order through the file, every chunk indexed, the statistics
right, every message read back by the ``mcap`` package's indexed and stream readers."""

from __future__ import annotations

import io

from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader

from companion.logs import mcapwrite
from companion.logs.layout import RAW_IN, RAW_OUT, LogWriter
from companion.logs.rawblock import decode_block
from companion.types import ImuSample


def frame(seq: int) -> bytes:
    return bytes([0xFD, 4, 0, 0, seq % 256, 1, 1, 105, 0, 0, seq % 256, 7, 7, 7, 0, 0])


def write_log(close_every: int, raw_block_bytes_hit: bool) -> bytes:
    out = io.BytesIO()
    lw = LogWriter(out, chunk_bytes=16 * 1024, metadata={"layout": "3"})
    for k in range(600):
        t_ns = 1_000_000_000 + k * 10_000_000
        lw.write("/samples/imu", ImuSample(k * 10_000, (0.1 * k, 0.0, -9.8), (0.0, 0.01, 0.0)), t_ns)
        data = frame(k) * (5000 if raw_block_bytes_hit and k % 50 == 0 else 1)  # large reads close blocks early
        lw.write_raw(RAW_IN, data, t_ns, k * 10_000)
        if k % 7 == 0:
            lw.write_raw(RAW_OUT, frame(k + 1), t_ns + 1000, k * 10_000)
        if k % close_every == close_every - 1:
            lw.close_chunk()
    lw.finish()
    return out.getvalue()


def test_raw_channels_get_chunks_of_their_own_and_log_time_stays_in_order() -> None:
    for close_every, big in ((75, False), (75, True), (1000, True)):
        data = write_log(close_every, big)
        times: list[int] = []
        reader = make_reader(io.BytesIO(data))
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        raw_ids = {c.id for c in summary.channels.values() if c.topic.startswith("/mavlink/")}
        for ci in summary.chunk_indexes:
            ids = set(ci.message_index_offsets)
            assert ids <= raw_ids or not ids & raw_ids, (close_every, big, ids)  # never mixed
        assert sum(set(ci.message_index_offsets) <= raw_ids for ci in summary.chunk_indexes) >= 600 // close_every
        for rec in StreamReader(io.BytesIO(data)).records:
            if isinstance(rec, Message):
                times.append(rec.log_time)
        assert times == sorted(times), (close_every, big)  # never back through the file
        # every message is there, by either reader, and the statistics count them
        stats = summary.statistics
        assert stats.message_count == len(times)
        indexed = list(reader.iter_messages(log_time_order=False))
        assert len(indexed) == len(times)
        topics = [c.topic for _, c, _ in indexed]
        assert topics.count("/samples/imu") == 600
        reads = [e for _, c, m in indexed if c.topic == RAW_IN for e in decode_block(m.data)]
        assert len(reads) == 600 and reads[1] == (1_010_000_000, frame(1))


def test_a_long_log_keeps_every_chunk_index_while_holding_them_compressed() -> None:
    # 2000 chunks: their index records (~100 bytes each) pass the 64 KiB block several times over, so most of them
    # are held zlib-compressed until the summary is written; the summary still lists every chunk, in file order
    out = io.BytesIO()
    lw = LogWriter(out, chunk_bytes=16 * 1024, metadata={"layout": "3"})
    for k in range(2000):
        lw.write("/samples/imu", ImuSample(k * 10_000, (0.1 * k, 0.0, -9.8), (0.0, 0.01, 0.0)),
                 1_000_000_000 + k * 10_000_000)
        lw.close_chunk()
    held = lw._writer._chunk_index_blocks
    assert len(held) >= 2 and sum(map(len, held)) < 0.4 * len(held) * mcapwrite.INDEX_BLOCK
    lw.finish()
    reader = make_reader(io.BytesIO(out.getvalue()))
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert len(summary.chunk_indexes) == summary.statistics.chunk_count == 2000
    starts = [ci.chunk_start_offset for ci in summary.chunk_indexes]
    assert starts == sorted(starts) and len(set(starts)) == 2000
    assert [m.log_time for _, _, m in reader.iter_messages()] == [1_000_000_000 + k * 10_000_000 for k in range(2000)]
