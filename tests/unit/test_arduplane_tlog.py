"""Real ArduPlane 4.7 (ArduPilot SITL) on the wire: our decoder on its stream (the emulator against its answers is
tests/studies/test_arduplane_check.py)."""

from __future__ import annotations

import collections
import math
from pathlib import Path

import pytest

from companion.mavlink.decode import Decoder
from companion.mavlink.dialect import new_codec
from companion.mavlink.framing import Framer
from companion.mavlink.tlog import read_tlog
from companion.types import AirData, Autopilot, FcAttitude, FcStatus, GpsFix, ImuSample

TLOG = "arduplane-sitl-guided-attitude.tlog"


@pytest.fixture(scope="module")
def stream(shared_data: Path) -> list[tuple[int, object]]:
    return list(read_tlog(shared_data / TLOG))


def test_every_frame_of_the_real_stream_parses(stream: list[tuple[int, object]], shared_data: Path) -> None:
    assert len(stream) == 42_008  # as the data's README counts them
    # the link's framer, fed the raw frames back to back in odd-sized chunks, finds them all too
    frames = b"".join(m.get_msgbuf() for _, m in stream)  # type: ignore[attr-defined]
    framer = Framer(new_codec(1, 191))
    found = sum(len(framer.feed(frames[i : i + 997])) for i in range(0, len(frames), 997))
    assert found == 42_008 and framer.bad_frames == 0


def test_decoder_on_the_real_stream(stream: list[tuple[int, object]]) -> None:
    d = Decoder()
    samples = collections.defaultdict(list)
    for _, msg in stream:
        for s in d.decode(msg):
            samples[type(s)].append(s)
    assert not d.rejected, d.rejected
    assert d.autopilot is Autopilot.ARDUPILOT and d.fc_system_id == 1
    modes = {s.mode for s in samples[FcStatus]}
    assert {"GUIDED", "FBWA", "RTL"} <= modes
    # RAW_IMU, SCALED_IMU2/3 and HIGHRES_IMU at rest-ish flight: specific force magnitude near 1 g
    accel_norms = [math.dist((0, 0, 0), s.accel_frd_mps2) for s in samples[ImuSample]]
    assert 8.0 < sorted(accel_norms)[len(accel_norms) // 2] < 11.5
    fixes = [s for s in samples[GpsFix] if s.has_3d_fix]
    assert fixes and all(-35.5 < f.lat_deg < -35.2 and 149.0 < f.lon_deg < 149.3 for f in fixes)
    assert max(f.ground_speed_mps or 0 for f in fixes) > 15
    airspeeds = [s for s in samples[AirData] if s.source == "AIRSPEED"]
    assert airspeeds and all(a.healthy and not a.synthetic for a in airspeeds[-100:])
    assert all(-math.pi <= a.yaw_rad <= math.pi for a in samples[FcAttitude])


def test_the_guided_commands_in_the_recording_decode_as_sent(stream: list[tuple[int, object]]) -> None:
    from companion.geo import quat_to_euler

    sent = [m for _, m in stream if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert len(sent) == 2040
    rolls = {round(math.degrees(quat_to_euler(tuple(m.q))[0])) for m in sent}  # type: ignore[attr-defined]
    assert {30, -30, 0, 20, -20} <= rolls
