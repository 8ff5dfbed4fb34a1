"""The framer: every valid frame out of noise, none held behind a false start, linear work, counters that add up."""

from __future__ import annotations

import random
import struct

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.mavlink.dialect import new_codec
from companion.mavlink.framing import MAX_FRAME, Framer, crc16

FC = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
FC1 = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def att(ms: int) -> bytes:
    return bytes(mavlink.MAVLink_attitude_message(ms, 0.1, -0.05, 1.5, 0.01, 0.02, 0.03).pack(FC))


def hb_v1() -> bytes:
    return bytes(mavlink.MAVLink_heartbeat_message(1, 3, 129, 15, 4, 3).pack(FC1, force_mavlink1=True))


def balanced(f: Framer) -> bool:
    return f.bytes_fed == f.frame_bytes + f.skipped_bytes + f.buffered


def test_crc_is_mavlinks_x25() -> None:
    from pymavlink.generator.mavcrc import x25crc_slow

    data = random.Random(3).randbytes(300)
    assert crc16(data) == x25crc_slow(data).crc
    assert crc16(b"123456789") == 0x6F91  # CRC-16/MCRF4XX check value


def test_v1_and_v2_frames_and_a_corrupt_byte_costs_one_frame() -> None:
    f = Framer(new_codec(1, 191))
    frames = [att(i) for i in range(5)] + [hb_v1()]
    corrupt = bytearray(frames[2])
    corrupt[15] ^= 0x40
    stream = frames[0] + frames[1] + bytes(corrupt) + frames[3] + frames[4] + frames[5]
    out = f.feed(stream)
    assert [m.get_type() for m in out] == ["ATTITUDE"] * 4 + ["HEARTBEAT"]
    assert [m.time_boot_ms for m in out[:4]] == [0, 1, 3, 4]
    assert f.bad_frames == 1 and f.skipped_bytes == len(corrupt) and f.buffered == 0 and balanced(f)


def test_a_false_start_at_the_end_of_a_burst_does_not_hold_back_later_frames() -> None:
    f = Framer(new_codec(1, 191))
    # a plausible header claiming 255 bytes (ENCAPSULATED_DATA), then two complete frames: all bytes are in
    false_start = bytes([0xFD, 255, 0, 0, 0, 1, 1]) + struct.pack("<I", mavlink.MAVLINK_MSG_ID_ENCAPSULATED_DATA)[:3]
    out = f.feed(att(1) + false_start + att(2) + att(3))
    assert [m.time_boot_ms for m in out] == [1, 2, 3]
    assert f.bad_frames == 1 and f.skipped_bytes == len(false_start) and balanced(f)
    # the same false start whose later frame arrives a byte at a time: out as soon as its last byte is in
    f = Framer(new_codec(1, 191))
    assert f.feed(false_start) == []
    frame = att(7)
    for k, b in enumerate(frame):
        out = f.feed(bytes([b]))
        assert (len(out) == 1) == (k == len(frame) - 1)
    assert out[0].time_boot_ms == 7 and f.buffered == 0 and balanced(f)


def test_an_incomplete_real_frame_waits_for_its_bytes() -> None:
    f = Framer(new_codec(1, 191))
    frame = att(5)
    assert f.feed(frame[:20]) == [] and f.buffered == 20
    assert [m.time_boot_ms for m in f.feed(frame[20:])] == [5]
    assert f.skipped_bytes == 0 and f.bad_frames == 0 and balanced(f)


