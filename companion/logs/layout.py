"""Our MCAP layout: which topic carries what, and the writer every producer shares (daemon, replay, convert, SITL).

Every record carries both clocks: the flight controller's time (``time_us`` in the payload, and ``publish_time`` =
``time_us * 1000`` ns) and the local monotonic clock (``log_time``, ns, never going back within a file). Typed
channels are JSON (``message_encoding = "json"``) with a JSON Schema (``encoding = "jsonschema"``) generated from
the dataclass and named after it. The raw channels ``/mavlink/in`` and ``/mavlink/out`` hold every MAVLink frame
received and sent, exactly the bytes of each frame, no schema. Since layout 2 (``message_encoding =
"companion.mavlink-block"``, :mod:`companion.logs.rawblock`) a message is a block of the reads (in) or sends (out)
of up to ``RAW_BLOCK_NS`` of local time or ``RAW_BLOCK_BYTES``, each entry with its own local time and its bytes
(the complete frames of that read, or the one frame sent); layout 3 leaves out the CRCs the reader can compute
again (the block's mode 2, the same bytes back). Layout 1 (``message_encoding = "mavlink"``) had one
message per read or send holding its frames; both are read (:func:`raw_entries`), and a reader splits an entry's
frames by their own lengths. A replay feeds ``/mavlink/in``
through the daemon's own framer and decoder, read by read, each at its own time.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterable
from typing import IO, Any

from companion.logs import foxglove as fg
from companion.logs.mcapwrite import LeanWriter
from companion.logs.rawblock import RawBlockError, decode_block, encode_block
from companion.logs.schema import fast_dumps, float32_digits, schema_bytes, schema_name, to_jsonable
from companion.types import (
    AirData,
    AttitudeSetpoint,
    BaroSample,
    EngageEvent,
    EngageState,
    FcAttitude,
    FcHealth,
    FcPosition,
    FcReboot,
    FcStatus,
    GpsFix,
    ImuSample,
    MissionCurrent,
    MissionUpdate,
    ModeRequest,
    NavState,
    Sample,
    StepResult,
    TrackEstimate,
)

LAYOUT_VERSION = "3"
PROFILE = "companion-nav"
RAW_IN, RAW_OUT = "/mavlink/in", "/mavlink/out"
RAW_ENCODING_V1 = "mavlink"  # layout 1: a message per read or send
RAW_ENCODING = "companion.mavlink-block"  # layouts 2, 3: a block of reads or sends, each with its local time
RAW_BLOCK_NS = 1_000_000_000  # a raw block spans at most this much local time (and closes with each chunk)
RAW_BLOCK_BYTES = 64 * 1024  # ... and holds at most about this many bytes

SAMPLE_TOPICS: dict[type, str] = {
    ImuSample: "/samples/imu",
    GpsFix: "/samples/gps",
    AirData: "/samples/air_data",
    BaroSample: "/samples/baro",
    FcStatus: "/fc/status",
    FcHealth: "/fc/health",
    FcAttitude: "/fc/attitude",
    FcPosition: "/fc/position",
    FcReboot: "/fc/reboot",
    MissionUpdate: "/mission/update",
    MissionCurrent: "/mission/current",
}
# The views are written with float32's 9 significant digits (latitudes and longitudes in full): the decoded samples
# (their MAVLink sources are float32 or narrower integers, and every frame is in /mavlink/in anyway), the Foxglove
# messages, and the estimator's and guidance's internals (/diagnostics, below: some 30 values at the setpoint rate
# with the mission guidance, the largest channel of a flight at 15 MB/h in full, 32% less so). The core's outputs proper
# (/nav/estimate, setpoints, the tracker) and the truth keep every digit: they are what a replay is compared with,
# bit for bit.
float32_digits((ImuSample, GpsFix, AirData, BaroSample, FcStatus, FcHealth, FcAttitude, FcPosition, fg.LocationFix,
                fg.FrameTransform, fg.PoseInFrame, fg.Pose, fg.Vector3, fg.Quaternion),
               full=("lat_deg", "lon_deg", "latitude", "longitude"))
NAV, SETPOINT, MODE_REQUEST, ENGAGEMENT, TRACK, DIAGNOSTICS = (
    "/nav/estimate", "/guidance/setpoint", "/guidance/mode_request", "/engagement", "/nav/track", "/diagnostics")
LINK, RECORDER = "/link", "/recorder"
FG_GPS, FG_NAV, FG_FC, FG_TF, FG_POSE, FG_LOG = (
    "/foxglove/gps", "/foxglove/estimate", "/foxglove/fc_estimate", "/tf", "/foxglove/pose", "/log")
TRUTH, FG_TRUTH = "/truth/state", "/foxglove/truth"
# The channels a replay reproduces from the core's outputs, compared by `companion log replay --compare`.
OUTPUT_TOPICS = (NAV, SETPOINT, MODE_REQUEST, ENGAGEMENT, TRACK, DIAGNOSTICS)


@dataclasses.dataclass(frozen=True, slots=True)
class Diagnostics:
    """The estimator's and guidance's internals at one step, keyed ``nav.NAME`` and ``guidance.NAME``."""

    time_us: int
    values: dict[str, float]


float32_digits((Diagnostics,))


@dataclasses.dataclass(frozen=True, slots=True)
class LinkStatus:
    """The link's state (disconnected, connected, streaming) when it changed."""

    time_us: int
    state: str


