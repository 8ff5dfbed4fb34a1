"""The flight recorder: channels, schemas, both clocks, drops, rotation, armed-only, disk care, crash recovery."""

from __future__ import annotations

import dataclasses
import errno
import io
import json
import logging
import math
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
from _mcap_bytes import chunk_spans
from _sitl_flight import flight_config, start_flight
from mcap.reader import make_reader

from companion import recorder as recorder_module
from companion.config import RecordConfig
from companion.logs import foxglove as fg
from companion.logs import layout
from companion.logs.export import split_frames
from companion.logs.mcapio import ScanReport, scan
from companion.logs.schema import dataclass_schema, fast_dumps
from companion.recorder import Recorder
from companion.types import (
    Autopilot,
    EngageEvent,
    EngageState,
    FcStatus,
    GpsFix,
    HeightDatum,
    ImuSample,
    NavOrigin,
    NavState,
    StepResult,
)


def euler_ned_frd(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), \
        math.sin(yaw)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def quat_matrix(q: fg.Quaternion) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def test_enu_flu_pose_is_the_ned_frd_pose_seen_from_enu() -> None:
    T = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]])  # NED -> ENU
    F = np.diag([1, -1, -1])  # FLU -> FRD
    rng = np.random.default_rng(1)
    for _ in range(200):
        roll, pitch, yaw = rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5), rng.uniform(-math.pi, math.pi)
        pose = fg.enu_flu_pose((1.0, 2.0, -3.0), roll, pitch, yaw)
        expected = T @ euler_ned_frd(roll, pitch, yaw) @ F
        assert np.max(np.abs(quat_matrix(pose.orientation) - expected)) < 1e-12
        q = pose.orientation
        assert abs(q.x**2 + q.y**2 + q.z**2 + q.w**2 - 1.0) < 1e-12
        assert (pose.position.x, pose.position.y, pose.position.z) == (2.0, 1.0, 3.0)
    # flying north, wings level: the nose (FLU x) points along ENU y, a 90 degree turn about up
    q = fg.enu_flu_pose((0.0, 0.0, 0.0), 0.0, 0.0, 0.0).orientation
    assert (q.x, q.y) == (0.0, 0.0) and q.z == pytest.approx(math.sqrt(0.5), abs=1e-15)
    assert q.w == pytest.approx(math.sqrt(0.5), abs=1e-15)
    # flying east, nose 10 degrees up: FLU pitch is negative about y
    q = fg.enu_flu_pose((0.0, 0.0, 0.0), 0.0, math.radians(10.0), math.pi / 2).orientation
    assert (q.x, q.z) == (0.0, 0.0) and q.y == pytest.approx(-math.sin(math.radians(5.0)), abs=1e-15)


def test_schemas_are_generated_from_the_dataclasses() -> None:
    s = dataclass_schema(GpsFix)
    assert s["title"] == "companion.GpsFix"
    assert s["properties"]["lat_deg"] == {"type": "number"}
    assert s["properties"]["satellites"] == {"anyOf": [{"type": "integer"}, {"type": "null"}]}
    assert "hdop" not in s["required"] and "lat_deg" in s["required"]
    nav = dataclass_schema(NavState)
    assert nav["properties"]["pos_ned_m"]["minItems"] == 3 == nav["properties"]["pos_ned_m"]["maxItems"]
    assert nav["properties"]["origin"]["properties"]["datum"] == {"type": "string", "enum": ["amsl", "ellipsoid"]}
    assert dataclass_schema(fg.LocationFix)["title"] == "foxglove.LocationFix"


def test_views_have_float32_digits_and_the_core_outputs_every_digit() -> None:
    # GIVEN float32 sensor values (what MAVLink carries) in a sample, a Foxglove pose, and the core's estimate
    f32 = [float(np.float32(v)) for v in (0.30315762758255005, -9.99113655090332, 0.0017531050834804773)]
    imu = ImuSample(1000, (f32[0], f32[1], 15.0), (f32[2], 0.0, -0.0))
    gps = GpsFix(1000, 3, 147.3977423, -8.5479832, 500.123, 15.0, 1.5707963267948966, 14, 0.8, 1.2)
    text = json.loads(fast_dumps(imu))
    # THEN a sample's floats are at most 9 significant digits, and give the float32 values back exactly
    assert [float(np.float32(v)) for v in text["accel_frd_mps2"][:2]] == f32[:2]
    assert float(np.float32(text["gyro_frd_radps"][0])) == f32[2]
    assert all(isinstance(v, float) for v in text["accel_frd_mps2"] + text["gyro_frd_radps"])  # 15.0, not 15
    assert b"0.303157628," in fast_dumps(imu)
    # latitudes and longitudes keep every digit (1e-7 degree at 147 needs 10)
    fix = json.loads(fast_dumps(gps))
    assert fix["lat_deg"] == 147.3977423 and fix["lon_deg"] == -8.5479832 and fix["course_rad"] == 1.57079633
    loc = json.loads(fast_dumps(fg.location_fix(1000, "gps", 147.3977423, -8.5479832, 500.123)))
    assert loc["latitude"] == 147.3977423 and loc["longitude"] == -8.5479832
    # the core's estimate keeps repr precision: JSON gives the double back bit for bit
    nav = dataclasses.replace(_nav(), roll_rad=0.1 + 0.2, pos_ned_m=(1 / 3, 2 / 3, -1e-17))
    back = json.loads(fast_dumps(nav))
    assert back["roll_rad"] == 0.1 + 0.2 and back["pos_ned_m"] == [1 / 3, 2 / 3, -1e-17]


