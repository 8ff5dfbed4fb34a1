"""Where an MCAP file's records lie, for tests that damage bytes on purpose."""

from __future__ import annotations

from pathlib import Path

from mcap.records import Chunk
from mcap.stream_reader import StreamReader


def chunk_spans(path: Path) -> list[tuple[int, int]]:
    """(start, end) byte offsets of the file's complete chunk records, in file order."""
    spans: list[tuple[int, int]] = []
    with open(path, "rb") as f:
        records = StreamReader(f, emit_chunks=True).records
        while True:
            start = f.tell()
            try:
                rec = next(records, None)
            except Exception:  # a leftover's unfinished tail
                return spans
            if rec is None:
                return spans
            if isinstance(rec, Chunk):
                spans.append((start, f.tell()))
