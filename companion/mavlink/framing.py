"""Find MAVLink frames in a byte stream, resynchronising one byte past any false start.

pymavlink's own stream parser drops the bytes of a frame that fails its CRC, and with them any good frame that
began inside it (a stray 0xFD in line noise swallows up to 280 bytes). This framer does what the C library does:
on a bad frame it moves one byte past the false magic and looks again, so a single corrupt byte costs one frame.
Frames of message ids the dialect does not know cannot be CRC-checked and are dropped the same way.
Frames are decoded (CRC checked) by pymavlink's generated ``decode``.
"""

from __future__ import annotations

from typing import Any

from companion.mavlink.dialect import mavlink

MAGIC_V1 = 0xFE
MAGIC_V2 = 0xFD
MAX_BUFFER = 1 << 16


def frame_length(buf: bytes | bytearray, i: int) -> int | None:
    """Length of the MAVLink frame starting at buf[i]; None if too little is there yet or no magic at i."""
    if i + 3 > len(buf):
        return None
    if buf[i] == MAGIC_V2:
        return 12 + buf[i + 1] + (13 if buf[i + 2] & 0x01 else 0)
    if buf[i] == MAGIC_V1:
        return 8 + buf[i + 1]
    return None


class Framer:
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
            if buf[i] != MAGIC_V2 and buf[i] != MAGIC_V1:
                j1, j2 = buf.find(MAGIC_V2, i), buf.find(MAGIC_V1, i)
                j = min(j for j in (j1, j2, n) if j >= 0)
                self.skipped_bytes += j - i
                i = j
                continue
            length = frame_length(buf, i)
            if length is None or i + length > n:
                break  # wait for the rest of the frame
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
                # An id this dialect lacks has no CRC_EXTRA, so pymavlink cannot check its CRC: such a "frame" may
                # be a false start, and is not trusted to consume the bytes after it.
                self.unknown_ids += 1
                i += 1
                continue
            out.append(msg)
            i += length
        del buf[:i]
        if len(buf) > MAX_BUFFER:
            self.skipped_bytes += len(buf)
            buf.clear()
        return out
