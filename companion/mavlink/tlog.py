"""Read MAVLink telemetry logs (.tlog): each frame preceded by its 8-byte big-endian UNIX time in microseconds."""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from companion.mavlink.dialect import new_codec
from companion.mavlink.framing import frame_length

PROGRESS_EVERY_BYTES = 1 << 20


def read_tlog(path: Path | str, progress: Callable[[float], None] | None = None) -> Iterator[tuple[int, Any]]:
    """(unix_us, message) for every frame that parses; the rest is skipped, as a tlog reader must. ``progress`` is
    told the fraction read about every MiB."""
    data = Path(path).read_bytes()
    codec = new_codec(255, 0)
    i, n = 0, len(data)
    next_progress = PROGRESS_EVERY_BYTES
    while i + 9 <= n:
        if progress is not None and i >= next_progress:
            next_progress = i + PROGRESS_EVERY_BYTES
            progress(i / n)
        (unix_us,) = struct.unpack_from(">Q", data, i)
        length = frame_length(data, i + 8)
        if length is None or i + 8 + length > n:
            i += 1  # not a frame here: resynchronise byte by byte
            continue
        frame = data[i + 8 : i + 8 + length]
        msgs = codec.parse_buffer(frame) or []
        for msg in msgs:
            if msg.get_type() != "BAD_DATA":
                yield unix_us, msg
        i += 8 + length
