"""The framer's fast decode (struct-based, for messages without arrays or strings) gives exactly pymavlink's message
objects, and so exactly the same samples, over real PX4 and ArduPilot recordings and a noisy synthetic stream."""

from __future__ import annotations

import math
import random
import struct
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.mavlink.decode import Decoder
from companion.mavlink.dialect import new_codec
from companion.mavlink.framing import Framer, fast_decode
from companion.mavlink.tlog import read_tlog


def same(a: Any, b: Any) -> bool:
    """Equal, NaN equal to NaN (and a float's bits compared, so -0.0 differs from 0.0)."""
    if isinstance(a, float) and isinstance(b, float):
        return struct.pack("<d", a) == struct.pack("<d", b) or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and bool(a == b)


def assert_same_message(fast: Any, slow: Any) -> None:
    assert type(fast) is type(slow)
    va, vb = vars(fast), vars(slow)
    assert va.keys() == vb.keys()
    for k in va:
        if k == "_header":
            assert vars(va[k]) == vars(vb[k])
        else:
            assert same(va[k], vb[k]), (fast.get_type(), k, va[k], vb[k])


def frames_of(path: Path) -> list[bytearray]:
    return [bytearray(m.get_msgbuf()) for _, m in read_tlog(path)]


def synthetic_frames(n: int = 3000) -> list[bytearray]:
    """A PX4-rate mix with noise, zeros (truncated payloads), NaN and infinities."""
    fc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    rng = random.Random(7)
    out = []
    for k in range(n):
        v = [rng.gauss(0.0, 0.3) for _ in range(6)]
        if k % 97 == 0:
            v[k % 6] = math.nan
        if k % 89 == 0:
            v[(k + 1) % 6] = -math.inf
        out.append(fc.highres_imu_encode(k * 4000, *v, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0x3F if k % 3 else 0, 0))
        out.append(fc.attitude_encode(k * 4, *v))
        out.append(fc.global_position_int_encode(k * 4, 473977420 + k, 85455940 - k, 500_000, 10_000, -5, 1500,
                                                 0 if k % 2 else -3, 9000))
        out.append(fc.gps_raw_int_encode(k * 4000, 3, 473977420, 85455940, 500_000, 80, 120, 1500, 9000, 14))
        out.append(fc.heartbeat_encode(1, 12, 1 | 128, 6 << 16, 4))
        out.append(fc.statustext_encode(6, b"ok"))  # strings: not a fast message
    return [bytearray(m.pack(fc)) for m in out]


@pytest.fixture(params=["px4-sih-offboard.tlog", "arduplane-sitl-skeleton-hold.tlog", "synthetic"])
def frames(request: pytest.FixtureRequest, shared_data: Path) -> list[bytearray]:
    if request.param == "synthetic":
        return synthetic_frames()
    return frames_of(shared_data / request.param)


def test_fast_decode_is_pymavlinks_decode_frame_for_frame(frames: list[bytearray]) -> None:
    codec = new_codec(255, 0)
    fast_count = 0
    for frame in frames:
        slow = codec.decode(bytearray(frame))
        fast = fast_decode(bytearray(frame))
        if fast is None:
            continue
        fast_count += 1
        assert_same_message(fast, slow)
    assert fast_count > 0.5 * len(frames) > 1000  # the bulk of each stream goes the fast way


def test_the_framer_yields_the_same_samples_as_with_pymavlinks_decode(frames: list[bytearray],
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    data = b"".join(frames)

    def samples() -> tuple[dict[str, int], list[str]]:
        framer, decoder = Framer(new_codec(255, 0)), Decoder()
        out = []
        for k in range(0, len(data), 997):  # arbitrary reads
            for msg in framer.feed(data[k : k + 997]):
                out += [repr(s) for s in decoder.decode(msg)]
        return framer.counters(), out

    fast_counters, fast = samples()
    monkeypatch.setattr("companion.mavlink.framing.fast_decode", lambda frame: None)
    slow_counters, slow = samples()
    assert fast_counters == slow_counters and fast_counters["frames"] > 0.9 * len(frames)
    assert len(fast) > 1000 and fast == slow