@dataclasses.dataclass(frozen=True, slots=True)
class RecorderStatus:
    """What the recorder kept and lost so far (written at each file's end and whenever it drops records)."""

    time_us: int
    records: int
    dropped: int
    file_index: int
    reason: str


@dataclasses.dataclass(frozen=True, slots=True)
class TruthState:
    """The simulator's true state of the aircraft (SITL only)."""

    time_us: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_mps: tuple[float, float, float]
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    airspeed_tas_mps: float | None = None
    wind_ned_mps: tuple[float, float, float] | None = None


TOPIC_TYPES: dict[str, type] = {
    **{topic: cls for cls, topic in SAMPLE_TOPICS.items()},
    NAV: NavState, SETPOINT: AttitudeSetpoint, MODE_REQUEST: ModeRequest, ENGAGEMENT: EngageEvent,
    TRACK: TrackEstimate, DIAGNOSTICS: Diagnostics, LINK: LinkStatus, RECORDER: RecorderStatus,
    FG_GPS: fg.LocationFix, FG_NAV: fg.LocationFix, FG_FC: fg.LocationFix, FG_TF: fg.FrameTransform,
    FG_POSE: fg.PoseInFrame, FG_LOG: fg.Log, TRUTH: TruthState, FG_TRUTH: fg.LocationFix,
}
FOXGLOVE_TOPICS = tuple(t for t, cls in TOPIC_TYPES.items() if schema_name(cls).startswith("foxglove."))

_ENGAGE_LEVEL = {EngageState.CONTROLLING: fg.LOG_INFO, EngageState.WAITING: fg.LOG_WARNING,
                 EngageState.STANDBY: fg.LOG_INFO, EngageState.HOLDING: fg.LOG_INFO}


def sample_records(sample: Sample) -> list[tuple[str, Any]]:
    """The (topic, value) records one input sample makes: its typed channel, and a Foxglove one for positions."""
    out: list[tuple[str, Any]] = [(SAMPLE_TOPICS[type(sample)], sample)]
    if isinstance(sample, GpsFix) and sample.has_3d_fix:
        out.append((FG_GPS, fg.location_fix(sample.time_us, "gps", sample.lat_deg, sample.lon_deg, sample.alt_msl_m,
                                            sample.h_acc_m, sample.v_acc_m)))
    elif isinstance(sample, FcPosition):
        out.append((FG_FC, fg.location_fix(sample.time_us, "fc", sample.lat_deg, sample.lon_deg, sample.alt_msl_m)))
    elif isinstance(sample, FcReboot):
        out.append((FG_LOG, log_line(sample.time_us, fg.LOG_WARNING,
                                     f"flight controller rebooted (clock {sample.previous_time_us} -> "
                                     f"{sample.time_us} us)", "decoder")))
    return out


def nav_records(nav: NavState, foxglove: bool = True) -> list[tuple[str, Any]]:
    """The estimate, and (with ``foxglove``) its LocationFix, FrameTransform map -> base_link and PoseInFrame."""
    if not foxglove:
        return [(NAV, nav)]
    pose = fg.enu_flu_pose(nav.pos_ned_m, nav.roll_rad, nav.pitch_rad, nav.yaw_rad)
    t = fg.fc_time(nav.time_us)
    return [
        (NAV, nav),
        (FG_NAV, fg.location_fix(nav.time_us, "base_link", nav.lat_deg, nav.lon_deg, nav.alt_msl_m)),
        (FG_TF, fg.FrameTransform(t, "map", "base_link", pose.position, pose.orientation)),
        (FG_POSE, fg.PoseInFrame(t, "map", pose)),
    ]


# The StepResult fields result_records writes: a step with none of them set writes nothing (most steps: every
# sample between two setpoint ticks). tests/unit/test_log_tools.py checks the list against StepResult's fields.
RECORDED_RESULT_FIELDS = ("nav", "setpoint", "mode_request", "events", "track", "diagnostics")


