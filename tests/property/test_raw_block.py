"""The raw channels' block encoding (companion/logs/rawblock.py) gives back exactly what it was given: MAVLink
frames of any kind (v1, v2, signed, with good CRCs and bad), runs of them, garbage between and after them, empty
reads; in mode 2 (layout 3) and in mode 1 (layout 2's, still read)."""

from __future__ import annotations

import contextlib
import struct

import pytest
import zstandard
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.logs.rawblock import (
    GROUPED,
    MAX_GROUPS,
    PLAIN,
    SPLIT,
    RawBlockError,
    decode_block,
    encode_block,
)
from companion.mavlink.dialect import mavlink
from companion.mavlink.framing import crc16

# message ids of the dialect with their CRC_EXTRA, and one it lacks
_KNOWN = (0, 30, 105, 33)
_UNKNOWN_ID = 0xFFFF00


def packed_part(block: bytes) -> bytes:
    """A mode-2 block's packed part, decompressed."""
    q, z = struct.unpack_from("<II", block, 13)
    return zstandard.ZstdDecompressor().decompress(block[21 : 21 + z], max_output_size=q)


def group_flags(block: bytes) -> list[int]:
    """The flags of a mode-2 block's groups."""
    n = struct.unpack_from("<I", block, 9)[0]
    packed = packed_part(block)
    g = packed[8 * n + 4]
    return [packed[8 * n + 5 + 10 * k + 8] for k in range(g)]


def with_good_crc(frame: bytes) -> bytes:
    """The frame (v1 or v2, signed or not) with the CRC MAVLink gives it."""
    if frame[0] == 0xFD:
        pos, msg_id = 10 + frame[1], frame[7] | frame[8] << 8 | frame[9] << 16
    else:
        pos, msg_id = 6 + frame[1], frame[5]
    crc = crc16(bytes([mavlink.mavlink_map[msg_id].crc_extra]), crc16(frame[1:pos]))
    return frame[:pos] + struct.pack("<H", crc) + frame[pos + 2 :]


@st.composite
def frame(draw: st.DrawFn) -> bytes:
    kind = draw(st.sampled_from(["v2", "v2signed", "v1", "junk"]))
    good = draw(st.booleans())  # a good CRC (its group may leave the CRCs out) or random bytes
    n = draw(st.integers(0, 40))
    body = draw(st.binary(min_size=n, max_size=n))
    if kind == "v1":
        out = bytes([0xFE, n]) + draw(st.binary(min_size=3, max_size=3)) + bytes([draw(st.sampled_from(_KNOWN))])
        out += body + draw(st.binary(min_size=2, max_size=2))
        return with_good_crc(out) if good else out
    if kind == "junk":
        return draw(st.binary(min_size=0, max_size=12))
    signed = kind == "v2signed"
    head = bytes([0xFD, n, 0x01 if signed else 0]) + draw(st.binary(min_size=4, max_size=4))
    msg_id = draw(st.sampled_from((*_KNOWN, _UNKNOWN_ID))).to_bytes(3, "little")
    tail = draw(st.binary(min_size=2 + 13 * signed, max_size=2 + 13 * signed))
    out = head + msg_id + body + tail
    return with_good_crc(out) if good and msg_id != _UNKNOWN_ID.to_bytes(3, "little") else out


reads = st.lists(st.lists(frame(), max_size=8).map(b"".join), max_size=30)


@settings(max_examples=300, deadline=None)
@given(reads, st.integers(0, 2**40), st.lists(st.integers(0, 10**8), min_size=30, max_size=30))
def test_a_block_decodes_to_exactly_its_entries(datas: list[bytes], base: int, offsets: list[int]) -> None:
    times = [base + t for t in sorted(offsets)[: len(datas)]]
    entries = list(zip(times, datas, strict=True))
    assert decode_block(encode_block(base, entries)) == entries
    assert decode_block(encode_block(base, entries, legacy=True)) == entries  # layout 2's mode 1


def test_a_group_of_good_frames_is_stored_without_its_crcs() -> None:
    # GIVEN 50 frames of one message with good CRCs (v2 unsigned, v2 signed, v1), and the same with one bad CRC
    def frames(kind: str) -> list[bytes]:
        out = []
        for k in range(50):
            if kind == "v1":
                f = bytes([0xFE, 4, k, 1, 1, 30]) + bytes([k, 7, 7, 7]) + bytes(2)
            else:
                signed = kind == "signed"
                f = bytes([0xFD, 4, int(signed), 0, k, 1, 1, 30, 0, 0, k, 7, 7, 7]) + bytes(2) + bytes(13 * signed)
            out.append(with_good_crc(f))
        return out

    for kind in ("v2", "signed", "v1"):
        good = [(k, f) for k, f in enumerate(frames(kind))]
        bad = [*good[:-1], (49, good[-1][1][:-2 - 13 * (kind == "signed")] + b"\x00\x00"
                                  + bytes(13 * (kind == "signed")))]
        assert good[-1] != bad[-1]
        # THEN the good group is stored without its CRCs, the one with a bad CRC keeps them, and both give back
        # exactly their frames, as mode 1 does
        lean, with_bad, full = encode_block(0, good), encode_block(0, bad), encode_block(0, good, legacy=True)
        assert lean[8] == SPLIT and full[8] == GROUPED
        assert group_flags(lean) == [1] and group_flags(with_bad) == [0], kind
        assert decode_block(lean) == good and decode_block(full) == good
        assert decode_block(with_bad) == bad


