"""The raw channels' block encoding (companion/logs/rawblock.py) gives back exactly what it was given: MAVLink
frames of any kind (v1, v2, signed), runs of them, garbage between and after them, empty reads."""

from __future__ import annotations

import contextlib
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.logs.rawblock import GROUPED, MAX_GROUPS, PLAIN, RawBlockError, decode_block, encode_block


@st.composite
def frame(draw: st.DrawFn) -> bytes:
    kind = draw(st.sampled_from(["v2", "v2signed", "v1", "junk"]))
    n = draw(st.integers(0, 40))
    body = draw(st.binary(min_size=n, max_size=n))
    if kind == "v1":
        return bytes([0xFE, n]) + draw(st.binary(min_size=4, max_size=4)) + body + draw(st.binary(min_size=2,
                                                                                                     max_size=2))
    if kind == "junk":
        return draw(st.binary(min_size=0, max_size=12))
    signed = kind == "v2signed"
    head = bytes([0xFD, n, 0x01 if signed else 0]) + draw(st.binary(min_size=4, max_size=4))
    msg_id = bytes([draw(st.sampled_from([0, 30, 105, 33])), 0, 0])
    tail = draw(st.binary(min_size=2 + 13 * signed, max_size=2 + 13 * signed))
    return head + msg_id + body + tail


reads = st.lists(st.lists(frame(), max_size=8).map(b"".join), max_size=30)


@settings(max_examples=300, deadline=None)
@given(reads, st.integers(0, 2**40), st.lists(st.integers(0, 10**8), min_size=30, max_size=30))
def test_a_block_decodes_to_exactly_its_entries(datas: list[bytes], base: int, offsets: list[int]) -> None:
    times = [base + t for t in sorted(offsets)[: len(datas)]]
    entries = list(zip(times, datas, strict=True))
    assert decode_block(encode_block(base, entries)) == entries


def test_frames_of_one_message_are_stored_column_by_column() -> None:
    frames = [bytes([0xFD, 4, 0, 0, k, 1, 1, 105, 0, 0]) + bytes([k, 7, 7, 7]) + bytes([k * 3 % 256, 9])
              for k in range(50)]
    block = encode_block(10, [(10 + k, f) for k, f in enumerate(frames)])
    assert block[8] == GROUPED
    assert bytes(49) in block  # the magic column: 0xFD, then 49 zero differences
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
                     + [(30_000, b"junk")])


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