def writes_nothing(step: StepResult) -> bool:
    """No record from this step (result_records would return none), found without building the list."""
    return (step.nav is None and step.setpoint is None and step.mode_request is None and not step.events
            and step.track is None and not step.diagnostics)


def result_records(result: StepResult, foxglove_nav: bool = True) -> list[tuple[str, Any]]:
    """The (topic, value) records of one step's outputs (nothing for an empty step); ``foxglove_nav`` false leaves
    out the Foxglove views of the estimate (the recorder thins them to ``[record] foxglove_hz``)."""
    out: list[tuple[str, Any]] = []
    if result.nav is not None:
        out += nav_records(result.nav, foxglove_nav)
    if result.setpoint is not None:
        out.append((SETPOINT, result.setpoint))
    if result.mode_request is not None:
        out.append((MODE_REQUEST, result.mode_request))
        out.append((FG_LOG, log_line(result.time_us, fg.LOG_INFO, f"mode request: {result.mode_request.reason}",
                                     "engage")))
    for event in result.events:
        out.append((ENGAGEMENT, event))
        out.append((FG_LOG, log_line(event.time_us, _ENGAGE_LEVEL[event.state],
                                     f"{event.state.value}: {event.reason}", "engage")))
    if result.track is not None:
        out.append((TRACK, result.track))
    if result.diagnostics:
        out.append((DIAGNOSTICS, Diagnostics(result.time_us, dict(result.diagnostics))))
    return out


class Thinning:
    """What the recorder leaves out, and only from the typed views (the raw channels keep every frame, so a replay
    is exact): input samples beyond ``sample_max_hz`` per type and instance (as PX4's logger caps its topics), and
    the Foxglove views of the estimate beyond ``foxglove_hz``. A period's last millisecond is slack for jitter."""

    def __init__(self, sample_max_hz: float, foxglove_hz: float) -> None:
        self._sample_us = 0 if sample_max_hz <= 0 else round(1e6 / sample_max_hz) - 1000
        self._nav_us = round(1e6 / foxglove_hz) - 1000
        self._last: dict[type | tuple[type, int], int] = {}
        self._instanced: dict[type, bool] = {}  # sample type -> it has an ``instance`` field (read once per type)
        self._nav_last = -(10**15)

    def sample_due(self, sample: Sample) -> bool:
        if not self._sample_us:
            return True
        cls = type(sample)
        instanced = self._instanced.get(cls)
        if instanced is None:  # (getattr with a default on a type without the field raises inside: slow)
            instanced = self._instanced[cls] = hasattr(sample, "instance")
        key = (cls, sample.instance) if instanced else cls  # type: ignore[union-attr]
        t, last = sample.time_us, self._last.get(key)
        if last is None or t < last or t - last >= self._sample_us:
            self._last[key] = t
            return True
        return False

    def nav_due(self, result: StepResult) -> bool:
        if result.nav is None:
            return False
        t = result.nav.time_us
        if t < self._nav_last or t - self._nav_last >= self._nav_us:
            self._nav_last = t
            return True
        return False


def raw_entries(encoding: str, log_ns: int, data: bytes, topic: str = "") -> list[tuple[int, bytes]]:
    """The (local time ns, bytes) of each read or send in a raw message of either layout (layout 1: the message
    itself, at its log time); :class:`~companion.logs.rawblock.RawBlockError` (naming the topic and the message's log
    time) for a block that is not one."""
    if encoding != RAW_ENCODING:
        return [(log_ns, data)]
    try:
        return decode_block(data)
    except RawBlockError as exc:
        raise RawBlockError(f"{topic or 'raw'} message at log time {log_ns / 1e9:.6f} s ({len(data)} bytes): "
                       f"damaged raw block: {exc}") from exc


def log_line(time_us: int, level: int, message: str, name: str) -> fg.Log:
    return fg.Log(fg.fc_time(time_us), level, message, name, "", 0)


