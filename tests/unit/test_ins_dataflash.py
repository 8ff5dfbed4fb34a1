"""Our filter on ArduPilot's own SITL flight (raw IMU 50 Hz, GPS 5 Hz, airspeed and baro 10 Hz), scored against
the simulator's truth beside ArduPilot's EKF2 by the same function, over the airborne part."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from companion.config import NavConfig
from companion.mavlink.dataflash import DataFlashFlight, read_flight
from companion.nav.score import airborne_window, score
from companion.types import AirData, BaroSample, GpsFix, ImuSample
from scripts.compare_ekf2 import LOG_GPS_DELAY_S, QUOTED_EKF2, compare

LOG = "arduplane-sitl-4.1-flight.log"


@pytest.fixture(scope="module")
def flight(shared_data: Path) -> DataFlashFlight:
    return read_flight(shared_data / LOG)


def test_the_adapter_reads_units_and_rates(flight: DataFlashFlight) -> None:
    kinds = {k: [s for s in flight.samples if isinstance(s, k)] for k in (ImuSample, GpsFix, AirData, BaroSample)}
    assert len(kinds[ImuSample]) == 12697 and len(kinds[GpsFix]) == 1270
    imu_dt = np.diff([s.time_us for s in kinds[ImuSample]])
    assert np.median(imu_dt) == pytest.approx(20_000, abs=100)  # 50 Hz
    first = kinds[ImuSample][0]
    assert first.accel_frd_mps2[2] == pytest.approx(-9.8168, abs=1e-3)  # m/s^2 body FRD, at rest
    fast = max(kinds[GpsFix], key=lambda g: g.ground_speed_mps or 0.0)
    assert 25.0 < (fast.ground_speed_mps or 0.0) < 40.0 and fast.h_acc_m == pytest.approx(0.2, abs=0.05)
    assert fast.course_rad is not None and 0.0 <= fast.course_rad < 6.3  # degrees converted
    start, end = airborne_window(flight.truth)
    assert 30e6 < start < 40e6 and 230e6 < end < 250e6


def test_ours_within_25_percent_of_ekf2_against_the_sim_truth(flight: DataFlashFlight) -> None:
    ours, ekf2, ekf = compare(flight, NavConfig(estimator="ins_ekf", compiled=False, gps_delay_s=LOG_GPS_DELAY_S))
    assert ekf2.horizontal_rms_m == pytest.approx(1.29, abs=0.05)  # EKF2 measured here by the same function
    for name in ("horizontal_rms_m", "roll_rms_deg", "pitch_rms_deg", "yaw_rms_deg"):
        mine = getattr(ours, name)
        assert mine <= 1.25 * getattr(ekf2, name), name
        assert mine <= 1.25 * getattr(QUOTED_EKF2, name), name  # and the figures for EKF2
    assert ours.horizontal_rms_m < 0.3 and ours.height_rms_m < 0.5  # measured: 0.10 m, 0.12 m
    assert ekf.diagnostics()["gps_resets"] == 0


def test_the_score_function_scores_the_truth_as_perfect(flight: DataFlashFlight) -> None:
    start, end = airborne_window(flight.truth)
    s = score(flight.truth, flight.truth, start, end)
    assert max(s.horizontal_rms_m, s.height_rms_m, s.roll_rms_deg, s.pitch_rms_deg, s.yaw_rms_deg) < 1e-9
    assert s.samples > 5000


def test_log_replay_of_the_dataflash_log_writes_the_estimate_as_mcap_and_csv(shared_data: Path, tmp_path: Path,
                                                                             flight: DataFlashFlight) -> None:
    """`companion log replay FLIGHT.log` runs the core over the raw sensors; `log export` gives the CSV whose
    columns docs/navigation.md lists; scored against the log's SIM truth it is the filter's own figure."""
    import csv

    from companion.cli import main
    from companion.logs.dataflash_replay import dataflash_config
    from companion.nav.score import track_of

    out = tmp_path / "replayed.mcap"
    config_file = tmp_path / "replay.toml"
    config_file.write_text(f'[nav]\nestimator = "ins_ekf"\ngps_delay_s = {LOG_GPS_DELAY_S}\ncompiled = false\n')
    assert main(["log", "replay", str(shared_data / LOG), "--out", str(out), "--config", str(config_file)]) == 0
    assert main(["log", "export", str(out), "--out", str(tmp_path / "csv")]) == 0
    with open(tmp_path / "csv" / "nav.estimate.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) > 6000  # 25 Hz over 250 s
    for col in ("time_us", "lat_deg", "lon_deg", "alt_msl_m", "vel_ned_mps.0", "roll_rad", "pitch_rad", "yaw_rad",
                "wind_ne_mps.0", "wind_ne_mps.1", "healthy", "source"):
        assert col in rows[0], col
    assert {r["source"] for r in rows} == {"ins_ekf"}
    track = track_of([(int(r["time_us"]), float(r["lat_deg"]), float(r["lon_deg"]), float(r["alt_msl_m"]),
                       float(r["roll_rad"]), float(r["pitch_rad"]), float(r["yaw_rad"])) for r in rows])
    start, end = airborne_window(flight.truth)
    s = score(flight.truth, track, start, end)
    assert s.horizontal_rms_m < 0.25 * QUOTED_EKF2.horizontal_rms_m  # 0.10 m measured by compare_ekf2.py
    assert s.roll_rms_deg < QUOTED_EKF2.roll_rms_deg * 1.25 and s.yaw_rms_deg < QUOTED_EKF2.yaw_rms_deg * 1.25
    assert dataflash_config().nav.estimator == "ins_ekf"