def test_diagnostics_have_9_digits_and_a_key_with_inf_in_it_keeps_the_fast_path() -> None:
    # GIVEN the guidance's internals, one key with the letters "inf" in it, one value non-finite in a second record
    values = {"guidance.infeasible": 0.0, "guidance.cross_track_m": -0.26422888166108666, "nav.tr_tas": 1e-30}
    text = fast_dumps(layout.Diagnostics(1000, values))
    # THEN each float has at most 9 significant digits (the key did not send it down the full-precision path)
    assert text == b'{"time_us":1000,"values":{"guidance.infeasible":0.0,"guidance.cross_track_m":-0.264228882,' \
        b'"nav.tr_tas":1e-30}}'
    assert json.loads(text)["values"]["guidance.cross_track_m"] == -0.264228882
    # and a real NaN or infinity still becomes null (JSON has none), an int value is written as an int
    back = json.loads(fast_dumps(layout.Diagnostics(1000, {"nav.tr_gps_pos": math.nan, "guidance.wp_index": 2,
                                                    "nav.x": -math.inf})))
    assert back["values"] == {"nav.tr_gps_pos": None, "guidance.wp_index": 2, "nav.x": None}


def test_a_non_finite_float_in_a_tuple_is_written_as_null() -> None:
    # a NaN from a broken sensor must not stop the recorder (the fallback writer did not look into tuples)
    text = json.loads(fast_dumps(ImuSample(1000, (math.nan, 0.0, math.inf), (0.0, 0.0, 0.0))))
    assert text["accel_frd_mps2"] == [None, 0.0, None]


def _nav() -> NavState:
    return NavState(time_us=1000, lat_deg=47.3977423, lon_deg=8.5463823, alt_msl_m=500.0, pos_ned_m=(0.0, 0.0, 0.0),
                    vel_ned_mps=(0.0, 15.0, 0.0), roll_rad=0.0, pitch_rad=0.0, yaw_rad=1.5, airspeed_cas_mps=15.0,
                    airspeed_tas_mps=None, source="passthrough", healthy=True,
                    origin=NavOrigin(47.3977427, 8.5455942, 500.0, HeightDatum.AMSL))


def read_all(path: Path) -> tuple[dict[str, list[Any]], dict[str, str], Any]:
    """topic -> [(log_time, publish_time, data)], topic -> schema name, summary: with the mcap package's reader."""
    out: dict[str, list[Any]] = {}
    names: dict[str, str] = {}
    validators: dict[int, Any] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, message.publish_time, message.data))
            names[channel.topic] = schema.name if schema else ""
            if schema is not None:
                v = validators.get(schema.id)
                if v is None:
                    v = validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
                v.validate(json.loads(message.data))
    return out, names, summary


def raw_frames(messages: list[Any]) -> list[bytes]:
    """The frames of a raw channel's messages (blocks of reads, each the frames of one read or one send)."""
    return [f for log_ns, _, data in messages for _, entry in layout.raw_entries(layout.RAW_ENCODING, log_ns, data)
            for f in split_frames(entry)]


@pytest.fixture(scope="module")
def flight_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any], dict[str, Any]]:
    d = tmp_path_factory.mktemp("rec")
    flight = start_flight(flight_config(d))
    flight.fly(60.0)
    flight.service.sink.close()
    rec = flight.service.sink.summary()  # type: ignore[attr-defined]
    (path,) = sorted(d.glob("*.mcap"))
    return path, flight.service.summary(), rec


