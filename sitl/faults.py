"""Where faults act, and the faults: the four places in every loop's path between the aircraft, its sensors, its
flight controller and the companion, plus the world (the wind) and the flight controller itself (a reboot).

    plant truth --on_truth--> sensors --on_readings--> flight controller --on_downlink--> companion
                                                       flight controller <--on_uplink-- companion

Every loop of :class:`sitl.run.Simulation` and every byte of :class:`sitl.run.Runner` passes through one
:class:`FaultSeam`. The scenario's ``[[faults]]`` entries (one :class:`Fault` each, parsed in sitl/scenario.py) act
from ``at_s`` for ``duration_s`` (``None``: to the end of the flight), at their place:

- on the readings the flight controller receives (so on what it streams): ``gps_dropout`` (no fix: GPS_RAW_INT
  reports fix type 1 and the FC's estimator coasts), ``gps_jump``, ``gps_degraded``, ``imu_bias_step``,
  ``pitot_blocked`` (the reading frozen at its value when the pitot blocked), ``baro_step``;
- on the bytes, frame by frame (MAVLink v1/v2 frames split out of each chunk): ``link_loss``, ``packet_loss``,
  ``packet_corruption`` (one byte flipped: the receiver's CRC check drops the frame), ``packet_duplication``,
  ``packet_reordering`` (a frame swapped with the next);
- on the world and the flight controller: ``wind_change`` (the steady wind replaced), ``fc_reboot`` (silent both
  ways for ``duration_s``, then up again with its clock from 0, its streams back to the defaults, no companion
  setpoints, in its boot mode).

Every random draw comes from the seam's own generator, seeded from the scenario's seed, so adding a fault does not
change the sensors' noise and a seed reproduces the same faults.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from companion.params import param
from sitl.atmosphere import G0_MPS2, R_AIR
from sitl.plant import Truth
from sitl.sensors import GpsReading, ImuReading, SensorReadings

if TYPE_CHECKING:
    from sitl.run.simulation import Simulation

EARTH_RADIUS_M = 6_371_000.0
FAULT_STREAM = 0xFA17  # the seam's generator: seeded with (scenario seed, this)


@dataclass(frozen=True, slots=True)
class Fault:
    at_s: float = param(0.0, lo=0.0, hi=86400.0, unit="s", doc="simulated time the fault starts")
    duration_s: float | None = param(None, lo=0.0, hi=86400.0, unit="s", doc="default: to the end of the flight")

    def active(self, t: float) -> bool:
        return self.at_s - 1e-9 <= t and (self.duration_s is None or t < self.at_s + self.duration_s - 1e-9)

    def ended(self, t: float) -> bool:
        return self.duration_s is not None and t >= self.at_s + self.duration_s - 1e-9


@dataclass(frozen=True, slots=True)
class GpsDropout(Fault):
    """The receiver loses its fix: the flight controller gets no GPS and reports fix type 1."""


@dataclass(frozen=True, slots=True)
class GpsJump(Fault):
    """Every fix displaced by ``jump_m`` towards ``bearing_deg`` (a multipath or spoofing step)."""

    jump_m: float = param(20.0, lo=-10000.0, hi=10000.0, unit="m", doc="size of the displacement")
    bearing_deg: float = param(0.0, lo=-360.0, hi=360.0, unit="deg", doc="direction of the jump (0 = north)")


@dataclass(frozen=True, slots=True)
class GpsDegraded(Fault):
    """Fewer satellites: extra white horizontal error of ``h_sigma_m`` per axis, reported in eph/h_acc."""

    h_sigma_m: float = param(5.0, lo=0.0, hi=100.0, unit="m", doc="extra horizontal error, each axis (1 sigma)")
    satellites: int = param(6, lo=0, hi=40, doc="what the receiver reports meanwhile")


@dataclass(frozen=True, slots=True)
class ImuBiasStep(Fault):
    """A bias step on every axis of the gyro and the accelerometer (a knock, a temperature jump)."""

    gyro_radps: float = param(0.01, lo=-1.0, hi=1.0, unit="rad/s", doc="on each axis")
    accel_mps2: float = param(0.0, lo=-5.0, hi=5.0, unit="m/s^2", doc="on each axis")


@dataclass(frozen=True, slots=True)
class PitotBlocked(Fault):
    """The pitot blocked (ice, an insect): the airspeed reading stays at its value when it blocked."""


@dataclass(frozen=True, slots=True)
class BaroStep(Fault):
    """The static pressure stepped as by a height change of ``step_m`` (a port covered, a cabin draught)."""

    step_m: float = param(10.0, lo=-1000.0, hi=1000.0, unit="m", doc="the baro altitude's step (up positive)")


DIRECTIONS = ("up", "down", "both")


@dataclass(frozen=True, slots=True)
class LinkLoss(Fault):
    """No byte passes in ``direction``: up (companion to FC), down (FC to companion) or both."""

    direction: str = param("both", choices=DIRECTIONS)


@dataclass(frozen=True, slots=True)
class PacketFault(Fault):
    rate: float = param(0.1, lo=0.0, hi=1.0, doc="probability per MAVLink frame")
    direction: str = param("both", choices=DIRECTIONS)

    def acts_on(self, down: bool) -> bool:
        return self.direction in ("both", "down" if down else "up")


@dataclass(frozen=True, slots=True)
class PacketLoss(PacketFault):
    """Each frame dropped with probability ``rate``."""


@dataclass(frozen=True, slots=True)
class PacketCorruption(PacketFault):
    """One byte of each frame flipped with probability ``rate`` (the receiver's CRC check then drops it)."""


@dataclass(frozen=True, slots=True)
class PacketDuplication(PacketFault):
    """Each frame sent twice with probability ``rate``."""


@dataclass(frozen=True, slots=True)
class PacketReordering(PacketFault):
    """Each frame swapped with the one after it with probability ``rate``."""


@dataclass(frozen=True, slots=True)
class FcReboot(Fault):
    """The flight controller restarts: silent both ways for ``duration_s`` (its boot), then streaming its default
    streams with its clock from 0, the companion's setpoints forgotten, in ``boot_mode``; it stays armed (an
    in-air watchdog reset)."""

    duration_s: float | None = param(2.0, lo=0.0, hi=600.0, unit="s", doc="the boot: nothing sent or heard")
    boot_mode: str | None = param(None, doc="the mode it boots in (INITIAL_MODE); default: the scenario's "
                                           "[start] mode")


@dataclass(frozen=True, slots=True)
class WindChange(Fault):
    """The steady wind replaced by this one (a front, a valley's outflow)."""

    north_mps: float = param(0.0, lo=-50.0, hi=50.0, unit="m/s", doc="velocity of the air (towards north)")
    east_mps: float = param(0.0, lo=-50.0, hi=50.0, unit="m/s")
    down_mps: float = param(0.0, lo=-10.0, hi=10.0, unit="m/s")


KINDS: dict[str, type[Fault]] = {
    "gps_dropout": GpsDropout, "gps_jump": GpsJump, "gps_degraded": GpsDegraded, "imu_bias_step": ImuBiasStep,
    "pitot_blocked": PitotBlocked, "baro_step": BaroStep, "link_loss": LinkLoss, "packet_loss": PacketLoss,
    "packet_corruption": PacketCorruption, "packet_duplication": PacketDuplication,
    "packet_reordering": PacketReordering, "fc_reboot": FcReboot, "wind_change": WindChange,
}


def split_frames(data: bytes) -> list[bytes]:
    """MAVLink v1/v2 frames of a chunk, in order; bytes that do not start a frame go out as one last piece."""
    out, i, n = [], 0, len(data)
    while i < n:
        if data[i] == 0xFD and i + 2 < n:
            size = 12 + data[i + 1] + (13 if data[i + 2] & 0x01 else 0)
        elif data[i] == 0xFE and i + 1 < n:
            size = 8 + data[i + 1]
        else:
            out.append(data[i:])
            break
        out.append(data[i:i + size])
        i += size
    return out


@dataclass(slots=True)
class SeamCounts:
    truths: int = 0
    readings: int = 0
    downlink_bytes: int = 0
    uplink_bytes: int = 0
    frames_dropped: int = 0
    frames_corrupted: int = 0
    frames_duplicated: int = 0
    frames_reordered: int = 0
    reboots: int = 0


class FaultSeam:
    """Every value passes through; the faults given act on it while they are active (none: all pass unchanged)."""

    def __init__(self, faults: Sequence[Fault] = (), seed: int = 0) -> None:
        self.faults = tuple(faults)
        self.counts = SeamCounts()
        self.rng = np.random.default_rng([seed, FAULT_STREAM])
        self.time_s = 0.0
        self._held: dict[int, Any] = {}  # per fault: what it froze (pitot) or drew (degraded fixes)
        self._rebooted: set[int] = set()

    def _active(self) -> list[tuple[int, Fault]]:
        return [(k, f) for k, f in enumerate(self.faults) if f.active(self.time_s)]

    # -- the world and the flight controller ----------------------------------------------------------------------
    def tick(self, t: float, sim: Simulation | None = None) -> None:
        """The loop's time; ends the reboots due (the flight controller up again)."""
        self.time_s = t
        for k, f in enumerate(self.faults):
            if isinstance(f, FcReboot) and k not in self._rebooted and f.ended(t):
                self._rebooted.add(k)
                self.counts.reboots += 1
                if sim is not None:
                    sim.reboot_fc(t, f.boot_mode)

    def at(self, t: float) -> None:
        """The time within a loop that readings are faulted at (an IMU sample between the loop's ticks)."""
        self.time_s = t

    def wind(self, t: float, wind: tuple[float, float, float]) -> tuple[float, float, float]:
        """The wind the plant flies in at t."""
        for f in self.faults:
            if isinstance(f, WindChange) and f.active(t):
                wind = (f.north_mps, f.east_mps, f.down_mps)
        return wind

    def fc_down(self) -> bool:
        """True while a rebooting flight controller neither sends nor hears."""
        return any(isinstance(f, FcReboot) for _, f in self._active())

    # -- the four places ------------------------------------------------------------------------------------------
    def on_truth(self, truth: Truth) -> Truth:
        """The truth the sensors measure."""
        self.counts.truths += 1
        return truth

    def on_readings(self, readings: SensorReadings) -> SensorReadings:
        """The sensor readings the flight controller receives."""
        self.counts.readings += 1
        r = readings
        for k, f in self._active():
            r = self._reading_fault(k, f, r)
        return r

    def _reading_fault(self, k: int, f: Fault, r: SensorReadings) -> SensorReadings:
        if isinstance(f, GpsDropout):
            return dataclasses.replace(r, gps=None)
        if isinstance(f, GpsJump) and r.gps is not None:
            b = math.radians(f.bearing_deg)
            return dataclasses.replace(r, gps=_moved(r.gps, f.jump_m * math.cos(b), f.jump_m * math.sin(b)))
        if isinstance(f, GpsDegraded) and r.gps is not None:
            held = self._held.get(k)
            if held is None or held[0] != r.gps.time_s:  # one draw per fix
                dn, de = self.rng.normal(0.0, f.h_sigma_m, 2) if f.h_sigma_m > 0 else (0.0, 0.0)
                g = r.gps
                h_acc = math.hypot(g.h_acc_m, f.h_sigma_m)
                g = dataclasses.replace(_moved(g, float(dn), float(de)), satellites=f.satellites, h_acc_m=h_acc,
                                        hdop=g.hdop * h_acc / max(g.h_acc_m, 1e-3))
                held = (r.gps.time_s, g)
                self._held[k] = held
            return dataclasses.replace(r, gps=held[1])
        if isinstance(f, ImuBiasStep) and r.imu is not None:
            i = r.imu
            a, w = f.accel_mps2, f.gyro_radps
            acc = (i.accel_frd_mps2[0] + a, i.accel_frd_mps2[1] + a, i.accel_frd_mps2[2] + a)
            gyr = (i.gyro_frd_radps[0] + w, i.gyro_frd_radps[1] + w, i.gyro_frd_radps[2] + w)
            return dataclasses.replace(r, imu=ImuReading(i.time_s, acc, gyr))
        if isinstance(f, PitotBlocked):
            if k not in self._held:
                self._held[k] = r.airspeed_cas_mps
            return dataclasses.replace(r, airspeed_cas_mps=self._held[k])
        if isinstance(f, BaroStep) and r.baro_pa is not None:
            temp = r.baro_temp_k or 288.15
            return dataclasses.replace(r, baro_pa=r.baro_pa * math.exp(-G0_MPS2 * f.step_m / (R_AIR * temp)))
        return r

    def on_downlink(self, data: bytes) -> bytes:
        """The bytes the flight controller sends to the companion."""
        self.counts.downlink_bytes += len(data)
        return self._bytes(data, down=True)

    def on_uplink(self, data: bytes) -> bytes:
        """The bytes the companion sends to the flight controller."""
        self.counts.uplink_bytes += len(data)
        return self._bytes(data, down=False)

    @property
    def acts_on_bytes(self) -> bool:
        """A packet fault is configured: it needs the frames themselves (the in-process driver without bytes
        cannot carry it)."""
        return any(isinstance(f, PacketFault) for f in self.faults)

    def link_passes(self, *, down: bool) -> bool:
        """Whether messages get through this loop without bytes (no link loss that way, no reboot in progress): the
        in-process driver's seam; a packet fault needs bytes (:attr:`acts_on_bytes`)."""
        active = self._active()
        if any(isinstance(f, FcReboot) for _, f in active):
            return False
        return not any(isinstance(f, LinkLoss) and f.direction in ("both", "down" if down else "up")
                       for _, f in active)

    def _bytes(self, data: bytes, *, down: bool) -> bytes:
        active = self._active()
        if not active or not data:
            return data
        if any(isinstance(f, FcReboot) for _, f in active):
            return b""
        if any(isinstance(f, LinkLoss) and f.direction in ("both", "down" if down else "up") for _, f in active):
            return b""
        packet = [f for _, f in active if isinstance(f, PacketFault) and f.acts_on(down)]
        if not packet:
            return data
        frames = split_frames(data)
        for f in packet:
            frames = self._packet_fault(f, frames)
        return b"".join(frames)

    def _packet_fault(self, f: PacketFault, frames: list[bytes]) -> list[bytes]:
        rng, c = self.rng, self.counts
        out: list[bytes] = []
        if isinstance(f, PacketReordering):
            i = 0
            while i < len(frames):
                if i + 1 < len(frames) and rng.random() < f.rate:
                    out += [frames[i + 1], frames[i]]
                    c.frames_reordered += 1
                    i += 2
                else:
                    out.append(frames[i])
                    i += 1
            return out
        for fr in frames:
            hit = rng.random() < f.rate
            if not hit:
                out.append(fr)
            elif isinstance(f, PacketLoss):
                c.frames_dropped += 1
            elif isinstance(f, PacketCorruption):
                pos = int(rng.integers(1, len(fr))) if len(fr) > 1 else 0
                mangled = bytearray(fr)
                mangled[pos] ^= 1 << int(rng.integers(0, 8))
                out.append(bytes(mangled))
                c.frames_corrupted += 1
            else:  # duplication
                out += [fr, fr]
                c.frames_duplicated += 1
        return out


def _moved(g: GpsReading, dn_m: float, de_m: float) -> GpsReading:
    lat = g.lat_deg + math.degrees(dn_m / EARTH_RADIUS_M)
    lon = g.lon_deg + math.degrees(de_m / (EARTH_RADIUS_M * math.cos(math.radians(g.lat_deg))))
    return dataclasses.replace(g, lat_deg=lat, lon_deg=lon)
