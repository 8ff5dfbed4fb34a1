"""``companion log info``: what a log holds (channels, counts, rates, gaps), what it lost (truncation, drops), when
the companion was flying (engagement periods) and how healthy the estimate was. Works on a file without footer.

Typed channels count records, timed on the flight controller's clock (``publish_time``), which runs on across a
reboot of the flight controller (each ``/fc/reboot`` record adds the clock's jump back, so rates, gaps, spans and
engagement periods stay right). The raw channels count MAVLink frames (in either layout's raw encoding), timed on
that clock too: each read or send has its local time, which :class:`_FcClock` maps onto the FC clock by the typed
records (each has both). So a SITL flight flown 20x faster than real time has its frame rates and gaps per flight
second, like its typed channels, not 20x theirs. A file without typed records (a converted tlog) is timed on its
local clock."""

from __future__ import annotations

import bisect
import json
from array import array
from collections.abc import Callable
from pathlib import Path
from typing import Any

from companion.logs.export import split_frames
from companion.logs.layout import ENGAGEMENT, LINK, NAV, RAW_IN, RAW_OUT, RECORDER, SAMPLE_TOPICS, raw_entries
from companion.logs.mcapio import ScanReport, scan
from companion.logs.rawblock import RawBlockError
from companion.types import FcReboot

FC_REBOOT = SAMPLE_TOPICS[FcReboot]
GAP_FACTOR = 5.0  # a gap: an interval this many times the channel's median interval, and at least GAP_MIN_S
GAP_MIN_S = 0.5


class _Channel:
    __slots__ = ("count", "first_ns", "gaps", "intervals", "largest_gap_ns", "last_ns", "prev_ns", "schema")

    def __init__(self, schema: str) -> None:
        self.schema = schema
        self.count = 0
        self.first_ns = self.last_ns = self.prev_ns = 0  # the earliest and latest time (another writer's file may
        self.intervals: list[int] = []  # not be in order: its channel still spans first .. last), the one before
        self.gaps = 0
        self.largest_gap_ns = 0

    def add(self, t_ns: int, n: int = 1) -> None:
        if self.count:
            self.intervals.append(t_ns - self.prev_ns)
            self.first_ns, self.last_ns = min(self.first_ns, t_ns), max(self.last_ns, t_ns)
        else:
            self.first_ns = self.last_ns = t_ns
        self.prev_ns = t_ns
        self.count += n


class _FcClock:
    """The local clock mapped onto the FC clock, from the typed records: each carries both (its read's local time,
    its sample's FC time). Per read the newest FC time, kept non-decreasing; between two reads linear, before the
    first and after the last at the local clock's pace. Without any pair the local clock stands in."""

    def __init__(self) -> None:
        self.local = array("q")
        self.fc = array("q")

    def add(self, log_ns: int, fc_ns: int) -> None:
        if not self.local or log_ns > self.local[-1]:
            self.local.append(log_ns)
            self.fc.append(max(fc_ns, self.fc[-1]) if self.fc else fc_ns)
        elif log_ns == self.local[-1] and fc_ns > self.fc[-1]:
            self.fc[-1] = fc_ns

    def at(self, log_ns: int) -> int:
        local, fc = self.local, self.fc
        if not local:
            return log_ns
        i = bisect.bisect_right(local, log_ns)
        if i == 0:
            return fc[0] - (local[0] - log_ns)
        if i == len(local):
            return fc[-1] + (log_ns - local[-1])
        a, b = local[i - 1], local[i]
        return fc[i - 1] + (fc[i] - fc[i - 1]) * (log_ns - a) // (b - a)


def _periods(events: list[tuple[float, str]], end_s: float) -> list[list[float]]:
    out: list[list[float]] = []
    start: float | None = None
    for t, state in events:
        if state == "controlling" and start is None:
            start = t
        elif state != "controlling" and start is not None:
            out.append([start, t])
            start = None
    if start is not None:
        out.append([start, end_s])
    return out