def test_a_recorded_flight_reads_with_the_mcap_reader(flight_log: tuple[Path, dict[str, Any], dict[str, Any]],
                                                       shared_data: Path) -> None:
    path, service, rec = flight_log
    data, names, summary = read_all(path)
    assert rec["dropped"] == 0 and rec["failed"] is None and rec["records"] > 5000
    for cls, topic in layout.SAMPLE_TOPICS.items():
        if topic in data:
            assert names[topic] == f"companion.{cls.__name__}"
    assert {"/samples/imu", "/samples/gps", "/fc/attitude", "/fc/status", "/nav/estimate", "/guidance/setpoint",
            "/engagement", "/mavlink/in", "/mavlink/out", "/link", "/tf", "/foxglove/pose", "/foxglove/gps",
            "/foxglove/estimate", "/foxglove/fc_estimate", "/log", "/recorder"} <= set(data)
    assert names["/tf"] == "foxglove.FrameTransform" and names["/foxglove/pose"] == "foxglove.PoseInFrame"
    assert names["/foxglove/gps"] == "foxglove.LocationFix" and names["/log"] == "foxglove.Log"
    assert names["/mavlink/in"] == ""
    # every setpoint the daemon sent is recorded, as a typed record and as the frame that went out
    assert len(data["/guidance/setpoint"]) == service["setpoints_sent"] > 1000
    out_ids = [frame[7] | frame[8] << 8 | frame[9] << 16 for frame in raw_frames(data["/mavlink/out"])]
    assert out_ids.count(82) == service["setpoints_sent"]
    # both clocks: publish_time is the FC time of the payload, log_time the (simulated) local clock, in order
    for _, pub, raw in data["/nav/estimate"]:
        assert pub == json.loads(raw)["time_us"] * 1000
    all_log = sorted(t for recs in data.values() for t, _, _ in recs)
    assert all_log[0] >= 100 * 10**9 and all_log[-1] <= 161 * 10**9
    with open(path, "rb") as f:
        times = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    assert times == sorted(times)
    assert summary.statistics.message_count == sum(len(v) for v in data.values())
    # the Foxglove views of the estimate are thinned to about foxglove_hz = 10 (from 25 Hz estimates)
    assert 0.3 * len(data["/nav/estimate"]) <= len(data["/tf"]) <= 0.4 * len(data["/nav/estimate"])
    # every Foxglove-typed record validates against the schemas Foxglove publishes
    folder = shared_data / "foxglove-jsonschema"
    schemas = {n: jsonschema.Draft7Validator(json.loads((folder / f"{n}.json").read_text()))
               for n in ("LocationFix", "FrameTransform", "PoseInFrame", "Log")}
    checked = 0
    for topic in layout.FOXGLOVE_TOPICS:
        for _, _, raw in data.get(topic, []):
            schemas[names[topic].removeprefix("foxglove.")].validate(json.loads(raw))
            checked += 1
    assert checked > 1000
    engaged = [json.loads(r)["state"] for _, _, r in data["/engagement"]]
    assert "controlling" in engaged


def sample_result(t_us: int) -> tuple[ImuSample, StepResult]:
    return ImuSample(t_us, (0.0, 0.0, -9.8), (0.0, 0.0, 0.0)), StepResult(t_us)