def test_frames_of_one_message_are_stored_column_by_column() -> None:
    frames = [bytes([0xFD, 4, 0, 0, k, 1, 1, 105, 0, 0]) + bytes([k, 7, 7, 7]) + bytes([k * 3 % 256, 9])
              for k in range(50)]
    block = encode_block(10, [(10 + k, f) for k, f in enumerate(frames)])
    assert block[8] == SPLIT
    assert bytes(49) in packed_part(block)  # the magic column: 0xFD, then 49 zero differences
    assert bytes(49) in encode_block(10, [(10 + k, f) for k, f in enumerate(frames)], legacy=True)
    assert decode_block(block) == [(10 + k, f) for k, f in enumerate(frames)]


def test_too_many_kinds_of_piece_fall_back_to_plain_bytes() -> None:
    entries = [(k, bytes([0xFE, 0, 0, 0, 0, k % 256, 0, 0]) + bytes(k // 256 + 1)) for k in range(2 * MAX_GROUPS)]
    block = encode_block(0, entries)
    assert block[8] == PLAIN and decode_block(block) == entries


def test_a_damaged_block_is_refused() -> None:
    block = encode_block(0, [(0, bytes([0xFD, 2, 0, 0, 0, 1, 1, 30, 0, 0, 5, 6, 7, 8]))])
    for cut in (3, 20, len(block) - 1):
        with pytest.raises(ValueError):
            decode_block(block[:cut])


_SOME = encode_block(0, [(k * 1000, bytes([0xFD, 4, 0, k, 1, 1, 30, 0, 0, k, 1, 2, 3, 1, 2])) for k in range(20)]
                     + [(30_000 + k, with_good_crc(bytes([0xFD, 3, 0, 0, k, 1, 1, 105, 0, 0, k, 5, 6, 0, 0])))
                        for k in range(20)] + [(40_000, b"junk")])


@settings(max_examples=500, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["cut", "byte", "word"]), st.integers(0, 10**6),
                          st.sampled_from([0, 1, 255, 256, 2**31, 2**32 - 1])), min_size=1, max_size=4))
def test_a_damaged_block_raises_only_raw_block_error(edits: list[tuple[str, int, int]]) -> None:
    # GIVEN a block cut short or with bytes and length words overwritten anywhere
    b = bytearray(_SOME)
    for op, where, value in edits:
        if not b:
            break
        i = where % len(b)
        if op == "cut":
            del b[i:]
        elif op == "byte":
            b[i] = value & 0xFF
        else:
            b[i : i + 4] = struct.pack("<I", value)
    # THEN decoding gives entries or a RawBlockError, never another exception
    with contextlib.suppress(RawBlockError):
        decode_block(bytes(b))


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_any_bytes_decode_or_raise_raw_block_error(data: bytes) -> None:
    with contextlib.suppress(RawBlockError):
        decode_block(data)


def test_noisy_columns_are_kept_apart_from_the_compressed_part() -> None:
    # GIVEN 200 frames of one message whose first payload bytes are random (a float's low mantissa bytes)
    rng = __import__("random").Random(7)
    frames = [with_good_crc(bytes([0xFD, 6, 0, 0, k % 256, 1, 1, 30, 0, 0, rng.randrange(256), rng.randrange(256),
                                   k % 7, 1, 2, 3, 0, 0])) for k in range(200)]
    entries = [(k, f) for k, f in enumerate(frames)]
    block = encode_block(0, entries)
    # THEN the two random columns are after the packed part, as they are (200 bytes each), and the block decodes
    z = struct.unpack_from("<II", block, 13)[1]
    assert len(block) - 21 - z == 2 * 200
    assert group_flags(block) == [1]
    assert decode_block(block) == entries


def test_reading_a_block_needs_no_dialect(monkeypatch: pytest.MonkeyPatch) -> None:
    # GIVEN a block whose group was stored without CRCs
    frames = [(k, with_good_crc(bytes([0xFD, 4, 0, 0, k, 1, 1, 30, 0, 0, k, 7, 7, 7, 0, 0]))) for k in range(20)]
    block = encode_block(0, frames)
    assert group_flags(block) == [1]
    # WHEN the dialect knows no message at all (another pymavlink, a message dropped from it)
    monkeypatch.setattr(mavlink, "mavlink_map", {})
    # THEN the CRCs come back from the CRC_EXTRA the block stored
    assert decode_block(block) == frames