def log_info(path: Path | str, progress: Callable[[float], None] | None = None) -> dict[str, Any]:
    """Everything ``log info`` reports, as data (times in seconds; FC time = the flight controller's clock)."""
    rep = ScanReport(str(path))
    channels: dict[str, _Channel] = {}
    engage: list[tuple[float, str]] = []
    links: list[tuple[float, str]] = []
    nav_total = nav_healthy = 0
    recorder: dict[str, Any] | None = None
    fc_first = fc_last = None
    damaged, first_damage = 0, ""
    reboots: list[float] = []  # when the FC's clock restarted, on the clock that runs on across reboots (s)
    offset_ns = 0  # what the reboots so far took off the FC's clock
    raw: dict[str, tuple[array[int], array[int]]] = {}  # per raw topic, each read's or send's local time, frames
    clock = _FcClock()
    for r in scan(path, rep, progress):
        ch = channels.get(r.topic)
        if ch is None:
            ch = channels[r.topic] = _Channel(r.schema_name)
        if r.topic in (RAW_IN, RAW_OUT):  # frames, at the local time of each read or send
            try:
                entries = raw_entries(r.encoding, r.log_ns, r.data, r.topic)
            except RawBlockError as exc:  # counted and said; the rest of the file still counts
                damaged += 1
                if damaged == 1:
                    first_damage = str(exc)
                continue
            times, frames = raw.setdefault(r.topic, (array("q"), array("I")))
            for log_ns, data in entries:
                times.append(log_ns)
                frames.append(len(split_frames(data)))
            continue
        if r.topic == FC_REBOOT:
            j = r.json()
            offset_ns += max(0, int(j["previous_time_us"]) - int(j["time_us"])) * 1000
            reboots.append((r.publish_ns + offset_ns) / 1e9)
        ch.add(r.publish_ns + offset_ns)
        if r.publish_ns:
            clock.add(r.log_ns, r.publish_ns + offset_ns)
        t_fc = (r.publish_ns + offset_ns) / 1e9
        fc_first = t_fc if fc_first is None else min(fc_first, t_fc)
        fc_last = t_fc if fc_last is None else max(fc_last, t_fc)
        if r.topic == NAV:
            nav_total += 1
            nav_healthy += bool(r.json()["healthy"])
        elif r.topic == ENGAGEMENT:
            engage.append((t_fc, r.json()["state"]))
        elif r.topic == LINK:
            links.append((t_fc, r.json()["state"]))
        elif r.topic == RECORDER:
            recorder = r.json()
    for topic, (times, frames) in raw.items():
        ch = channels[topic]
        for log_ns, n in zip(times, frames, strict=True):
            ch.add(clock.at(log_ns), n)
    table = []
    for topic, ch in sorted(channels.items()):
        iv = sorted(ch.intervals)
        median = iv[len(iv) // 2] if iv else 0
        limit = max(GAP_FACTOR * median, GAP_MIN_S * 1e9)
        gaps = [x for x in ch.intervals if x > limit]
        span_s = (ch.last_ns - ch.first_ns) / 1e9
        table.append({
            "topic": topic, "schema": ch.schema or "(raw MAVLink)", "count": ch.count,
            "rate_hz": (ch.count - 1) / span_s if span_s > 0 else None,
            "gaps": len(gaps), "largest_gap_s": max(gaps) / 1e9 if gaps else 0.0,
        })
    duration = ((rep.last_log_ns or 0) - (rep.first_log_ns or 0)) / 1e9
    return {
        "file": str(path),
        "complete": rep.complete,
        "integrity": rep.lost_text() + (f"; {damaged} raw block{'s' * (damaged != 1)} damaged (their frames "
                                         f"are not counted; the first: {first_damage})" if damaged else ""),
        "damaged_raw_blocks": damaged,
        "lost_bytes": rep.lost_bytes,
        "file_bytes": rep.file_bytes,
        "messages": rep.messages,
        "duration_s": duration,
        "fc_time_s": [fc_first, fc_last],
        "fc_reboots_s": reboots,
        "channels": table,
        "recorder_dropped": None if recorder is None else recorder["dropped"],
        "engagement_periods_fc_s": _periods(engage, fc_last or 0.0),
        "engagement_changes": len(engage),
        "link_changes": [[t, s] for t, s in links][-20:],
        "nav_healthy_fraction": nav_healthy / nav_total if nav_total else None,
    }


def info_text(d: dict[str, Any]) -> str:
    def f(v: Any, fmt: str = ".1f") -> str:
        return "-" if v is None else f"{v:{fmt}}"

    lines = [
        f"{d['file']}: {d['messages']} messages, {d['duration_s']:.1f} s (local clock), FC time "
        f"{f(d['fc_time_s'][0])} .. {f(d['fc_time_s'][1])} s, {d['file_bytes'] / 1e6:.2f} MB",
        *([f"flight controller rebooted at FC time {', '.join(f'{t:.1f}' for t in d['fc_reboots_s'])} s (its clock "
           "restarted; the FC times here run on across it)"] if d["fc_reboots_s"] else []),
        f"integrity: {d['integrity']}",
        "recorder drops: " + ("unknown (no /recorder record)" if d["recorder_dropped"] is None
                              else str(d["recorder_dropped"])),
        f"estimate healthy: {f(None if d['nav_healthy_fraction'] is None else 100 * d['nav_healthy_fraction'])} %",
        "engagement (controlling, FC time s): " + (", ".join(f"{a:.1f}-{b:.1f}" for a, b in
                                                           d["engagement_periods_fc_s"]) or "never"),
        "",
        f"{'topic':26s} {'schema':26s} {'count':>8s} {'rate Hz':>8s} {'gaps':>5s} {'largest s':>9s}",
    ]
    for c in d["channels"]:
        lines.append(f"{c['topic']:26s} {c['schema']:26s} {c['count']:8d} {f(c['rate_hz']):>8s} {c['gaps']:5d} "
                     f"{c['largest_gap_s']:9.2f}")
    return "\n".join(lines)


def info_json(d: dict[str, Any]) -> str:
    return json.dumps(d, indent=2)
