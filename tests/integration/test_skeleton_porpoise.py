"""The regression check for any altitude controller: the skeleton's flight on real ArduPlane, replayed in our SITL.

The recording (../shared/data/arduplane-sitl-skeleton-hold.tlog) shows the skeleton's altitude hold limit-cycling on
ArduPlane's SITL ``plane``. Our SITL, on the same airframe (6-DOF) with the emulator's ArduPlane attitude loop and
estimate, must show the same failure for the same daemon configuration: pitch demand at its +-15 deg limits, period
within 20 %, climb-rate swing within 30 % (both measured by one function, ``studies.porpoise.measure``). A better
altitude controller flips ``porpoises`` for its configuration here; it does not delete the case. The point mass is
the simulator that was too kind: it holds where ArduPlane porpoised.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

import companion.service
from studies.porpoise import (
    SKELETON_HOLD,
    TECS_SETTLE_S,
    Flight,
    PorpoiseFigures,
    gps_climb_lag_s,
    recorded_flight,
    same_failure,
    simulated_flight,
    tecs_guidance,
)

pytestmark = pytest.mark.integration

CASES = [
    # (id, airframe, the daemon's [hold], does it porpoise as the recording does?)
    ("skeleton-on-arduplane-6dof", "arduplane-sitl-plane", SKELETON_HOLD, True),
    ("climb-gain-1deg-on-arduplane-6dof", "arduplane-sitl-plane", {**SKELETON_HOLD, "pitch_per_climb_deg": 1.0}, False),
    ("skeleton-on-point-mass", "xb-mia", SKELETON_HOLD, False),
]


@pytest.fixture(scope="module")
def recorded(shared_data: Path) -> Flight:
    return recorded_flight(shared_data / "arduplane-sitl-skeleton-hold.tlog")


@pytest.fixture(scope="module")
def recording(recorded: Flight) -> PorpoiseFigures:
    return recorded.figures()


def test_the_recording_porpoises(recorded: Flight, recording: PorpoiseFigures) -> None:
    # README.md: "the GPS-difference climb rate the daemon uses lags ArduPlane's own by about 0.2-0.3 s"
    assert gps_climb_lag_s(recorded.gps_alt_m, recorded.climb_mps) == pytest.approx(0.32, abs=0.02)
    # what README.md measured from the file, measured here by the function the SITL's run is measured by
    assert recording.period_s == pytest.approx(1.62, abs=0.05)
    assert recording.climb_swing_mps == pytest.approx(9.0, abs=0.5)
    assert recording.at_limit_fraction > 0.7
    assert recording.alt_err_rms_m > 40.0


@pytest.mark.parametrize(("airframe", "hold", "porpoises"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_sitl_replay_of_the_skeleton_hold(tmp_path: Path, recorded: Flight, recording: PorpoiseFigures, airframe: str,
                                          hold: dict[str, float], porpoises: bool) -> None:
    flight, result = simulated_flight(tmp_path, model=airframe, hold=hold)
    sim = flight.figures()
    lag, lag_rec = gps_climb_lag_s(flight.gps_alt_m, flight.climb_mps), gps_climb_lag_s(recorded.gps_alt_m,
                                                                                          recorded.climb_mps)
    print(f"\nrecording: {recording.row()}, GPS climb lag {lag_rec:.2f} s\nour SITL : {sim.row()}, GPS climb lag "
          f"{lag:.2f} s")
    assert flight.duration_s > 110.0 and flight.engage_alt_m == pytest.approx(644.0, abs=1.0)
    assert lag == pytest.approx(lag_rec, abs=0.05)  # the daemon's input is as old as it was on real ArduPlane
    assert result["link"]["missed_deadlines"] == 0
    # the flight controller flies on its own estimate, which carries a realistic error (real ArduPlane's EKF3 against
    # its simulator's truth in the recording: about 0.2 / 0.7 / 0.5 deg roll / pitch / yaw rms)
    est = result["fc_estimate"]
    assert 0.0 < est.roll_rms_deg < 1.0 and 0.0 < est.pitch_rms_deg < 1.0 and 0.0 < est.yaw_rms_deg < 2.0
    why = same_failure(sim, recording)
    if porpoises:
        assert why == [], why
        assert sim.alt_err_rms_m > 20.0  # and it drifts far from its target, as the recording does
    else:
        assert why != []
        assert sim.alt_err_rms_m < 10.0 and sim.climb_swing_mps < 2.0  # it holds


def test_the_study_flies_one_service_and_leaves_no_stray_flight_logs(tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    # the daemon the study flies is the runner's one in-process service, with the skeleton's [hold] (it used to be a
    # third one: two more were built in the run folder and thrown away, their recorders racing for its file names)
    built: list[Any] = []

    class Counted(companion.service.CompanionService):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            built.append(self)

    monkeypatch.setattr(companion.service, "CompanionService", Counted)
    flight, result = simulated_flight(tmp_path, duration_s=15.0)
    assert len(built) == 1 and built[0].config.hold.thrust_trim == SKELETON_HOLD["thrust_trim"]
    assert result["link"]["set_attitude_targets"] > 0 and flight.pitch_demand_deg  # and it flew
    assert not list(tmp_path.glob("companion-*.mcap*"))  # the study keeps no flight log


TECS_CASES = [
    # (id, airframe, airspeed target and start, trim throttle, climb at full throttle: the per-airframe keys).
    # ArduPilot's SITL plane has a thrust-to-weight of 1.4 (thrust_scale = m g / 0.7): at 22 m/s and full throttle it
    # climbs about 15 m/s; the XB-MIA's trim throttle is what the throttle integrator settles at (0.65).
    ("tecs-on-arduplane-6dof", "arduplane-sitl-plane", 22.0, 0.5, 15.0),
    ("tecs-on-xb-mia-6dof", "xb-mia-6dof", 10.4, 0.65, 5.0),
]


@pytest.mark.parametrize(("airframe", "airspeed", "trim", "climb_max"), [c[1:] for c in TECS_CASES],
                         ids=[c[0] for c in TECS_CASES])
def test_tecs_holds_the_skeletons_flight_without_a_limit_cycle(tmp_path: Path, recording: PorpoiseFigures,
                                                               airframe: str, airspeed: float, trim: float,
                                                               climb_max: float) -> None:
    # GIVEN the same flight (engaged 40 m below the 684 m target, GPS as old as on real ArduPlane), flown by the
    # mission law ([guidance] law = "mission": TECS + NPFG on a leg due east at 684 m), [tecs] at its defaults
    guidance = tecs_guidance(airspeed, trim, climb_max_mps=climb_max)
    flight, result = simulated_flight(tmp_path, model=airframe, guidance=guidance, airspeed_mps=airspeed,
                                      hold={**SKELETON_HOLD, "airspeed_mps": airspeed})
    # WHEN measured after the climb by the function the recording is measured by
    sim = flight.figures(TECS_SETTLE_S)
    print(f"\nrecording: {recording.row()}\nTECS on {airframe}: {sim.row()}")
    assert flight.duration_s > 110.0 and flight.engage_alt_m == pytest.approx(644.0, abs=1.0)
    assert result["link"]["missed_deadlines"] == 0
    # THEN it holds the altitude (the bar: rms <= 1.5 m) with no limit cycle: the pitch demand stays in a
    # band of a few degrees, never at its limits, and the climb rate barely moves
    assert same_failure(sim, recording) != []
    assert sim.alt_err_rms_m <= 1.5 and abs(sim.alt_err_mean_m) < 0.5
    assert sim.at_limit_fraction == 0.0
    assert sim.pitch_demand_p95_deg - sim.pitch_demand_p5_deg < 5.0
    assert sim.climb_swing_mps < 0.5
    # and the climb itself: near TECS' demand limit (5 m/s; the ArduPilot plane's 1.4 thrust-to-weight zooms to
    # about 7 m/s for a second at engagement, when full throttle meets a loose pitch loop), no overshoot beyond 1 m
    climb = [c for t, c in flight.climb_mps if 0.0 <= t <= TECS_SETTLE_S]
    assert max(climb) < 7.5
    assert max(a for _, a in flight.alt_err_m) < 1.0
