"""``companion log replay``: re-run the core over a flight's raw MAVLink and write a new log; ``log convert``: a
MAVLink telemetry log (.tlog) into our layout.

The replay is the daemon again: the frames of each recorded read (``/mavlink/in``; for a .tlog, each frame not
sent by us) go into a :class:`~companion.service.CompanionService` (its link with the flight controller's lock, its
framer and decoder, a core from :func:`companion.factory.build_core`) on a memory transport, with the clock set to
the read's recorded ``log_time`` and the configuration recorded in the file (or another one: the way to tune on a
real flight). The same code and configuration give the same samples (FcReboot included) in the same order, so the
same outputs bit for bit. :func:`compare` prints the largest difference per output channel.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from companion.config import CompanionConfig
from companion.logs.layout import (
    OUTPUT_TOPICS,
    RAW_ENCODING,
    RAW_IN,
    RAW_OUT,
    LogWriter,
    Thinning,
    metadata_for,
    raw_entries,
    result_records,
    sample_records,
    writes_nothing,
)
from companion.logs.mcapio import LogError, ScanReport, read_metadata, scan
from companion.logs.output import new_file
from companion.logs.schema import from_jsonable, to_jsonable
from companion.mavlink.decode import Decoder
from companion.mavlink.dialect import new_codec
from companion.mavlink.framing import Framer
from companion.mavlink.tlog import read_tlog
from companion.types import Sample, StepResult

Progress = Callable[[float], None] | None
RAW_TOPICS = frozenset((RAW_IN, RAW_OUT))


def recorded_config(path: Path | str) -> CompanionConfig | None:
    meta = read_metadata(path)
    if "config" not in meta:
        return None
    config: CompanionConfig = from_jsonable(CompanionConfig, json.loads(meta["config"]))
    return config


Entry = tuple[str, int, int, bytes]  # topic, local time ns, FC time us (0: unknown), the bytes of one read or send
Reads = Iterator[tuple[bytes | None, list[Entry]]]  # a raw message of layout 2 to copy as is (or None), its entries


def _mcap_frames(path: Path | str, rep: ScanReport, progress: Progress) -> Reads:
    for r in scan(path, rep, progress, RAW_TOPICS):
        fc_us = r.publish_ns // 1000
        entries = [(r.topic, log_ns, fc_us, data)
                   for log_ns, data in raw_entries(r.encoding, r.log_ns, r.data, r.topic)]
        yield (r.data if r.encoding == RAW_ENCODING else None), entries


def _tlog_frames(path: Path | str, ours: tuple[int, int], progress: Progress) -> Reads:
    for unix_us, msg in read_tlog(path, progress):
        mine = (msg.get_srcSystem(), msg.get_srcComponent()) == ours
        yield None, [(RAW_OUT if mine else RAW_IN, unix_us * 1000, 0, bytes(msg.get_msgbuf()))]


def _copy_raw(lw: LogWriter, block: bytes | None, entries: list[Entry], fc_time_us: int) -> None:
    """Into the new log: a layout-2 block as it is (no decoding and encoding again), else each entry."""
    if not entries:
        return
    topic, log_ns, fc_us, _ = entries[0]
    if block is not None:
        lw.write_raw_block(topic, block, log_ns, fc_us or fc_time_us)
        return
    for topic, log_ns, fc_us, data in entries:
        lw.write_raw(topic, data, log_ns, fc_us or fc_time_us)


@dataclasses.dataclass
class ReplayResult:
    frames_in: int = 0
    samples: int = 0
    faults: int = 0
    outputs: dict[str, int] = dataclasses.field(default_factory=dict)
    source: ScanReport | None = None


class _ReplaySink:
    """The replayed daemon's sink: every (sample, step result) pair into the new log, thinned as the recorder does."""

    def __init__(self, lw: LogWriter, thin: Thinning, result: ReplayResult) -> None:
        self.lw, self.thin, self.result = lw, thin, result
        self.log_ns = 0

    def record(self, sample: Sample, step: StepResult) -> None:
        self.result.samples += 1
        if self.thin.sample_due(sample):
            self.lw.write_many(sample_records(sample), self.log_ns)
        if writes_nothing(step):
            return
        records = result_records(step, self.thin.nav_due(step))
        outputs = self.result.outputs
        for t, _ in records:
            outputs[t] = outputs.get(t, 0) + 1
        self.lw.write_many(records, self.log_ns)

    def close(self) -> None:
        pass


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _replay_config(config: CompanionConfig) -> CompanionConfig:
    """The configuration to fly again: no recorder or live view of its own, no signing key to find (the frames in
    the log passed the daemon's checks already)."""
    return dataclasses.replace(config, record=dataclasses.replace(config.record, dir=""),
                               live=dataclasses.replace(config.live, enabled=False),
                               signing=dataclasses.replace(config.signing, key_file=""))


