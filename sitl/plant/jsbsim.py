"""A plant on JSBSim's flight dynamics (``aircraft.model = "jsbsim:c172p"``, any aircraft the ``jsbsim`` wheel ships).

JSBSim is an optional extra (``pip install .[jsbsim]``); importing this module without it raises
:class:`JsbsimMissingError` (a ConfigError, with the install command) when a plant is built, not at import.

The FDM is driven through its property tree (``../shared/reference/simulation.md``): ``FGFDMExec(None)`` with
debug level 0, ``load_model(name)``, the ``ic/*`` initial conditions then ``run_ic()``, every engine running
(``propulsion/set-running = -1``), trimmed by JSBSim's own full trim (``simulation/do_simple_trim = 1``). Controls
are ``fcs/aileron-cmd-norm`` etc.; the wind is ``atmosphere/wind-north|east|down-fps``, the velocity of the air over
the ground as in the rest of the SITL.

Units: JSBSim speaks feet, knots and feet per second squared. Everything is converted once, here, into the SI
:class:`Truth` record every plant gives: position NED about the start point (from JSBSim's geodetic position through
a local tangent frame; the altitude AMSL is JSBSim's geodetic height, which the tangent plane's ``-down`` leaves by
the earth's curvature, 8 m at 10 km from the start), ground velocity NED, Euler angles and their quaternion, body
rates FRD, true airspeed (calibrated follows from it and the ISA, as for every plant), alpha and beta, the specific
force FRD of an ideal accelerometer at the pilot's station (``accelerations/a-pilot-*``), and the wind.

Signs: this SITL's surfaces are +1 = roll right, pitch nose up, yaw nose right (``sitl.plant.base``). JSBSim's
normalised commands follow its own axis convention: a positive elevator command is trailing edge down (nose down)
and a positive rudder command yaws the nose left, so both change sign at this edge; a positive aileron command
rolls right, as ours. ``tests/unit/sitl/test_jsbsim_plant.py`` checks each sign on the aircraft.

Wind at the start: JSBSim's initial conditions and its trim reset the wind to calm, so the aircraft is trimmed in
calm air and the start's wind is applied from the first step: a start in wind begins with a wind step of the whole
wind (a steady crosswind yaws it into the wind in a few seconds). Scenarios that need a trimmed start in wind fly
the built-in 6-DOF, whose trim is air-relative.

Time: JSBSim integrates at its own step, 1/120 s by default. A ``step(dt)`` is cut into whole JSBSim steps of at
most that length (a 50 Hz loop: three steps of 1/150 s), so the plant's time is always the loop's time.
"""

from __future__ import annotations

import math
import os
from typing import Any

from companion.errors import CompanionError, ConfigError
from companion.geo import LocalFrame, euler_to_quat
from sitl.atmosphere import G0_MPS2
from sitl.plant.base import Surfaces, Truth, Vec3

FT_M = 0.3048
KT_MPS = 1852.0 / 3600.0
PREFIX = "jsbsim:"


class JsbsimMissingError(ConfigError):
    """The scenario asks for a JSBSim aircraft and the jsbsim package is not installed."""


def _jsbsim() -> Any:
    try:
        import jsbsim
    except ImportError:
        raise JsbsimMissingError("a jsbsim: aircraft needs the jsbsim package: pip install '.[jsbsim]'") from None
    return jsbsim


def jsbsim_available() -> bool:
    try:
        _jsbsim()
    except JsbsimMissingError:
        return False
    return True


def shipped_aircraft() -> list[str]:
    """The aircraft the installed jsbsim wheel ships (folders with ``<name>/<name>.xml``)."""
    from pathlib import Path

    root = Path(_jsbsim().get_default_root_dir()) / "aircraft"
    return sorted(p.name for p in root.iterdir() if (p / f"{p.name}.xml").is_file())


def check_aircraft(name: str) -> None:
    """ConfigError unless jsbsim is installed and ships this aircraft."""
    known = shipped_aircraft()
    if name not in known:
        raise ConfigError(f"aircraft.model = '{PREFIX}{name}': the jsbsim package ships no aircraft {name!r}; "
                          f"known: {', '.join(known)}")


_READ = (
    "position/lat-geod-deg", "position/long-gc-deg", "position/h-sl-ft",
    "velocities/v-north-fps", "velocities/v-east-fps", "velocities/v-down-fps",
    "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad",
    "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec",
    "accelerations/a-pilot-x-ft_sec2", "accelerations/a-pilot-y-ft_sec2", "accelerations/a-pilot-z-ft_sec2",
    "velocities/vtrue-fps", "aero/alpha-rad", "aero/beta-rad",
    "fcs/left-aileron-pos-rad", "fcs/elevator-pos-rad", "fcs/rudder-pos-rad",
)


