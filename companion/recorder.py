"""The flight recorder: a :class:`~companion.sink.StepSink` that writes MCAP files without ever blocking the loop.

The control loop only appends to a bounded queue (``record``, ``on_frame``, ``on_link_state``: a clock read, a
length check and an append; when the queue is full the record is dropped and counted). ``record`` also leaves out at
once what the writer would write nothing for: a sample that the typed channels' thinning (``[record] sample_max_hz``)
skips, with a step result that holds nothing (about four in five at PX4 rates, where each queued item costs both
threads a few microseconds; counted in the summary's ``thinned``). A writer thread drains it
every ``POLL_S``, turns samples and step results into records of our layout (:mod:`companion.logs.layout`) and
writes them through the ``mcap`` package's writer.

Idle points: the writer thread's serialisation holds the GIL, so the loop tells it when it is idle (:meth:`loop_idle`,
before it waits for input) and busy (:meth:`loop_busy`, as soon as input arrives). The writer works while the loop is
idle and, between two records, stops and waits while it is busy; it never defers longer than ``MAX_DEFER_S`` at a time
(then it writes what is queued, at least ``DEFER_BATCH`` records, before it looks again), so a loop that is never idle
still gets its whole log, at most ``MAX_DEFER_S`` later per wait. Measured with ``scripts/latency_tail.py``
(docs/performance.md): without this the writer's batch (about 9 ms for 300 records here) overlapped 81% of the slowest
1% of setpoints; with the daemon and the simulator at a real-time priority (so that the scheduler is out of the way) the
daemon's own share of the latency went from p99 1.85 to 1.11 ms (medians of 3 runs each, max 3.0-6.6 -> 1.3-1.9 ms); at
normal priority on a loaded machine the scheduler's waits hide it.

Crash safety: a chunk is closed when it holds ``chunk_bytes`` or is ``chunk_s`` old (real time), then flushed (and
fsynced), so a killed process loses at most the open chunk. The file being written is ``NAME.mcap.part``; it gets
its summary and footer and loses the ``.part`` on rotation (``rotate_bytes``, ``rotate_s``), on disarm (with
``armed_only``) and on :meth:`close` (the daemon's stop path, SIGTERM/SIGINT included). At start every
``*.mcap.part`` left in the folder by a crash is recovered: what is readable is rewritten as a valid ``NAME.mcap``
(written aside as ``NAME.mcap.recovering``, fsynced, renamed, and only then the leftover deleted: a recovery cut
short is done again at the next start) and what was lost is logged. A folder may be shared (two daemons, a study
that builds several services in one run folder): the file being written is held under an exclusive ``flock`` until
it is finished, and recovery leaves a locked ``.part`` alone (the kernel drops the lock of a process that dies,
SIGKILL included, so a real leftover is unlocked); two recorders that pick the same name in the same second both get
a file (the loser takes the next).

Disk care: before each file and at each chunk the oldest finished logs are deleted beyond ``max_files`` and
``max_total_bytes`` and to keep ``min_free_bytes`` free; when the floor cannot be kept, or a write fails (a full
disk), recording stops with one logged error and the file is cut back to its last complete chunk. Control goes on.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import errno
import fcntl
import logging
import os
import shutil
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from companion.config import CompanionConfig, RecordConfig
from companion.idle_gate import IdleGate
from companion.logs import foxglove as fg
from companion.logs.layout import (
    FG_LOG,
    LINK,
    RAW_IN,
    RAW_OUT,
    RECORDER,
    LinkStatus,
    LogWriter,
    RecorderStatus,
    Thinning,
    log_line,
    metadata_for,
    result_records,
    sample_records,
    writes_nothing,
)
from companion.logs.mcapio import LogError, recover
from companion.types import FcStatus, Sample, StepResult

log = logging.getLogger(__name__)

POLL_S = 0.05  # the writer thread wakes this often
MAX_DEFER_S = 0.1  # the longest the writer waits for the loop to be idle at a time
DEFER_BATCH = 50  # then it writes this many records before it waits again
DROP_REPORT_S = 1.0  # at most one drop report (a /recorder record and a /log line) per this long
PART = ".part"
OPEN_ATTEMPTS = 100  # names tried when another recorder in the folder takes each one first
_SAMPLE, _FRAME, _LINK = 0, 1, 2


def disk_free_bytes(path: Path) -> int:
    return shutil.disk_usage(path).free


def try_lock(f: IO[bytes]) -> bool | None:
    """Take an exclusive advisory lock on an open file, held until it is closed: True if taken, False if another
    open file holds it, None if this file cannot be locked (an injected opener's object without a descriptor, a
    file system without flock)."""
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    except (OSError, ValueError, AttributeError):  # io.UnsupportedOperation is an OSError and a ValueError
        return None
    return True


def still_at(path: Path, f: IO[bytes]) -> bool:
    """Whether ``path`` still names the file ``f`` has open (not renamed or unlinked by someone else meanwhile)."""
    try:
        named, held = os.stat(path), os.fstat(f.fileno())
        return (named.st_dev, named.st_ino) == (held.st_dev, held.st_ino)
    except (OSError, ValueError, AttributeError):
        return False


def hold_leftover(part: Path) -> IO[bytes] | None:
    """A ``.part`` opened and locked for recovery, or None when it is not to be recovered now: a live recorder holds
    its lock (or another one is recovering it)."""
    try:
        f = open(part, "rb")  # noqa: SIM115 (the caller closes it, which drops the lock)
    except FileNotFoundError:  # finished or recovered by its owner meanwhile
        return None
    except OSError as exc:
        log.error("could not recover %s now: %s; kept for the next start", part.name, exc)
        return None
    locked = try_lock(f)
    if locked is False or (locked and not still_at(part, f)):
        f.close()
        log.info("left %s alone: another recorder is writing it (or recovering it)", part.name)
        return None
    # locked, or the file system cannot lock (None): recovered as before, which is not safe in a shared folder
    return f


def _free_name(final: Path) -> Path:
    """``final``, or when a log of that name exists (a recovery that renamed its file but was cut short before it
    deleted the leftover, say) the first free ``NAME-recovered[-N].mcap``: a recovery never replaces a log."""
    candidate, n = final, 1
    while candidate.exists():
        candidate = final.with_name(f"{final.stem}-recovered{'' if n == 1 else f'-{n}'}.mcap")
        n += 1
    return candidate


@dataclasses.dataclass
class Recovered:
    name: str
    messages: int
    lost_bytes: int
    note: str


class Recorder:
    """Records every (sample, step result) pair, the raw frames and the link state into rotating MCAP files."""

    def __init__(
        self,
        cfg: RecordConfig,
        *,
        config: CompanionConfig | None = None,
        clock: Callable[[], float] = time.monotonic,
        disk_free: Callable[[Path], int] = disk_free_bytes,
        opener: Callable[[Path], IO[bytes]] | None = None,
        prefix: str = "companion",
    ) -> None:
        if not cfg.dir:
            raise ValueError("Recorder needs [record] dir")
        self.cfg = cfg
        self.dir = Path(cfg.dir)
        self._clock = clock
        self._disk_free = disk_free
        self._open = opener or (lambda p: open(p, "xb"))  # noqa: SIM115 (the writer thread closes it)
        self._prefix = prefix
        self._metadata = metadata_for(config) if config is not None else {"layout": "1"}
        self._queue: collections.deque[tuple[Any, ...]] = collections.deque()
        self._max_queue = cfg.queue_size
        self._stop = threading.Event()
        self._gate = IdleGate()  # the loop waits for input: the writer may hold the GIL
        # counters (the caller's thread writes `dropped`, the writer thread the rest)
        self.dropped = 0
        self.thinned = 0  # samples with an empty result that the thinning skips: never queued (the caller's count)
        self.records = 0
        self.skipped_disarmed = 0
        self.lost_after_failure = 0
        self.files_finished: list[str] = []
        self.recovered: list[Recovered] = []
        self.failed: str | None = None
        self.failed_at_us: int | None = None  # FC time of the newest sample when recording stopped
        # writer-thread state
        self._file: IO[bytes] | None = None
        self._lw: LogWriter | None = None
        self._path: Path | None = None
        self._file_index = 0
        self._opened_at_s = 0.0
        self._chunk_started = 0.0
        self._fc_time_us = 0
        self._armed = False
        self._thin_samples = Thinning(cfg.sample_max_hz, cfg.foxglove_hz)  # the caller's: which samples are due
        self._thin_views = Thinning(cfg.sample_max_hz, cfg.foxglove_hz)  # the writer's: the estimate's Foxglove views
        self._caller_fc_us = 0  # the newest sample's FC time, as the loop handed it over (the caller's)
        self._dropped_reported = 0
        self._drop_report_at = 0.0
        self.dir.mkdir(parents=True, exist_ok=True)
        self._recover_leftovers()
        self._thread = threading.Thread(target=self._run, name="recorder", daemon=True)
        self._thread.start()

    # -- the caller's side: never blocks, never raises ----------------------------------------------------------
    def record(self, sample: Sample, result: StepResult) -> None:
        self._caller_fc_us = sample.time_us
        if len(self._queue) >= self._max_queue:
            self.dropped += 1
            return
        due = self._thin_samples.sample_due(sample)
        if not due and writes_nothing(result) and not isinstance(sample, FcStatus):  # FcStatus: arming (armed_only)
            self.thinned += 1
            return
        self._queue.append((_SAMPLE, int(self._clock() * 1e9), sample, result, due))

    def on_frame(self, direction: str, frame: bytes) -> None:
        """A link tap: the MAVLink frames of one read (``"in"``) or one send (``"out"``), exactly as on the wire."""
        if not self.cfg.raw:
            return
        if len(self._queue) >= self._max_queue:
            self.dropped += 1
            return
        self._queue.append((_FRAME, int(self._clock() * 1e9), RAW_IN if direction == "in" else RAW_OUT,
                            bytes(frame), self._caller_fc_us))

    def on_link_state(self, state: str) -> None:
        if len(self._queue) >= self._max_queue:
            self.dropped += 1
            return
        self._queue.append((_LINK, int(self._clock() * 1e9), state, self._caller_fc_us))

    def loop_idle(self) -> None:
        """The loop is about to wait for input: the writer may work."""
        self._gate.idle()

    def loop_busy(self) -> None:
        """Input has arrived: the writer stops at its next record until :meth:`loop_idle` (or ``MAX_DEFER_S``)."""
        self._gate.busy()

    def _wait_idle(self) -> None:
        """In the writer thread, before each record: wait while the loop is busy (bounded); after a wait that ran out,
        the whole backlog and the chunk's close after it (+1), so that the close is not put off once more."""
        self._gate.wait(len(self._queue) + 1, MAX_DEFER_S, DEFER_BATCH)

    def attach(self, link: Any) -> None:
        """Tap a :class:`companion.mavlink.link.Link`'s frames (both ways) and state changes."""
        link.frame_taps.append(self.on_frame)
        link.state_taps.append(self.on_link_state)
        self._gate.input_waiting = getattr(link, "transport_has_input", None)  # step aside for input not yet read

    def close(self) -> None:
        """Write what is queued, finish the file (summary and footer) and stop the writer thread."""
        self._gate.idle()  # the loop has stopped: nothing to wait for
        self._stop.set()
        self._thread.join(timeout=30.0)

    def summary(self) -> dict[str, Any]:
        return {
            "dir": str(self.dir),
            "current": None if self._path is None else self._path.name,
            "files": list(self.files_finished[-20:]),
            "records": self.records + self.thinned,
            "thinned": self.thinned,
            "dropped": self.dropped,
            "skipped_disarmed": self.skipped_disarmed,
            "failed": self.failed,
            "failed_at_fc_s": None if self.failed_at_us is None else self.failed_at_us / 1e6,
            "lost_after_failure": self.lost_after_failure,
            "recovered": [dataclasses.asdict(r) for r in self.recovered],
        }

    # -- the writer thread --------------------------------------------------------------------------------------
    def _run(self) -> None:
        if not self.cfg.armed_only:
            self._guard(self._open_file)
        while True:
            stopping = self._stop.wait(POLL_S)
            self._guard(self._drain)
            self._guard(self._tick)
            if stopping:
                break
        self._guard(self._drain)
        self._guard(lambda: self._finish_file("recorder closed"))

    def _guard(self, fn: Callable[[], None]) -> None:
        try:
            fn()
        except OSError as exc:
            self._fail(f"write failed: {exc}")
        except Exception as exc:  # a recorder bug must not take the daemon down
            log.exception("recorder: %s", exc)
            self._fail(f"recorder error: {type(exc).__name__}: {exc}")

    def _drain(self) -> None:
        q = self._queue
        while q:
            self._wait_idle()
            item = q.popleft()
            kind = item[0]
            if kind == _SAMPLE:
                self._on_sample(item[1], item[2], item[3], item[4])
                continue
            self._fc_time_us = item[-1]
            lw = self._lw
            if lw is None:
                if self.failed is not None:
                    self.lost_after_failure += 1
                continue
            if kind == _FRAME:
                lw.write_raw(item[2], item[3], item[1], self._fc_time_us)
            else:
                lw.write(LINK, LinkStatus(self._fc_time_us, item[2]), item[1])
                lw.write(FG_LOG, log_line(self._fc_time_us, fg.LOG_INFO, f"link {item[2]}", "link"), item[1])
            self.records += 1

    def _on_sample(self, log_ns: int, sample: Sample, result: StepResult, due: bool) -> None:
        self._fc_time_us = sample.time_us
        if isinstance(sample, FcStatus) and sample.armed != self._armed:
            self._armed = sample.armed
            if self.cfg.armed_only and self.failed is None:
                if sample.armed:
                    self._open_file()
                else:
                    self._write_sample(log_ns, sample, result, due)
                    self._finish_file("disarmed")
                    return
        if self._lw is None:
            if self.failed is not None:
                self.lost_after_failure += 1
            else:
                self.skipped_disarmed += 1
            return
        self._write_sample(log_ns, sample, result, due)

    def _write_sample(self, log_ns: int, sample: Sample, result: StepResult, due: bool) -> None:
        lw = self._lw
        if lw is None:
            return
        if due:
            lw.write_many(sample_records(sample), log_ns)
        lw.write_many(result_records(result, self._thin_views.nav_due(result)), log_ns)
        self.records += 1

    def _tick(self) -> None:
        lw, f = self._lw, self._file
        if lw is None or f is None:
            return
        self._wait_idle()  # closing a chunk compresses and writes it
        now = time.monotonic()
        if now - self._drop_report_at >= DROP_REPORT_S:
            self._report_drops(lw, now)
        if now - self._chunk_started >= self.cfg.chunk_s:
            self._chunk_started = now
            lw.close_chunk()
            if self.cfg.fsync:
                os.fsync(f.fileno())
            self._keep_floor()
        if self._lw is not None and (f.tell() >= self.cfg.rotate_bytes
                                     or self._clock() - self._opened_at_s >= self.cfg.rotate_s):
            self._finish_file("rotation")
            self._open_file()

    def _report_drops(self, lw: LogWriter, now: float) -> None:
        if self.dropped <= self._dropped_reported:
            return
        self._drop_report_at = now
        new = self.dropped - self._dropped_reported
        self._dropped_reported = self.dropped
        log_ns = int(self._clock() * 1e9)
        lw.write(RECORDER, RecorderStatus(self._fc_time_us, self.records + self.thinned, self.dropped,
                                          self._file_index, "queue full"), log_ns)
        lw.write(FG_LOG, log_line(self._fc_time_us, fg.LOG_WARNING, f"recorder dropped {new} records "
                                  f"(queue full; {self.dropped} in all)", "recorder"), log_ns)
        log.warning("recorder: queue full, dropped %d records (%d in all)", new, self.dropped)

    # -- files --------------------------------------------------------------------------------------------------
    def _new_path(self) -> Path:
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        while True:
            self._file_index += 1
            path = self.dir / f"{self._prefix}-{stamp}-{self._file_index:03d}.mcap{PART}"
            if not path.exists() and not path.with_suffix("").exists():
                return path

    def _open_file(self) -> None:
        if self.failed is not None or self._lw is not None:
            return
        self._make_room()
        if self.failed is not None:
            return
        path, f = self._create_part()
        self._file, self._path = f, path
        self._lw = LogWriter(f, self.cfg.chunk_bytes, self._metadata, self.cfg.zstd_level)
        self._lw.close_chunk()
        self._opened_at_s = self._clock()
        self._chunk_started = time.monotonic()
        log.info("recording to %s", path.with_suffix(""))

    def _create_part(self) -> tuple[Path, IO[bytes]]:
        """Create the next free ``.part`` (exclusively) and lock it. Another recorder in the folder may take the
        same name first (the same second's stamp): then the next name, a bounded number of times."""
        for _ in range(OPEN_ATTEMPTS):
            path = self._new_path()
            try:
                f = self._open(path)
            except FileExistsError:
                continue
            locked = try_lock(f)
            if locked is None:
                # no lock (an injected opener's file, say): recording goes on, but a recorder starting in this
                # folder would take the file for a crash leftover
                log.debug("recorder: %s cannot be locked; not safe to share the folder", path.name)
            # a recorder starting up may have locked the file between our create and our lock and taken it for a
            # leftover (renamed or unlinked it): then it is not ours any more
            ours = locked is None or (locked and still_at(path, f))
            # the name was free when picked, but another recorder may have created, finished and renamed the same
            # NAME.mcap since (the .part is free again): ours would replace that log when finished. NAME.mcap only
            # ever comes from renaming NAME.mcap.part, which is ours now, so this check cannot go stale.
            if ours and not path.with_suffix("").exists():
                return path, f
            if ours:
                with contextlib.suppress(OSError):
                    path.unlink()
            with contextlib.suppress(OSError, ValueError):
                f.close()
        raise FileExistsError(errno.EEXIST, f"no free file name in {self.dir} after {OPEN_ATTEMPTS} tries")

    def _finish_file(self, reason: str) -> None:
        lw, f, path = self._lw, self._file, self._path
        if lw is None or f is None or path is None:
            return
        self._report_drops(lw, time.monotonic())
        lw.write(RECORDER, RecorderStatus(self._fc_time_us, self.records + self.thinned, self.dropped,
                                          self._file_index, reason), int(self._clock() * 1e9))
        lw.finish()
        if self.cfg.fsync:
            os.fsync(f.fileno())
        final = path.with_suffix("")  # drop ".part"
        os.replace(path, final)  # before the close drops the lock: a finished .part is never seen unlocked
        f.close()
        self._lw = self._file = self._path = None
        self.files_finished.append(final.name)
        log.info("flight log %s finished (%s)", final.name, reason)

    def _fail(self, reason: str) -> None:
        if self.failed is not None:
            return
        self.failed = reason
        self.failed_at_us = self._fc_time_us
        log.error("recording stopped: %s; control goes on (the file is cut back to its last complete chunk)",
                  reason)
        f, path, lw = self._file, self._path, self._lw
        self._lw = self._file = None
        if f is not None:
            with contextlib.suppress(OSError, ValueError):
                f.close()
        if path is not None and lw is not None:
            with contextlib.suppress(OSError):
                size = path.stat().st_size
                cut = lw.cut_point(size)
                if size > cut:  # only ever cut a partial record off
                    os.truncate(path, cut)

    def _logs(self) -> list[Path]:
        return sorted(p for p in self.dir.glob(f"{self._prefix}-*.mcap") if p.is_file())

    def _make_room(self) -> None:
        """Delete the oldest finished logs beyond the count and size limits and to keep the free-space floor."""
        cfg = self.cfg
        sizes: dict[Path, int] = {}
        for p in self._logs():
            with contextlib.suppress(FileNotFoundError):  # deleted meanwhile (another recorder in the folder)
                sizes[p] = p.stat().st_size
        logs = list(sizes)
        total = sum(sizes.values())
        free = self._disk_free(self.dir)
        while logs and ((cfg.max_files and len(logs) + 1 > cfg.max_files)
                        or (cfg.max_total_bytes and total + cfg.rotate_bytes > cfg.max_total_bytes)
                        or (cfg.min_free_bytes and free < cfg.min_free_bytes)):
            oldest = logs.pop(0)
            with contextlib.suppress(OSError):
                oldest.unlink()
                log.info("deleted the oldest flight log %s (%d bytes) to make room", oldest.name, sizes[oldest])
            total -= sizes[oldest]
            free += sizes[oldest]
        if cfg.min_free_bytes and free < cfg.min_free_bytes:
            self._fail(f"{free} bytes free in {self.dir}, below the floor of {cfg.min_free_bytes}")

    def _keep_floor(self) -> None:
        if self.cfg.min_free_bytes and self._disk_free(self.dir) < self.cfg.min_free_bytes:
            self._make_room()

    def _recover_leftovers(self) -> None:
        for part in sorted(self.dir.glob(f"*.mcap{PART}")):
            held = hold_leftover(part)
            if held is None:
                continue
            with held:  # locked while it is recovered: two recorders starting at once do not both take it
                self._recover(part)

    def _recover(self, part: Path) -> None:
        final = _free_name(part.with_suffix(""))
        try:
            # NAME.mcap appears only complete (written aside, then renamed), and the leftover goes only after it:
            # a recovery cut short, even by a power cut, loses nothing and is done again at the next start
            rep = recover(part, final, fsync=self.cfg.fsync)
        except (LogError, ValueError) as exc:  # not MCAP at all: set aside, never retried
            log.error("could not recover %s: %s; renamed *.bad", part.name, exc)
            with contextlib.suppress(OSError):
                part.rename(part.with_name(part.name + ".bad"))
            return
        except OSError as exc:  # a full disk, say: keep the leftover and try again at the next start
            log.error("could not recover %s now: %s; kept for the next start", part.name, exc)
            return
        note = (f"{rep.messages} messages recovered; lost the {rep.tail_lost_bytes} bytes after the last complete "
                f"chunk ({rep.error or 'no footer'})")
        if rep.damaged_chunks:  # not a crash's doing: the bytes are kept for whoever wants to look closer
            kept = part.with_name(part.name + ".damaged")
            part.rename(kept)
            note += f"; {rep.damage_text()}: the leftover is kept as {kept.name}"
        else:
            part.unlink()
        self.recovered.append(Recovered(final.name, rep.messages, rep.lost_bytes, note))
        log.warning("recovered the crash leftover %s -> %s: %s", part.name, final.name, note)