class LogWriter:
    """An MCAP writer in our layout: channels made on first use, both clocks on every record, log_time kept in
    order, chunks closed by size (``chunk_bytes``) and on demand (:meth:`close_chunk`, which the recorder calls on a
    timer so that data is on disk within a second)."""

    def __init__(self, stream: IO[bytes], chunk_bytes: int = 128 * 1024, metadata: dict[str, str] | None = None,
                 zstd_level: int = 9) -> None:
        self.stream = stream
        # Chunks close by size here and on demand (the recorder's timer), so that the offset just past the last
        # complete record is known (cut_point): a failed write is cut back to it.
        self._writer = LeanWriter(stream, chunk_bytes, zstd_level)
        self._writer.start(profile=PROFILE, library=f"companion-nav layout {LAYOUT_VERSION}")
        self._schemas: dict[type, int] = {}
        self._channels: dict[str, int] = {}
        self._last_log_ns = 0
        self._blocks: dict[str, list[Any]] = {}  # raw topic -> [base log ns, FC time us, entries, bytes]
        self.records = 0
        self.pending = 0  # records in the open chunk
        if metadata:
            self._writer.add_metadata("companion", metadata)

    def _channel(self, topic: str, cls: type | None) -> int:
        cid = self._channels.get(topic)
        if cid is not None:
            return cid
        if cls is None:
            cid = self._writer.register_channel(topic, RAW_ENCODING, 0, {"direction": topic.rsplit("/", 1)[-1],
                                                                          "layout": LAYOUT_VERSION}, apart=True)
        else:
            sid = self._schemas.get(cls)
            if sid is None:
                sid = self._schemas[cls] = self._writer.register_schema(schema_name(cls), "jsonschema",
                                                                        schema_bytes(cls))
            cid = self._writer.register_channel(topic, "json", sid)
        self._channels[topic] = cid
        return cid

    def _log_ns(self, log_ns: int) -> int:
        log_ns = max(log_ns, self._last_log_ns)
        self._last_log_ns = log_ns
        return log_ns

    def write(self, topic: str, value: Any, log_ns: int, time_us: int | None = None) -> None:
        """One typed record; ``publish_time`` is the value's ``time_us`` (or ``time_us``) in ns."""
        cid = self._channel(topic, type(value))
        payload = fast_dumps(value)
        t_us = getattr(value, "time_us", None) if time_us is None else time_us
        if t_us is None:
            ts = getattr(value, "timestamp", None)
            t_us = 0 if ts is None else ts.sec * 1_000_000 + ts.nsec // 1000
        self._writer.add_message(cid, self._log_ns(log_ns), payload, max(int(t_us), 0) * 1000)
        self.records += 1
        self.pending += 1

    def write_many(self, records: Iterable[tuple[str, Any]], log_ns: int) -> None:
        for topic, value in records:
            self.write(topic, value, log_ns)

    def write_raw(self, topic: str, frame: bytes, log_ns: int, fc_time_us: int) -> None:
        """The bytes of one read (in) or send (out) at local time ``log_ns``, into the topic's open block: written
        as one message when it spans ``RAW_BLOCK_NS`` or holds ``RAW_BLOCK_BYTES``, and at each chunk's close."""
        block = self._blocks.get(topic)
        if block is not None and (log_ns - block[0] >= RAW_BLOCK_NS or block[3] + len(frame) > RAW_BLOCK_BYTES
                                  or log_ns < block[0]):
            self._write_block(topic, block)
            block = None
        if block is None:
            block = self._blocks[topic] = [log_ns, fc_time_us, [], 0]
        block[2].append((log_ns, bytes(frame)))
        block[3] += len(frame)
        self.records += 1

    def _write_block(self, topic: str, block: list[Any]) -> None:
        del self._blocks[topic]
        cid = self._channel(topic, None)
        self._writer.add_message(cid, self._log_ns(block[0]), encode_block(block[0], block[2]),
                                 max(block[1], 0) * 1000)
        self.pending += 1

    def write_raw_block(self, topic: str, block: bytes, log_ns: int, fc_time_us: int) -> None:
        """A raw block made already (a replay copying its source's), as one message, after the topic's open one."""
        open_block = self._blocks.get(topic)
        if open_block is not None:
            self._write_block(topic, open_block)
        cid = self._channel(topic, None)
        self._writer.add_message(cid, self._log_ns(log_ns), block, max(fc_time_us, 0) * 1000)
        self.pending += 1

    def flush_raw(self) -> None:
        """Write the open raw blocks."""
        for topic, block in list(self._blocks.items()):
            self._write_block(topic, block)

    def close_chunk(self) -> None:
        """Close the open chunk (the open raw blocks in it) and flush it to the file."""
        self.flush_raw()
        self._writer.flush()
        self.pending = 0

    def cut_point(self, file_size: int) -> int:
        """Where to cut a file whose writing failed: the last record boundary that is wholly in its ``file_size``
        bytes (writes are buffered: the last complete record handed over may not have reached the file)."""
        return max((b for b in self._writer.boundaries if b <= file_size), default=0)

    def finish(self) -> None:
        self.flush_raw()
        self._writer.finish()
        self.pending = 0
        self.stream.flush()


def metadata_for(config: Any) -> dict[str, str]:
    """The metadata record at each file's start: the configuration the core ran with (for replay)."""
    return {"layout": LAYOUT_VERSION, "config": json.dumps(to_jsonable(config), separators=(",", ":"))}
