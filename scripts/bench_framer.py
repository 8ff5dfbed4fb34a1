#!/usr/bin/env python3
"""The MAVLink framer, old (kept below, as it was before bounded work per byte) and new, side by side in one run.

1. valid frames per second on the real ArduPlane SITL stream (every frame of the shared tlog, back to back, fed in
   997-byte chunks and one frame per feed, as UDP datagrams arrive);
2. the cost per byte (us, median of repeats) of adversarial bursts fed at once: repeated false starts of each magic,
   false starts with plausible lengths and known ids, truncated frames, random bytes; 64 KB, 256 KB and 1 MB.

    python scripts/bench_framer.py [--repeats 3] [--old-max-kb 1024]

Prints a markdown table. The old framer on some 1 MB patterns takes tens of seconds; --old-max-kb skips it above.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import struct
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from companion.mavlink.dialect import mavlink, new_codec
from companion.mavlink.framing import Framer, frame_length
from companion.mavlink.tlog import read_tlog

# -- the old framer, verbatim but for its name (git show 4750f29:companion/mavlink/framing.py) --------------------
_MAGIC_V1 = 0xFE
_MAGIC_V2 = 0xFD
_MAX_BUFFER = 1 << 16


class OldFramer:
    def __init__(self, codec: Any) -> None:
        self._codec = codec
        self._buf = bytearray()
        self.bad_frames = 0
        self.skipped_bytes = 0
        self.unknown_ids = 0

    def feed(self, data: bytes) -> list[Any]:
        buf = self._buf
        buf += data
        out = []
        i = 0
        n = len(buf)
        while i < n:
            if buf[i] != _MAGIC_V2 and buf[i] != _MAGIC_V1:
                j1, j2 = buf.find(_MAGIC_V2, i), buf.find(_MAGIC_V1, i)
                j = min(j for j in (j1, j2, n) if j >= 0)
                self.skipped_bytes += j - i
                i = j
                continue
            length = frame_length(buf, i)
            if length is None or i + length > n:
                break
            try:
                msg = self._codec.decode(buf[i : i + length])
            except (mavlink.MAVError, ValueError, IndexError, KeyError, TypeError):
                self.bad_frames += 1
                self.skipped_bytes += 1
                i += 1
                continue
            kind = msg.get_type()
            if kind == "BAD_DATA":
                self.bad_frames += 1
                self.skipped_bytes += 1
                i += 1
                continue
            if kind.startswith("UNKNOWN"):
                self.unknown_ids += 1
                i += 1
                continue
            out.append(msg)
            i += length
        del buf[:i]
        if len(buf) > _MAX_BUFFER:
            self.skipped_bytes += len(buf)
            buf.clear()
        return out


# -- inputs -------------------------------------------------------------------------------------------------------
def real_frames() -> list[bytes]:
    root = Path(os.environ.get("COMPANION_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
    return [bytes(m.get_msgbuf()) for _, m in read_tlog(root / "arduplane-sitl-guided-attitude.tlog")]


def _plausible_v2(size: int) -> bytes:
    """Back-to-back MAVLink 2 headers of a known id claiming its full length: every one complete, every CRC bad."""
    msg_id = mavlink.MAVLINK_MSG_ID_ENCAPSULATED_DATA  # 255-byte payload
    head = bytes([0xFD, 255, 0, 0, 0, 1, 1]) + struct.pack("<I", msg_id)[:3]
    return (head * (size // len(head) + 1))[:size]


def _plausible_v1(size: int) -> bytes:
    msg_id = mavlink.MAVLINK_MSG_ID_ENCAPSULATED_DATA
    head = bytes([0xFE, 255, 0, 1, 1, msg_id])
    return (head * (size // len(head) + 1))[:size]


def _truncated(size: int, frames: list[bytes]) -> bytes:
    rng = random.Random(2)
    out = bytearray()
    while len(out) < size:
        f = rng.choice(frames)
        out += f[: rng.randrange(1, len(f))]
    return bytes(out[:size])


def patterns(frames: list[bytes]) -> dict[str, Callable[[int], bytes]]:
    return {
        "0xFD repeated": lambda n: b"\xfd" * n,
        "0xFE repeated": lambda n: b"\xfe" * n,
        "0xFD 0x00 repeated": lambda n: b"\xfd\x00" * (n // 2),
        "0xFE 0x00 repeated": lambda n: b"\xfe\x00" * (n // 2),
        "v2 headers, known id, full length": _plausible_v2,
        "v1 headers, known id, full length": _plausible_v1,
        "truncated real frames": lambda n: _truncated(n, frames),
        "random bytes": lambda n: random.Random(1).randbytes(n),
    }


def time_feed(make: Callable[[], Any], chunks: list[bytes], repeats: int) -> tuple[float, int]:
    times, found = [], 0
    for _ in range(repeats):
        framer = make()
        t0 = time.perf_counter()
        found = sum(len(framer.feed(c)) for c in chunks)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), found


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--old-max-kb", type=int, default=1024, help="skip the old framer on bursts larger than this")
    ap.add_argument("--json", help="also write the headline figures here (for scripts/bench.py)")
    args = ap.parse_args()
    figures: dict[str, float] = {}
    frames = real_frames()
    stream = b"".join(frames)

    def new() -> Framer:
        return Framer(new_codec(1, 191))

    def old() -> OldFramer:
        return OldFramer(new_codec(1, 191))

    print(f"## Real stream: {len(frames)} frames, {len(stream)} bytes (median of {args.repeats})\n")
    print("| feed | old frames/s | new frames/s | new/old |")
    print("|---|---:|---:|---:|")
    for label, chunks in (("997-byte chunks", [stream[i : i + 997] for i in range(0, len(stream), 997)]),
                          ("one frame per feed", frames)):
        t_old, n_old = time_feed(old, chunks, args.repeats)
        t_new, n_new = time_feed(new, chunks, args.repeats)
        assert n_old == n_new == len(frames), (n_old, n_new)
        print(f"| {label} | {n_old / t_old:,.0f} | {n_new / t_new:,.0f} | {t_old / t_new:.2f} |")
        if label == "997-byte chunks":
            figures.update(frames_per_s_old=n_old / t_old, frames_per_s_new=n_new / t_new)
    figures["decode_frames_per_s"] = decode_rate(frames, args.repeats)
    print(f"\nDecoder (frames to typed samples, the real stream): {figures['decode_frames_per_s']:,.0f} frames/s")
    worst_new: list[float] = []
    worst_old: list[float] = []

    print(f"\n## Adversarial bursts, fed at once: us per byte (median of {args.repeats}), work units of the new one\n")
    print("| pattern | size | old us/B | new us/B | old/new | new CRC bytes/B | new candidates/B |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, make_bytes in patterns(frames).items():
        for kb in (64, 256, 1024):
            data = make_bytes(kb * 1024)
            t_new, _ = time_feed(new, [data], args.repeats)
            worst_new.append(t_new / len(data) * 1e6)
            f = new()
            f.feed(data)
            work = f"{f.crc_bytes / len(data):.2f} | {f.candidates / len(data):.2f}"
            if kb <= args.old_max_kb:
                t_old, _ = time_feed(old, [data], 1 if kb >= 1024 else args.repeats)
                worst_old.append(t_old / len(data) * 1e6)
                print(f"| {name} | {kb} KB | {t_old / len(data) * 1e6:.3f} | {t_new / len(data) * 1e6:.3f} "
                      f"| {t_old / t_new:.1f} | {work} |")
            else:
                print(f"| {name} | {kb} KB | (skipped) | {t_new / len(data) * 1e6:.3f} | | {work} |")
    figures["worst_us_per_byte_new"] = max(worst_new)
    if worst_old:
        figures["worst_us_per_byte_old"] = max(worst_old)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")


def decode_rate(frames: list[bytes], repeats: int) -> float:
    """Frames per second through the daemon's decoder (pymavlink message -> typed sample), median of repeats."""
    from companion.mavlink.decode import Decoder

    msgs = [m for f in [Framer(new_codec(1, 191))] for m in f.feed(b"".join(frames))]
    times = []
    for _ in range(repeats):
        dec = Decoder()
        t0 = time.perf_counter()
        for m in msgs:
            dec.decode(m)
        times.append(time.perf_counter() - t0)
    return len(msgs) / statistics.median(times)


if __name__ == "__main__":
    main()
