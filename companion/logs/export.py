"""``companion log export``: one table per channel, CSV (or Parquet when pyarrow is installed).

Columns: ``log_time_ns``, ``publish_time_ns``, then the record's fields flattened (``origin.lat_deg``,
``pos_ned_m.0`` ...). The raw MAVLink channels give one row per frame: ``msg_id``, ``sys``, ``comp``, ``length`` and
the frame in hex, ``log_time_ns`` the local time of its read (or send).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from companion.logs.layout import raw_entries
from companion.logs.mcapio import LogError, ScanReport, scan
from companion.logs.output import output_folder
from companion.mavlink.framing import frame_length


def flatten(value: Any, prefix: str, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            flatten(v, f"{prefix}.{k}" if prefix else k, out)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            flatten(v, f"{prefix}.{i}", out)
    else:
        out[prefix] = value


def _raw_row(frame: bytes) -> dict[str, Any]:
    if frame[:1] == b"\xfd" and len(frame) >= 10:
        sys_id, comp, msg_id = frame[5], frame[6], frame[7] | frame[8] << 8 | frame[9] << 16
    elif len(frame) >= 6:
        sys_id, comp, msg_id = frame[3], frame[4], frame[5]
    else:
        sys_id = comp = msg_id = -1
    return {"msg_id": msg_id, "sys": sys_id, "comp": comp, "length": len(frame), "frame_hex": frame.hex()}


def split_frames(data: bytes) -> list[bytes]:
    """The MAVLink frames of a raw message (one or more, concatenated)."""
    out, i = [], 0
    while i < len(data):
        n = frame_length(data, i)
        if n is None or i + n > len(data):
            out.append(data[i:])
            break
        out.append(data[i : i + n])
        i += n
    return out


def table_name(topic: str) -> str:
    return topic.strip("/").replace("/", ".") or "root"


def export(path: Path | str, out_dir: Path | str, fmt: str = "csv",
           progress: Callable[[float], None] | None = None) -> list[Path]:
    """Write one table per channel into ``out_dir``; the files written."""
    if fmt not in ("csv", "parquet"):
        raise LogError(f"--format {fmt!r}: csv or parquet")
    if fmt == "parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError as exc:
            raise LogError("--format parquet needs pyarrow (pip install pyarrow)") from exc
    out = Path(out_dir)
    output_folder(out)
    tables: dict[str, list[dict[str, Any]]] = {}
    rep = ScanReport(str(path))
    for r in scan(path, rep, progress):
        row: dict[str, Any] = {"log_time_ns": r.log_ns, "publish_time_ns": r.publish_ns}
        if r.encoding == "json":
            flatten(json.loads(r.data), "", row)
            tables.setdefault(r.topic, []).append(row)
            continue
        for log_ns, data in raw_entries(r.encoding, r.log_ns, r.data, r.topic):  # one row per frame, at its read's time
            for frame in split_frames(data):
                tables.setdefault(r.topic, []).append({"log_time_ns": log_ns, "publish_time_ns": r.publish_ns,
                                                       **_raw_row(frame)})
    written = []
    for topic, rows in sorted(tables.items()):
        columns: dict[str, None] = {}
        for row in rows:
            columns.update(dict.fromkeys(row))
        target = out / f"{table_name(topic)}.{fmt}"
        if fmt == "csv":
            with open(target, "w", newline="", encoding="utf-8") as f:
                w = csv.DictWriter(f, fieldnames=list(columns))
                w.writeheader()
                w.writerows(rows)
        else:
            pq.write_table(pa.Table.from_pylist(rows), target)
        written.append(target)
    return written