def replay(src: Path | str, out: Path | str, config: CompanionConfig | None = None,
           progress: Progress = None, run_core: bool = True) -> ReplayResult:
    """Replay ``src`` (our .mcap or a .tlog) into ``out``; ``run_core=False`` only decodes (``log convert``).

    The replay is the daemon again: a :class:`~companion.service.CompanionService` (its link with the flight
    controller's lock, its decoder, a core from ``build_core``) on a memory transport and a clock set to each
    read's recorded ``log_time``, fed the frames of each recorded read; a poll with nothing to read comes first at
    that time, as the daemon's idle polls did (so a silence ends the link as it did in flight).
    """
    src = Path(src)
    is_tlog = src.suffix.lower() == ".tlog"
    if config is None:
        config = (None if is_tlog else recorded_config(src)) or CompanionConfig()
    result = ReplayResult(source=ScanReport(str(src)))
    ours = (config.link.system_id, config.link.component_id)
    if is_tlog:
        if not src.is_file():
            raise LogError(f"{src}: no such file")
        frames = _tlog_frames(src, ours, progress)
    else:
        assert result.source is not None
        frames = _mcap_frames(src, result.source, progress)
    # a replay thins as the recorder did; a conversion (offline, nothing to spare) keeps every decoded sample
    thin = Thinning(config.record.sample_max_hz if run_core else 0.0, config.record.foxglove_hz)
    with new_file(out, src) as f:
        lw = LogWriter(f, 1024 * 1024, metadata_for(config), zstd_level=3)
        if run_core:
            _fly_again(config, frames, lw, thin, result)
        else:
            _decode_only(frames, lw, thin, result)
        if result.frames_in == 0:  # nothing was replayed: no new log that looks like one
            raise LogError(f"{src}: no MAVLink frames to " + ("replay" if run_core else "convert") + (
                " (is it a MAVLink .tlog?)" if is_tlog else
                f" (its {RAW_IN} channel is empty: a log recorded by sitl run --direct holds none)"))
        lw.finish()
    return result


def _fly_again(config: CompanionConfig, reads: Reads, lw: LogWriter, thin: Thinning, result: ReplayResult) -> None:
    from companion.mavlink.transport import MemoryTransport
    from companion.service import CompanionService

    clock, tr = _Clock(), MemoryTransport()
    sink = _ReplaySink(lw, thin, result)
    service = CompanionService(_replay_config(config), tr, clock, sink=sink)
    step, feed, sent = service.step, tr.feed, tr.sent
    for block, entries in reads:
        _copy_raw(lw, block, entries, service.decoder.fc_time_us)
        for topic, log_ns, _, data in entries:
            if topic != RAW_IN:
                continue
            clock.t = log_ns / 1e9
            sink.log_ns = log_ns
            step(0.0)  # the daemon's idle poll at this time
            feed(data)
            step(0.0)
            sent.clear()
    # every frame fed was framed and handed to the link, which counts them by sender
    result.frames_in = sum(n for k, n in service.link.counters.items() if k.startswith("from_"))
    result.faults = sum(service.stats.faults.values())


def _decode_only(reads: Reads, lw: LogWriter, thin: Thinning, result: ReplayResult) -> None:
    decoder, framer = Decoder(), Framer(new_codec(255, 0))
    fc_time_us = 0
    for block, entries in reads:
        _copy_raw(lw, block, entries, fc_time_us)
        for topic, log_ns, _, data in entries:
            if topic != RAW_IN:
                continue
            msgs = framer.feed(data)
            result.frames_in += len(msgs)
            for msg in msgs:
                try:
                    samples = decoder.decode(msg)
                except Exception:  # one bad message costs that message
                    result.faults += 1
                    continue
                for sample in samples:
                    fc_time_us = sample.time_us
                    result.samples += 1
                    if thin.sample_due(sample):
                        lw.write_many(sample_records(sample), log_ns)


def _numbers(a: Any, b: Any, path: str, out: dict[str, float]) -> None:
    """The largest |a - b| per field; inf where they differ otherwise (type, string, length)."""
    if isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or a is None or b is None:
        if a != b:
            out[path] = math.inf
        return
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        d = abs(float(a) - float(b))
        if math.isnan(d):
            d = math.inf
        if d > out.get(path, 0.0):
            out[path] = d
        return
    if isinstance(a, dict) and isinstance(b, dict):
        for k in a.keys() | b.keys():
            _numbers(a.get(k), b.get(k), f"{path}.{k}", out)
        return
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _numbers(x, y, f"{path}[{i}]", out)
        return
    if a != b:
        out[path] = math.inf


def compare(recorded: Path | str, replayed: Path | str) -> dict[str, dict[str, Any]]:
    """Per output channel: record counts in both files and the largest difference (0.0 = identical)."""
    def outputs(path: Path | str) -> dict[str, list[bytes]]:
        got: dict[str, list[bytes]] = {t: [] for t in OUTPUT_TOPICS}
        for r in scan(path, topics=frozenset(OUTPUT_TOPICS)):
            got[r.topic].append(r.data)
        return got

    a, b = outputs(recorded), outputs(replayed)
    report: dict[str, dict[str, Any]] = {}
    for topic in OUTPUT_TOPICS:
        ra, rb = a[topic], b[topic]
        diffs: dict[str, float] = {}
        for x, y in zip(ra, rb, strict=False):
            if x != y:
                _numbers(json.loads(x), json.loads(y), "", diffs)
        largest = max(diffs.values(), default=0.0)
        if len(ra) != len(rb):
            largest = math.inf
        worst = max(diffs, key=lambda k: diffs[k]).lstrip(".") if diffs else ""
        report[topic] = {"recorded": len(ra), "replayed": len(rb), "max_abs_diff": largest, "field": worst}
    return report


def compare_text(report: dict[str, dict[str, Any]]) -> str:
    lines = [f"{'channel':24s} {'recorded':>9s} {'replayed':>9s} {'largest difference':>20s}  field"]
    for topic, r in report.items():
        lines.append(f"{topic:24s} {r['recorded']:9d} {r['replayed']:9d} {r['max_abs_diff']:20.6g}  {r['field']}")
    return "\n".join(lines)


def config_json(config: CompanionConfig) -> str:
    return json.dumps(to_jsonable(config), indent=2)