def test_what_the_thinning_skips_is_never_queued_and_the_file_is_the_same(tmp_path: Path,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    # GIVEN a 250 Hz IMU at the default view rate (12.5 Hz), every 25th step with an estimate (a setpoint tick)
    monkeypatch.setattr(recorder_module, "MAX_DEFER_S", 60.0)
    rec = Recorder(RecordConfig(dir=str(tmp_path), fsync=False, sample_max_hz=12.5))
    rec.loop_busy()  # the writer waits: what the loop queued can be counted
    expected = layout.Thinning(12.5, 10.0)
    due = nav = 0
    for k in range(1000):
        t_us = k * 4000
        imu, empty = sample_result(t_us)
        result = StepResult(t_us, nav=dataclasses.replace(_nav(), time_us=t_us)) if k % 25 == 0 else empty
        due += expected.sample_due(imu)
        nav += result.nav is not None
        rec.record(imu, result)
    # THEN only the due samples and the steps with an output were queued; the rest counted as thinned
    queued = len(rec._queue)
    assert 0 < queued < 200 and rec.thinned == 1000 - queued
    rec.loop_idle()
    rec.close()
    s = rec.summary()
    assert s["records"] == 1000 and s["thinned"] == rec.thinned and s["dropped"] == 0
    # AND the file holds what the writer thinning alone gave before: every due sample, every estimate
    data, _, _ = read_all(next(tmp_path.glob("*.mcap")))
    assert len(data["/samples/imu"]) == due == 50 and len(data["/nav/estimate"]) == nav == 40


def test_a_full_queue_drops_and_counts_and_says_so(tmp_path: Path) -> None:
    rec = Recorder(RecordConfig(dir=str(tmp_path), queue_size=100, fsync=False, sample_max_hz=0))
    t0 = time.perf_counter()
    for k in range(20_000):
        rec.record(*sample_result(k * 1000))
    caller_s = time.perf_counter() - t0
    rec.close()
    s = rec.summary()
    assert s["dropped"] > 10_000 and s["records"] + s["dropped"] == 20_000
    assert caller_s < 1.0  # never waits for the writer
    data, _, _ = read_all(next(tmp_path.glob("*.mcap")))
    assert len(data["/samples/imu"]) == s["records"]
    status = json.loads(data["/recorder"][-1][2])
    assert status["dropped"] == s["dropped"]
    assert any("dropped" in json.loads(r)["message"] for _, _, r in data["/log"])


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_rotation_by_time_and_size_leaves_only_complete_files(tmp_path: Path) -> None:
    clock = Clock()
    rec = Recorder(RecordConfig(dir=str(tmp_path), rotate_s=10.0, rotate_bytes=1024 * 1024, fsync=False,
                                chunk_s=0.05, sample_max_hz=0), clock=clock)
    for k in range(300):
        clock.t = k * 0.1  # 30 s of records: three files by time
        rec.record(*sample_result(k * 100_000))
        if k % 50 == 0:
            time.sleep(0.12)
    rec.close()
    files = sorted(tmp_path.glob("*.mcap"))
    assert 3 <= len(files) <= 4 and not list(tmp_path.glob("*.part"))
    total = 0
    for p in files:
        data, _, summary = read_all(p)
        assert summary is not None
        total += len(data.get("/samples/imu", []))
    assert total == 300


def test_armed_only_records_a_file_per_arming(tmp_path: Path) -> None:
    rec = Recorder(RecordConfig(dir=str(tmp_path), armed_only=True, fsync=False, sample_max_hz=0))

    def status(t_us: int, armed: bool) -> None:
        rec.record(FcStatus(t_us, Autopilot.ARDUPILOT, "GUIDED", 15, armed, True, 4), StepResult(t_us))

    status(0, False)
    rec.record(*sample_result(1000))
    time.sleep(0.15)
    assert not list(tmp_path.iterdir())
    status(2000, True)
    for k in range(10):
        rec.record(*sample_result(3000 + k))
    status(4000, False)
    rec.record(*sample_result(5000))
    status(6000, True)
    rec.record(*sample_result(7000))
    rec.close()
    files = sorted(tmp_path.glob("*.mcap"))
    assert len(files) == 2
    first, _, _ = read_all(files[0])
    assert len(first["/samples/imu"]) == 10 and len(first["/fc/status"]) == 2
    assert rec.summary()["skipped_disarmed"] == 3


class FullDisk(io.BufferedWriter):
    """A file on a disk with ``room`` bytes left: writes beyond fail with ENOSPC."""

    def __init__(self, path: Path, room: int) -> None:
        super().__init__(io.FileIO(path, "w"))
        self.room = room

    def write(self, b: Any) -> int:
        if self.tell() + len(b) > self.room:
            raise OSError(errno.ENOSPC, "No space left on device")
        return super().write(b)


def test_a_full_disk_stops_recording_once_and_control_goes_on(tmp_path: Path,
                                                               caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    cfg = flight_config(tmp_path, chunk_s=0.05, fsync=False, min_free_bytes=0)
    opened: list[FullDisk] = []

    def opener(path: Path) -> FullDisk:
        opened.append(FullDisk(path, 150_000))
        return opened[-1]

    rec = Recorder(cfg.record, config=cfg, opener=opener)
    flight = start_flight(cfg, sink=rec)
    for _ in range(30):
        flight.fly(1.0)
        time.sleep(0.06)  # the writer closes a chunk
    sent = flight.service.summary()["setpoints_sent"]
    flight.fly(10.0)
    assert flight.service.summary()["setpoints_sent"] >= sent + 240  # control went on at 25 Hz
    rec.close()
    s = rec.summary()
    assert s["failed"] and "No space left" in s["failed"] and s["lost_after_failure"] > 0
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR and r.name == "companion.recorder"]
    assert len(errors) == 1
    assert flight.service.summary()["faults"] == {}
    # what reached the disk before it filled is intact: cut back to the last complete chunk, then recovered
    (part,) = tmp_path.glob("*.mcap.part")
    assert part.stat().st_size <= 150_000
    rep = ScanReport(str(part))
    n = sum(1 for _ in scan(part, rep))
    assert n > 1000 and rep.lost_bytes == 0 and not rep.complete
    Recorder(RecordConfig(dir=str(tmp_path), fsync=False)).close()
    assert not list(tmp_path.glob("*.part"))


def crash_leftover(tmp_path: Path) -> Path:
    """A folder holding what a SIGKILL leaves: a .part without footer, 2000 IMU samples in complete chunks."""
    live, crashed = tmp_path / "live", tmp_path / "crashed"
    rec = Recorder(RecordConfig(dir=str(live), chunk_s=0.1, fsync=False, sample_max_hz=0))
    for k in range(2000):
        rec.record(*sample_result(k * 1000))
    time.sleep(0.5)  # the writer has closed the chunk
    for k in range(2000, 2100):
        rec.record(*sample_result(k * 1000))
    time.sleep(0.02)
    shutil.copytree(live, crashed)
    rec.close()
    return crashed


def test_crash_leftovers_are_recovered_at_start(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    crashed = crash_leftover(tmp_path)
    (part,) = crashed.glob("*.part")
    rep = ScanReport(str(part))
    assert sum(1 for _ in scan(part, rep)) >= 2000 and not rep.complete and rep.error
    again = Recorder(RecordConfig(dir=str(crashed), fsync=False))
    again.close()
    (info,) = again.summary()["recovered"]
    assert info["messages"] >= 2000
    recovered = crashed / info["name"]
    data, _, summary = read_all(recovered)
    assert len(data["/samples/imu"]) >= 2000 and summary.statistics.message_count == info["messages"]
    assert any("recovered the crash leftover" in r.getMessage() for r in caplog.records)


DIES_RECOVERING = """
import os, signal, sys
from mcap.writer import Writer
from companion.config import RecordConfig
from companion.recorder import Recorder

add, written = Writer.add_message, [0]
def add_then_die(self, *args, **kwargs):
    written[0] += 1
    if written[0] == 1000:  # the power goes, halfway through the recovery
        os.kill(os.getpid(), signal.SIGKILL)
    return add(self, *args, **kwargs)
Writer.add_message = add_then_die
Recorder(RecordConfig(dir=sys.argv[1], fsync=True)).close()
"""


def test_a_recovery_cut_short_loses_nothing_and_is_done_again(tmp_path: Path) -> None:
    # GIVEN a crash leftover, and a start that dies (SIGKILL: nothing of ours runs) halfway through recovering it
    crashed = crash_leftover(tmp_path)
    (part,) = crashed.glob("*.part")
    root = Path(__file__).resolve().parents[2]
    died = subprocess.run([sys.executable, "-c", DIES_RECOVERING, str(crashed)], cwd=root, capture_output=True,
                          text=True, timeout=60, check=False)
    assert died.returncode == -signal.SIGKILL, died.stderr
    # THEN no log looks finished, the leftover is all there
    assert not list(crashed.glob("*.mcap")) and part.exists()
    # WHEN the next start recovers it
    again = Recorder(RecordConfig(dir=str(crashed), fsync=False))
    again.close()
    # THEN one complete log holds it (under the leftover's name, not a second "-recovered" beside a broken one)
    (info,) = again.summary()["recovered"]
    assert info["name"] == part.name.removesuffix(".part") and info["messages"] >= 2000
    data, _, summary = read_all(crashed / info["name"])
    assert len(data["/samples/imu"]) >= 2000 and summary.statistics.message_count == info["messages"]
    # the leftover and the half-written copy are gone; beside the recovered log only the new start's own
    assert [p.name for p in crashed.iterdir() if not p.name.endswith(".mcap")] == []
    assert len(list(crashed.glob("*-recovered*"))) == 0


def test_a_recovery_never_replaces_a_log(tmp_path: Path) -> None:
    # GIVEN a leftover whose name a finished log already has, and a "-recovered" one too (recoveries whose power
    # went after the rename, before the leftover was deleted)
    crashed = crash_leftover(tmp_path)
    (part,) = crashed.glob("*.part")
    final = part.with_suffix("")
    taken = [final, final.with_name(final.stem + "-recovered.mcap")]
    for p in taken:
        p.write_bytes(b"a log of its own")
    again = Recorder(RecordConfig(dir=str(crashed), fsync=False))
    again.close()
    (info,) = again.summary()["recovered"]
    assert info["name"] == final.stem + "-recovered-2.mcap"
    assert all(p.read_bytes() == b"a log of its own" for p in taken)


STAMP_FORMAT = "%Y%m%dT%H%M%SZ"  # the recorder's file-name stamp


def test_two_recorders_that_pick_the_same_name_both_record(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # GIVEN two recorders in one folder, started in the same second, whose writers both pick the first free name
    # and then create it at the same moment (each waits for the other before its first create)
    real_strftime = time.strftime
    monkeypatch.setattr(time, "strftime", lambda fmt, *t: "20260101T000000Z" if fmt == STAMP_FORMAT
                        else real_strftime(fmt, *t))
    both_named = threading.Barrier(2, timeout=10.0)

    def racing_opener() -> Any:
        first = [True]

        def opener(path: Path) -> Any:
            if first[0]:
                first[0] = False
                both_named.wait()
            return open(path, "xb")  # the recorder closes it

        return opener

    cfg = RecordConfig(dir=str(tmp_path), fsync=False, sample_max_hz=0)
    recs = [Recorder(cfg, opener=racing_opener()) for _ in range(2)]
    # WHEN both record and stop
    for rec in recs:
        for k in range(100):
            rec.record(*sample_result(k * 1000))
    for rec in recs:
        rec.close()
    # THEN neither failed ("File exists"): the one that lost the name took the next, and each file is whole
    names = []
    for rec in recs:
        s = rec.summary()
        assert s["failed"] is None and s["records"] == 100
        (name,) = s["files"]
        data, _, summary = read_all(tmp_path / name)
        assert len(data["/samples/imu"]) == 100 and summary is not None
        names.append(name)
    assert sorted(names) == ["companion-20260101T000000Z-001.mcap", "companion-20260101T000000Z-002.mcap"]
    assert not list(tmp_path.glob("*.part"))


def test_a_name_whose_log_was_finished_meanwhile_is_not_reused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # GIVEN a recorder that picks the first free name, then waits before it creates the file; meanwhile another
    # recorder in the folder (the same second) picks the same name, records and finishes NAME.mcap
    real_strftime = time.strftime
    monkeypatch.setattr(time, "strftime", lambda fmt, *t: "20260101T000000Z" if fmt == STAMP_FORMAT
                        else real_strftime(fmt, *t))
    other_finished = threading.Event()

    def late_opener(path: Path) -> Any:
        assert other_finished.wait(10.0)
        return open(path, "xb")  # the recorder closes it

    cfg = RecordConfig(dir=str(tmp_path), fsync=False, sample_max_hz=0)
    late = Recorder(cfg, opener=late_opener)
    time.sleep(0.1)  # its writer has picked the name and waits
    early = Recorder(cfg)
    for k in range(100):
        early.record(*sample_result(k * 1000))
    early.close()
    other_finished.set()
    # WHEN the late one creates its file (the .part is free again) and records
    for k in range(50):
        late.record(*sample_result(k * 1000))
    late.close()
    # THEN it took the next name: the finished log is not replaced by the late one's
    assert early.summary()["files"] == ["companion-20260101T000000Z-001.mcap"]
    assert late.summary()["files"] == ["companion-20260101T000000Z-002.mcap"]
    for name, n in (("companion-20260101T000000Z-001.mcap", 100), ("companion-20260101T000000Z-002.mcap", 50)):
        data, _, _ = read_all(tmp_path / name)
        assert len(data["/samples/imu"]) == n
    assert not list(tmp_path.glob("*.part"))


def test_a_second_recorder_leaves_a_live_file_alone_and_recovers_a_dead_one(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    cfg = RecordConfig(dir=str(tmp_path / "shared"), chunk_s=0.1, fsync=False, sample_max_hz=0)
    # GIVEN a recorder writing in the folder, a chunk of its file on disk
    live = Recorder(cfg)
    for k in range(300):
        live.record(*sample_result(k * 1000))
    time.sleep(0.5)  # its writer has opened the file and closed a chunk
    (live_part,) = (tmp_path / "shared").glob("*.mcap.part")
    # and a dead writer's leftover beside it: a copy of a file being written (no footer, nobody holds its lock)
    dead = Recorder(dataclasses.replace(cfg, dir=str(tmp_path / "dead")))
    for k in range(500):
        dead.record(*sample_result(k * 1000))
    time.sleep(0.5)
    (dead_part,) = (tmp_path / "dead").glob("*.mcap.part")
    shutil.copy(dead_part, tmp_path / "shared" / "companion-20260101T000000Z-001.mcap.part")
    dead.close()
    # WHEN a second recorder starts in the folder
    second = Recorder(dataclasses.replace(cfg, chunk_s=0.75))
    # THEN it recovers the dead writer's leftover, as at any start, and leaves the live file alone (and says so)
    (info,) = second.summary()["recovered"]
    assert info["name"] == "companion-20260101T000000Z-001.mcap" and info["messages"] >= 500
    assert live_part.exists()
    assert any(f"left {live_part.name} alone" in r.getMessage() for r in caplog.records)
    # and the live recorder finishes its own file with every record in it
    for k in range(300, 600):
        live.record(*sample_result(k * 1000))
    live.close()
    second.close()
    s = live.summary()
    assert s["failed"] is None and s["records"] == 600 and s["files"] == [live_part.name.removesuffix(".part")]
    data, _, summary = read_all(live_part.with_suffix(""))
    assert len(data["/samples/imu"]) == 600 and summary is not None
    assert second.summary()["failed"] is None and not list((tmp_path / "shared").glob("*.part"))


class NoDescriptor(io.BufferedWriter):
    """A file an injected opener returns that has no descriptor to lock (a wrapper, say)."""

    def fileno(self) -> int:
        raise io.UnsupportedOperation("fileno")


def test_a_file_that_cannot_be_locked_is_still_recorded(tmp_path: Path) -> None:
    # an opener whose files cannot be locked: recording goes on (the folder is just not safe to share)
    rec = Recorder(RecordConfig(dir=str(tmp_path), fsync=False, sample_max_hz=0),
                   opener=lambda path: NoDescriptor(io.FileIO(path, "x")))
    for k in range(100):
        rec.record(*sample_result(k * 1000))
    rec.close()
    s = rec.summary()
    assert s["failed"] is None
    (name,) = s["files"]
    data, _, _ = read_all(tmp_path / name)
    assert len(data["/samples/imu"]) == 100


def test_disk_care_deletes_the_oldest_logs_first(tmp_path: Path) -> None:
    for k in range(5):
        (tmp_path / f"companion-2026010{k}T000000Z-001.mcap").write_bytes(b"x" * 1000)
    free = {"bytes": 10_000}
    rec = Recorder(RecordConfig(dir=str(tmp_path), max_files=3, min_free_bytes=0, fsync=False),
                   disk_free=lambda _p: free["bytes"])
    rec.close()
    names = sorted(p.name for p in tmp_path.glob("*.mcap"))
    assert names[:2] == ["companion-20260103T000000Z-001.mcap", "companion-20260104T000000Z-001.mcap"]
    assert len(names) == 3
    # below the free-space floor with nothing left to delete: recording stops, once
    for p in tmp_path.glob("*.mcap"):
        p.unlink()
    rec = Recorder(RecordConfig(dir=str(tmp_path), min_free_bytes=1_000_000, fsync=False),
                   disk_free=lambda _p: free["bytes"])
    rec.record(*sample_result(0))
    rec.close()
    assert rec.summary()["failed"].startswith("10000 bytes free") and not list(tmp_path.iterdir())


def test_events_become_foxglove_log_lines() -> None:
    ev = EngageEvent(1_500_000, EngageState.CONTROLLING, "armed, GUIDED, estimate healthy")
    recs = layout.result_records(StepResult(1_500_000, events=(ev,)))
    topics = [t for t, _ in recs]
    assert topics == ["/engagement", "/log"]
    line = recs[1][1]
    assert line.level == fg.LOG_INFO and line.timestamp == fg.Time(1, 500_000_000)
    assert line.message == "controlling: armed, GUIDED, estimate healthy"


def test_typed_samples_are_thinned_and_the_raw_channel_keeps_everything(tmp_path: Path) -> None:
    rec = Recorder(RecordConfig(dir=str(tmp_path), fsync=False, sample_max_hz=50.0))
    for k in range(1000):  # 4 s of a 250 Hz IMU, two instances
        t = k * 4000
        rec.on_frame("in", bytes(10))
        rec.record(ImuSample(t, (0.0, 0.0, -9.8), (0.0, 0.0, 0.0)), StepResult(t))
        rec.record(ImuSample(t, (0.0, 0.0, -9.8), (0.0, 0.0, 0.0), instance=1), StepResult(t))
    rec.close()
    data, _, _ = read_all(next(tmp_path.glob("*.mcap")))
    assert len(raw_frames(data["/mavlink/in"])) == 1000
    assert len(data["/mavlink/in"]) < 100  # in blocks, not a message each
    times = [json.loads(r)["time_us"] for _, _, r in data["/samples/imu"]]
    assert len(times) == 2 * 200  # 50 Hz of each instance
    assert times[:4] == [0, 0, 20_000, 20_000]


def test_every_engagement_state_makes_a_foxglove_log_line() -> None:
    # PX4's HOLDING (proof of life) once raised KeyError here and stopped the recorder on every PX4 flight
    from companion.logs.layout import FG_LOG, result_records
    from companion.types import EngageEvent, EngageState, StepResult

    for state in EngageState:
        records = result_records(StepResult(1_000, events=(EngageEvent(1_000, state, "why"),)))
        logs = [value for topic, value in records if topic == FG_LOG]
        assert len(logs) == 1 and state.value in logs[0].message


def test_the_writer_waits_while_the_loop_is_busy_and_writes_once_it_is_idle(tmp_path: Path,
                                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    # GIVEN a recorder whose loop has said it is busy (and a deferral far longer than this test)
    monkeypatch.setattr(recorder_module, "MAX_DEFER_S", 60.0)
    rec = Recorder(RecordConfig(dir=str(tmp_path), fsync=False, sample_max_hz=0))
    rec.loop_busy()
    # WHEN records arrive and the writer thread has had several of its periods
    for k in range(20):
        rec.record(*sample_result(k * 1000))
    time.sleep(0.3)
    # THEN none is written yet; once the loop says it is idle, all are
    assert rec.records == 0
    rec.loop_idle()
    deadline = time.monotonic() + 10.0
    while rec.records < 20 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rec.records == 20
    rec.close()


def test_a_loop_that_is_never_idle_still_gets_its_log(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # GIVEN a loop that says busy and never idle, and a short deferral
    monkeypatch.setattr(recorder_module, "MAX_DEFER_S", 0.01)
    monkeypatch.setattr(recorder_module, "DEFER_BATCH", 5)
    rec = Recorder(RecordConfig(dir=str(tmp_path), fsync=False, sample_max_hz=0))
    rec.loop_busy()
    for k in range(30):
        rec.record(*sample_result(k * 1000))
    # THEN the writer writes batches after each deferral: everything is in before close
    deadline = time.monotonic() + 10.0
    while rec.records < 30 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rec.records == 30
    rec.close()  # and closing does not wait for an idle loop
    data, _, _ = read_all(next(tmp_path.glob("*.mcap")))
    assert len(data["/samples/imu"]) == 30


def test_the_service_says_idle_before_it_waits_and_busy_at_the_first_message() -> None:
    from companion.config import CompanionConfig
    from companion.mavlink.dialect import mavlink as mav
    from companion.mavlink.transport import MemoryTransport
    from companion.service import CompanionService

    calls: list[str] = []

    class Sink:
        def record(self, sample: Any, result: Any) -> None:
            calls.append("record")

        def close(self) -> None:
            pass

        def loop_idle(self) -> None:
            calls.append("idle")

        def loop_busy(self) -> None:
            calls.append("busy")

    tr = MemoryTransport()
    svc = CompanionService(CompanionConfig(), tr, clock=lambda: 0.0, sink=Sink())
    svc.step(0.0)  # opens the transport
    fc = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_FIXED_WING, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0, 3)
    calls.clear()
    tr.feed(hb.pack(fc) + hb.pack(fc))
    svc.step(0.0)
    # GIVEN two messages in one read WHEN the loop steps THEN idle before the read, busy once, at the first message,
    # and idle again when the step is done
    assert calls[0] == "idle" and calls.count("busy") == 1
    assert calls.index("busy") == 1
    assert calls[-1] == "idle"


def test_after_a_deferral_runs_out_the_writer_writes_the_whole_backlog(tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    # GIVEN a loop that says busy and never idle (a busy link), with 500 records waiting: a deferral that runs out
    # must let the writer catch up with all of them, else it writes DEFER_BATCH per MAX_DEFER_S (500/s at the
    # defaults) and a link faster than that fills the queue and drops records
    monkeypatch.setattr(recorder_module, "MAX_DEFER_S", 0.02)
    monkeypatch.setattr(recorder_module, "DEFER_BATCH", 5)
    rec = Recorder(RecordConfig(dir=str(tmp_path), fsync=False, sample_max_hz=0))
    timeouts: list[int] = []
    idle = rec._gate._idle
    real_wait = idle.wait

    def counting_wait(timeout: float | None = None) -> bool:
        ok = real_wait(timeout)
        if not ok:
            timeouts.append(len(rec._queue))
        return ok

    monkeypatch.setattr(idle, "wait", counting_wait)
    rec.loop_busy()
    for k in range(500):
        rec.record(*sample_result(k * 1000))
    deadline = time.monotonic() + 20.0
    while rec.records < 500 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rec.records == 500
    # THEN one deferral for the backlog (and at most one more for the chunk's close), not one per DEFER_BATCH
    assert len(timeouts) <= 3, timeouts
    rec.close()


def test_a_leftover_with_a_damaged_chunk_is_recovered_around_it_and_kept(tmp_path: Path) -> None:
    # GIVEN a crash leftover with a bit flipped inside its first chunk (so not the crash's unfinished tail)
    crashed = crash_leftover(tmp_path)
    (part,) = crashed.glob("*.part")
    (_, first_end), *_ = chunk_spans(part)
    data = bytearray(part.read_bytes())
    data[first_end - 20] ^= 0x01
    part.write_bytes(bytes(data))
    again = Recorder(RecordConfig(dir=str(crashed), fsync=False))
    again.close()
    # THEN the rest is recovered, and the damaged leftover is kept beside it, not deleted
    (info,) = again.summary()["recovered"]
    assert "1 damaged chunk skipped" in info["note"] and ".part.damaged" in info["note"]
    assert (crashed / (part.name + ".damaged")).read_bytes() == bytes(data)
    assert not part.exists()
