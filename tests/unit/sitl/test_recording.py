"""`sitl run --out DIR` leaves the daemon's flight log and the simulator's truth.mcap there, and metrics.json's nav.*
comes from the daemon's recorded estimate against that truth on the flight controller's clock."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from companion.geo import LocalFrame
from companion.logs.export import split_frames
from companion.logs.info import log_info
from companion.logs.layout import raw_entries
from companion.logs.mcapio import scan
from companion.logs.plot import plot, truth_beside
from sitl.run import Runner
from sitl.run.metrics import (
    ERROR_KEYS,
    FC_KEYS,
    NAV_KEYS,
    NAV_TOPICS,
    OUTAGE_KEYS,
    RATIO_KEYS,
    Columns,
    ErrorSeries,
    daemon_records,
    error_series,
    nav_errors,
    outage_errors,
    ratio_p95,
    truth_columns,
)
from sitl.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[3]
HEADING_HOLD = ROOT / "sitl" / "scenarios" / "heading-hold.toml"


def test_a_run_records_both_sides_and_measures_the_estimate(tmp_path: Path) -> None:
    sc = load_scenario(HEADING_HOLD)
    sc = dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=30.0, settle_s=10.0))
    m = Runner(sc, tmp_path, in_process=True).run()
    (daemon_log,) = tmp_path.glob("companion-*.mcap")
    truth = log_info(tmp_path / "truth.mcap")
    daemon = log_info(daemon_log)
    assert truth["complete"] and daemon["complete"]
    t_counts = {c["topic"]: c["count"] for c in truth["channels"]}
    assert t_counts["/truth/state"] == t_counts["/foxglove/truth"] == 1500  # every loop of 30 s at 50 Hz
    # what the simulator sent in flight is what the daemon received, frame for frame (after the start-up handshake)
    sent, got = frames(tmp_path / "truth.mcap", "/mavlink/out"), frames(daemon_log, "/mavlink/in")
    assert len(sent) > 4000 and got[-len(sent):] == sent and len(got) - len(sent) < 20
    up, answered = frames(daemon_log, "/mavlink/out"), frames(tmp_path / "truth.mcap", "/mavlink/in")
    assert up[-len(answered):] == answered and len(up) - len(answered) < 20
    nav = m["nav"]
    assert all(nav[k] is not None for k in (*ERROR_KEYS, *FC_KEYS, "gps_err_h_rms_m", "pos_err_h_over_gps"))
    assert nav["wind_err_rms_mps"] is None  # the pass-through estimator does not estimate wind
    assert all(nav[k] is None for k in (*RATIO_KEYS, *OUTAGE_KEYS))  # no test ratios; no outage in this flight
    assert set(nav) == set(NAV_KEYS)
    # the pass-through's attitude is the FC's: scored the same way, the same figures (to the sampling of each)
    assert nav["roll_err_rms_deg"] == pytest.approx(nav["fc_roll_err_rms_deg"], rel=0.2)
    # the pass-through passes on the emulated FC's own attitude estimate: off the truth by its estimator's error
    assert 0.0 < nav["roll_err_rms_deg"] < 2.0 and 0.0 < nav["pitch_err_rms_deg"] < 2.0
    assert 0.5 * nav["gps_err_h_rms_m"] < nav["pos_err_h_rms_m"] < 4.0 * nav["gps_err_h_rms_m"]
    # `companion log plot` finds the truth beside the daemon's log and overlays it
    assert truth_beside(daemon_log) == tmp_path / "truth.mcap"
    assert len(plot(daemon_log, tmp_path / "plots")) == 4


def test_the_metrics_read_the_logs_as_columns_and_score_them_as_the_records(tmp_path: Path) -> None:
    # GIVEN a flight's logs
    sc = load_scenario(HEADING_HOLD)
    sc = dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=20.0, settle_s=5.0))
    Runner(sc, tmp_path, in_process=True).run()
    (daemon_log,) = tmp_path.glob("companion-*.mcap")
    # WHEN read as columns (what sitl run does: a record is reduced to its row as it is read) and as JSON records
    recs, truth = daemon_records(tmp_path, NAV_TOPICS), truth_columns(tmp_path / "truth.mcap")
    assert isinstance(truth, Columns) and len(truth) == 1000 and len(recs["/nav/estimate"]) > 400
    est_json = [json.loads(r.data) for r in scan(daemon_log, topics=frozenset(("/nav/estimate",)))]
    truth_json = [json.loads(r.data) for r in scan(tmp_path / "truth.mcap", topics=frozenset(("/truth/state",)))]
    frame = LocalFrame(est_json[0]["origin"]["lat_deg"], est_json[0]["origin"]["lon_deg"], 0.0)
    # THEN the errors are the same to the bit
    a, b = error_series(recs["/nav/estimate"], truth, frame), error_series(est_json, truth_json, frame)
    assert a.t_s.size > 400
    for x, y in zip(dataclasses.astuple(a), dataclasses.astuple(b), strict=True):
        assert (x is None and y is None) or np.array_equal(x, y)
    assert nav_errors(recs["/nav/estimate"], truth, frame, None) == nav_errors(est_json, truth_json, frame, None)


def frames(path: Path, topic: str) -> list[bytes]:
    return [f for r in scan(path) if r.topic == topic for _, data in raw_entries(r.encoding, r.log_ns, r.data)
            for f in split_frames(data)]


def _truth(t_s: float, frame: LocalFrame, north_m: float, yaw_rad: float) -> dict[str, object]:
    lat, lon, _ = frame.to_geodetic(north_m, 0.0, 0.0)
    return {"time_us": round(t_s * 1e6), "lat_deg": lat, "lon_deg": lon, "alt_msl_m": 100.0,
            "vel_ned_mps": [10.0, 0.0, 0.0], "roll_rad": 0.0, "pitch_rad": 0.0, "yaw_rad": yaw_rad}


def test_nav_errors_interpolate_truth_and_wrap_angles() -> None:
    frame = LocalFrame(47.0, 8.0, 100.0)
    # truth flies north at 10 m/s; its yaw crosses +-pi between the two loops
    truth = [_truth(1.0, frame, 0.0, math.pi - 0.01), _truth(1.02, frame, 0.2, -math.pi + 0.01)]
    lat, lon, _ = frame.to_geodetic(0.1 + 3.0, 0.0, 0.0)  # half-way, 3 m north of the truth
    est = {"time_us": 1_010_000, "lat_deg": lat, "lon_deg": lon, "alt_msl_m": 101.5, "vel_ned_mps": [10.0, 0.0, 0.5],
           "roll_rad": 0.02, "pitch_rad": 0.0, "yaw_rad": math.pi}
    out = nav_errors([est], truth, frame, None)
    assert out["pos_err_h_rms_m"] == pytest.approx(3.0, abs=1e-6)
    assert out["pos_err_v_rms_m"] == pytest.approx(1.5, abs=1e-9)
    assert out["vel_err_rms_mps"] == pytest.approx(0.5, abs=1e-12)
    assert out["roll_err_rms_deg"] == pytest.approx(math.degrees(0.02), abs=1e-9)
    assert out["yaw_err_rms_deg"] == pytest.approx(0.0, abs=1e-6)  # pi is exactly between the two, across the wrap
    assert nav_errors([est], truth, frame, (2.0, 3.0)) == {}  # outside the window: nothing measured


def test_outage_figures_and_test_ratio_percentiles() -> None:
    """Drift at the end of the outage, re-convergence after it, the largest jump; p95 of each distinct ratio."""
    t = np.arange(0.0, 200.0, 0.1)
    err_n = np.full(t.shape, 0.5)
    during = (t >= 100.0) & (t <= 130.0)
    err_n[during] = 0.5 + 0.4 * (t[during] - 100.0)  # 12.5 m at 130 s
    after = (t > 130.0) & (t < 133.0)
    err_n[after] = 3.0  # one jump down to 3 m, then below the threshold (max(1, 2 x 0.5)) from 133 s
    s = ErrorSeries(t, np.column_stack([err_n, np.zeros_like(t)]), np.zeros_like(t), np.zeros_like(t),
                    np.zeros((t.size, 3)), None)
    out = outage_errors(s, 100.0, 130.0)
    assert out["outage_drift_h_m"] == pytest.approx(12.5, abs=1e-9)
    assert out["outage_reconverge_s"] == pytest.approx(3.0, abs=1e-6)
    assert out["outage_jump_m"] == pytest.approx(9.5, abs=1e-9)
    diags = [{"time_us": k * 100_000, "values": {"nav.tr_gps_pos": float(k // 2)}} for k in range(200)]
    p95 = ratio_p95(diags, None)
    assert p95 == {"tr_gps_pos_p95": pytest.approx(float(np.percentile(np.arange(100.0), 95)))}