def _adversarial() -> dict[str, bytes]:
    n = 1 << 20
    v2 = bytes([0xFD, 255, 0, 0, 0, 1, 1]) + struct.pack("<I", mavlink.MAVLINK_MSG_ID_ENCAPSULATED_DATA)[:3]
    v1 = bytes([0xFE, 255, 0, 1, 1, mavlink.MAVLINK_MSG_ID_ENCAPSULATED_DATA])
    rng = random.Random(4)
    frame = att(9)
    truncated = b"".join(frame[: rng.randrange(1, len(frame))] for _ in range(n // 20))
    return {
        "fd": b"\xfd" * n, "fe": b"\xfe" * n, "fd00": b"\xfd\x00" * (n // 2), "fe00": b"\xfe\x00" * (n // 2),
        "v2": (v2 * (n // len(v2) + 1))[:n], "v1": (v1 * (n // len(v1) + 1))[:n],
        "truncated": truncated[:n], "random": rng.randbytes(n),
    }


def test_work_on_1_mb_of_each_adversarial_pattern_is_linear() -> None:
    for name, data in _adversarial().items():
        for chunk in (len(data), 1500):  # one burst, and datagram-sized feeds
            f = Framer(new_codec(1, 191))
            for i in range(0, len(data), chunk):
                f.feed(data[i : i + chunk])
            # each byte is a candidate at most once as the head and once in a look-ahead, and a CRC covers at
            # most one frame: work per byte is bounded by constants, whatever the bytes
            assert f.candidates <= 2 * len(data), name
            assert f.crc_bytes <= 2 * MAX_FRAME * len(data), name
            assert f.crc_bytes <= 64 * len(data), (name, f.crc_bytes / len(data))  # what these patterns cost
            assert balanced(f) and f.buffered < MAX_FRAME, name
            assert f.frames == 0, name


def test_byte_at_a_time_look_ahead_stays_linear() -> None:
    # a false start held at the head while its claimed length fills one byte at a time, with more false starts in it
    v2 = bytes([0xFD, 255, 0, 0, 0, 1, 1]) + struct.pack("<I", mavlink.MAVLINK_MSG_ID_ENCAPSULATED_DATA)[:3]
    data = v2 * 2000
    f = Framer(new_codec(1, 191))
    for b in data:
        f.feed(bytes([b]))
    assert f.candidates <= 3 * len(data) and f.crc_bytes <= 64 * len(data) and balanced(f)


def test_unknown_ids_and_bad_flags_are_false_starts() -> None:
    f = Framer(new_codec(1, 191))
    good = att(1)
    unknown = bytearray(good)
    unknown[7] = 0xEE
    flags = bytearray(good)
    flags[2] = 0x02
    out = f.feed(bytes(unknown) + bytes(flags) + good)
    assert [m.time_boot_ms for m in out] == [1]
    assert f.unknown_ids == 1 and f.bad_frames == 1 and balanced(f)



@settings(max_examples=150, deadline=None)
@given(
    items=st.lists(st.tuples(st.integers(0, 2**31), st.binary(max_size=60), st.booleans(), st.integers(-1, 27)),
                   min_size=1, max_size=30),
    chunk=st.integers(1, 400),
)
def test_every_valid_frame_is_recovered_in_order_from_noise(
    items: list[tuple[int, bytes, bool, int]], chunk: int
) -> None:
    """Frames with random junk between them (junk heavy in magic bytes) and some with a corrupt payload byte: every
    intact frame comes out, in order, however the stream is cut into feeds; the corrupt ones do not."""
    stream = bytearray()
    expected = []
    for ms, noise, magic_heavy, corrupt_at in items:
        junk = bytes(b if b % 3 else (0xFD if b % 2 else 0xFE) for b in noise) if magic_heavy else noise
        frame = bytearray(att(ms))
        if corrupt_at >= 0:
            frame[10 + corrupt_at] ^= 0xA5  # inside the payload: a CRC-16 always sees a burst this short
        else:
            expected.append(ms)
        stream += junk + frame
    f = Framer(new_codec(1, 191))
    out = []
    for i in range(0, len(stream), chunk):
        out += f.feed(bytes(stream[i : i + chunk]))
    assert [m.time_boot_ms for m in out] == expected
    # a corrupt last frame may leave a magic byte waiting as a possible start (one in its tail, or in the junk before
    # it, whose claimed length runs past the end of the stream): at most one frame's length; an intact one nothing
    assert balanced(f)
    assert f.buffered == (0 if items[-1][3] < 0 else f.buffered) < 280  # 280 = the longest MAVLink 2 frame
    assert f.frame_bytes == len(expected) * len(att(0)) and f.frames == len(expected)


def test_a_mission_current_with_its_mission_id_extension_is_framed_and_decoded() -> None:
    # GIVEN MISSION_CURRENT as ArduPilot 4.5+ / PX4 send it: 18 payload bytes (seq, total, state, mode, then the
    # uint32 extensions mission_id, fence_id, rally_points_id), built by hand from the MAVLink definition
    payload = struct.pack("<HHBBIII", 2, 5, 3, 0, 0x12345678, 9, 0).rstrip(b"\0")  # MAVLink 2 trims trailing zeros
    header = bytes([0xFD, len(payload), 0, 0, 7, 1, 1, 42, 0, 0])  # msg id 42
    crc = crc16(header[1:] + payload + bytes([28]))  # MISSION_CURRENT's CRC extra
    frame = header + payload + struct.pack("<H", crc)
    # WHEN framed THEN it is one valid frame with every field
    f = Framer(new_codec(255, 190))
    msgs = f.feed(frame)
    assert len(msgs) == 1 and msgs[0].get_type() == "MISSION_CURRENT"
    m = msgs[0]
    assert (m.seq, m.total, m.mission_state, m.mission_id, m.fence_id, m.rally_points_id) == (2, 5, 3, 0x12345678, 9, 0)


def test_a_mavlink_1_mission_current_with_the_extensions_an_older_dialect_knows_still_decodes() -> None:
    # GIVEN MISSION_CURRENT in MAVLink 1 as a sender with pymavlink 2.4.50's definition sends it (seq, total,
    # mission_state, mission_mode: 6 bytes; MAVLink 1 does not trim) or as the C library does (seq only: 2 bytes)
    for fields, fmt in (((2, 5, 3, 1), "<HHBB"), ((2,), "<H")):
        payload = struct.pack(fmt, *fields)
        header = bytes([0xFE, len(payload), 0, 1, 1, 42])
        crc = crc16(header[1:] + payload + bytes([28]))
        frame = header + payload + struct.pack("<H", crc)
        # WHEN framed THEN it is one valid frame, the fields it lacks 0
        f = Framer(new_codec(255, 190))
        msgs = f.feed(frame)
        assert len(msgs) == 1 and msgs[0].get_type() == "MISSION_CURRENT", (fmt, f.counters)
        m = msgs[0]
        assert (m.seq, m.total, m.mission_id) == (2, 5 if len(fields) > 1 else 0, 0)