class JsbsimPlant:
    """One JSBSim aircraft, airborne at the start point; the :class:`~sitl.plant.base.Plant` shape."""

    def __init__(self, aircraft: str, *, lat_deg: float = 0.0, lon_deg: float = 0.0, alt_amsl_m: float = 1000.0,
                 airspeed_mps: float = 50.0, heading_rad: float = 0.0,
                 wind_ned_mps: Vec3 = (0.0, 0.0, 0.0)) -> None:
        jsbsim = _jsbsim()
        check_aircraft(aircraft)
        # JSBSim prints its banner from the constructor, before set_debug_level can say no; JSBSIM_DEBUG (read by
        # the constructor) silences it unless the user set it
        os.environ.setdefault("JSBSIM_DEBUG", "0")
        self.aircraft = aircraft
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        if not fdm.load_model(aircraft):
            raise ConfigError(f"aircraft.model = '{PREFIX}{aircraft}': JSBSim could not load it")
        self.fdm = fdm
        manager = fdm.get_property_manager()
        # property nodes, read and written without a name look-up each time (10x faster than fdm[name])
        self._nodes = {name: manager.get_node(name) for name in _READ}
        self._get = {name: node.get_double_value for name, node in self._nodes.items()}
        engines = max(1, fdm.get_propulsion().get_num_engines())
        self._set = (
            manager.get_node("fcs/aileron-cmd-norm").set_double_value,
            manager.get_node("fcs/elevator-cmd-norm").set_double_value,
            manager.get_node("fcs/rudder-cmd-norm").set_double_value,
            tuple(manager.get_node(f"fcs/throttle-cmd-norm[{i}]").set_double_value for i in range(engines)),
        )
        self.base_dt_s: float = fdm.get_delta_t()
        self.frame = LocalFrame(lat_deg, lon_deg, alt_amsl_m)
        self.alt0_amsl_m = alt_amsl_m
        self.time_s = 0.0
        self.fdm_steps = 0  # JSBSim steps taken, for cost measurements
        self.wind_ned: Vec3 = wind_ned_mps
        self.last_surfaces = Surfaces()
        self._start(airspeed_mps, heading_rad, trim=False)

    # --- set-up -----------------------------------------------------------------------------------------------
    def _set_wind(self, wind_ned_mps: Vec3) -> None:
        fdm = self.fdm
        fdm["atmosphere/wind-north-fps"] = wind_ned_mps[0] / FT_M
        fdm["atmosphere/wind-east-fps"] = wind_ned_mps[1] / FT_M
        fdm["atmosphere/wind-down-fps"] = wind_ned_mps[2] / FT_M
        self.wind_ned = wind_ned_mps

    def _start(self, airspeed_mps: float, heading_rad: float, *, trim: bool) -> None:
        fdm = self.fdm
        for name in ("aileron", "elevator", "rudder", "throttle"):  # the trim starts from neutral, every time
            fdm[f"fcs/{name}-cmd-norm"] = 0.0
        fdm["fcs/pitch-trim-cmd-norm"] = 0.0
        fdm["ic/lat-geod-deg"] = self.frame.lat_deg
        fdm["ic/long-gc-deg"] = self.frame.lon_deg
        fdm["ic/h-sl-ft"] = self.alt0_amsl_m / FT_M
        fdm["ic/psi-true-deg"] = math.degrees(heading_rad)
        fdm["ic/phi-deg"] = 0.0
        fdm["ic/gamma-deg"] = 0.0
        fdm["ic/vt-fps"] = airspeed_mps / FT_M
        fdm.set_dt(self.base_dt_s)
        if not fdm.run_ic():
            raise ConfigError(f"{PREFIX}{self.aircraft}: JSBSim refused the initial conditions")
        fdm["propulsion/set-running"] = -1
        if trim:
            fdm["simulation/do_simple_trim"] = 1  # full trim; raises when it fails
        self._set_wind(self.wind_ned)  # after run_ic and the trim, which both reset JSBSim's wind to the IC's (calm)
        self.time_s = 0.0
        self.start_airspeed_mps = airspeed_mps
        self.start_heading_rad = heading_rad

    def start_at_trim(self, airspeed_mps: float, heading_rad: float = 0.0) -> tuple[float, float]:
        """Re-initialise at the start point in JSBSim's full trim at this true airspeed; (pitch, throttle)."""
        try:
            self._start(airspeed_mps, heading_rad, trim=True)
        except CompanionError:
            raise
        except Exception as exc:  # JSBSim's TrimFailureError (a RuntimeError) names what failed
            raise ConfigError(f"{PREFIX}{self.aircraft}: JSBSim's trim at {airspeed_mps:.1f} m/s failed: {exc}") \
                from exc
        fdm = self.fdm
        self.last_surfaces = Surfaces(fdm["fcs/aileron-cmd-norm"], -fdm["fcs/elevator-cmd-norm"],
                                      -fdm["fcs/rudder-cmd-norm"], fdm["fcs/throttle-cmd-norm"])
        return fdm["attitude/theta-rad"], fdm["fcs/throttle-cmd-norm"]

    def trim(self, airspeed_mps: float) -> tuple[float, float]:
        """(pitch_rad, throttle) of JSBSim's trim at this true airspeed at the start point; set-up only (the
        aircraft is put back at the start point, trimmed)."""
        return self.start_at_trim(airspeed_mps, self.start_heading_rad)

    @property
    def trim_surfaces(self) -> Surfaces:
        """The surfaces of the last trim, in this SITL's signs."""
        return self.last_surfaces

    # --- running ----------------------------------------------------------------------------------------------
    def step(self, dt_s: float, surfaces: Surfaces, wind_ned_mps: Vec3 = (0.0, 0.0, 0.0)) -> Truth:
        if dt_s <= 0.0:
            return self.truth
        fdm = self.fdm
        n = max(1, math.ceil(dt_s / self.base_dt_s - 1e-9))
        h = dt_s / n
        if h != fdm.get_delta_t():
            fdm.set_dt(h)
        if wind_ned_mps != self.wind_ned:
            self._set_wind(wind_ned_mps)
        aileron, elevator, rudder, throttle = self._set
        aileron(max(-1.0, min(1.0, surfaces.aileron)))
        elevator(-max(-1.0, min(1.0, surfaces.elevator)))
        rudder(-max(-1.0, min(1.0, surfaces.rudder)))
        thr = max(0.0, min(1.0, surfaces.throttle))
        for set_throttle in throttle:
            set_throttle(thr)
        self.last_surfaces = surfaces
        run = fdm.run
        for _ in range(n):
            if not run():
                raise ConfigError(f"{PREFIX}{self.aircraft}: JSBSim stopped at t = {self.time_s:.2f} s")
        self.fdm_steps += n
        self.time_s += dt_s
        return self.truth

    @property
    def truth(self) -> Truth:
        nodes = self._get

        def get(name: str) -> float:
            return float(nodes[name]())
        pos = self.frame.to_ned(get("position/lat-geod-deg"), get("position/long-gc-deg"),
                                get("position/h-sl-ft") * FT_M)
        alt = get("position/h-sl-ft") * FT_M  # geodetic: the tangent plane's down drops below it with distance
        vel = (get("velocities/v-north-fps") * FT_M, get("velocities/v-east-fps") * FT_M,
               get("velocities/v-down-fps") * FT_M)
        roll, pitch, yaw = get("attitude/phi-rad"), get("attitude/theta-rad"), get("attitude/psi-rad")
        p, q, r = get("velocities/p-rad_sec"), get("velocities/q-rad_sec"), get("velocities/r-rad_sec")
        f = (get("accelerations/a-pilot-x-ft_sec2") * FT_M, get("accelerations/a-pilot-y-ft_sec2") * FT_M,
             get("accelerations/a-pilot-z-ft_sec2") * FT_M)
        quat = euler_to_quat(roll, pitch, yaw)
        if quat[0] < 0.0:  # the same attitude, scalar part positive (JSBSim's yaw runs 0..2 pi)
            quat = (-quat[0], -quat[1], -quat[2], -quat[3])
        # the specific force in NED (R f) plus gravity: the acceleration over the ground
        cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), \
            math.sin(yaw)
        an = cp * cy * f[0] + (sr * sp * cy - cr * sy) * f[1] + (cr * sp * cy + sr * sy) * f[2]
        ae = cp * sy * f[0] + (sr * sp * sy + cr * cy) * f[1] + (cr * sp * sy - sr * cy) * f[2]
        ad = -sp * f[0] + sr * cp * f[1] + cr * cp * f[2] + G0_MPS2
        tas = get("velocities/vtrue-fps") * FT_M
        wn, we, wd = self.wind_ned
        vn_air, ve_air, vd_air = vel[0] - wn, vel[1] - we, vel[2] - wd
        cpc = max(cp, 1e-9)
        euler_rates = (p + (q * sr + r * cr) * math.tan(pitch), q * cr - r * sr, (q * sr + r * cr) / cpc)
        s = self.last_surfaces
        return Truth(
            time_s=self.time_s,
            pos_ned_m=pos,
            alt_msl_m=alt,
            vel_ned_mps=vel,
            accel_ned_mps2=(an, ae, ad),
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=yaw,
            euler_rates_radps=euler_rates,
            airspeed_tas_mps=tas,
            alpha_rad=get("aero/alpha-rad"),
            beta_rad=get("aero/beta-rad"),
            gamma_rad=math.asin(max(-1.0, min(1.0, -vd_air / tas))) if tas > 0.1 else 0.0,
            course_air_rad=math.atan2(ve_air, vn_air),
            wind_ned_mps=self.wind_ned,
            known_rates_frd_radps=(p, q, r),
            known_specific_force_frd_mps2=f,
            quat_body_to_ned=quat,
            surfaces_rad=(get("fcs/left-aileron-pos-rad"), -get("fcs/elevator-pos-rad"), -get("fcs/rudder-pos-rad")),
            throttle=s.throttle,
        )
