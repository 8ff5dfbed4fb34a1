"""Read an ArduPilot DataFlash log (text ``.log`` or binary ``.bin``) into our samples, the simulator's truth and the
autopilot's own estimate, so the INS filter can run on a recorded flight and be scored beside ArduPilot's EKF.

Units and frames as ArduPilot logs them (AP_Logger LogStructure.h): IMU GyrX..Z rad/s, AccX..Z m/s^2, body FRD,
instance 0 only (IMU2/IMU3 are other messages); GPS Lat/Lng deg, Alt m AMSL, Spd m/s, GCrs deg, VZ m/s down,
NSats, HDop, with GPA's HAcc/VAcc m and SAcc m/s at the same TimeUS; ARSP Airspeed m/s (the calibrated airspeed),
Health; BARO Alt m (above the ground calibration), Press Pa; SIM Roll/Pitch/Yaw deg, Lat/Lng deg, Alt m AMSL;
ATT Roll/Pitch/Yaw deg and POS Lat/Lng deg, Alt m AMSL (the AHRS output, EKF2's primary core on this log).
Every TimeUS is the autopilot's boot clock, the samples' ``time_us``. pymavlink parses; this module lives in
``companion.mavlink`` because it is the only package that may import it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink import DFReader

from companion.types import AirData, BaroSample, GpsFix, ImuSample, Sample

TYPES = ["IMU", "GPS", "GPA", "ARSP", "BARO", "SIM", "ATT", "POS"]


@dataclass(frozen=True)
class Track:
    """A time series of geodetic position and Euler attitude (degrees where the log has them)."""

    time_us: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_m: np.ndarray
    roll_deg: np.ndarray
    pitch_deg: np.ndarray
    yaw_deg: np.ndarray


@dataclass(frozen=True)
class DataFlashFlight:
    samples: list[Sample]  # IMU, GPS, airspeed and baro samples in log order
    truth: Track  # SIM
    fc: Track  # ATT attitude and POS position of the autopilot, at ATT's times


def _track(rows: list[tuple[float, ...]]) -> Track:
    a = np.array(rows, dtype=float).reshape(-1, 7)
    return Track(a[:, 0].astype(np.int64), a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 5], a[:, 6])


def _open(path: Path) -> Any:
    if path.suffix.lower() == ".bin":
        return DFReader.DFReader_binary(str(path))
    return DFReader.DFReader_text(str(path))


def _close(reader: Any) -> None:
    for name in ("data_map", "filehandle"):  # the text reader has no close() of its own
        handle = getattr(reader, name, None)
        if handle is not None:
            handle.close()


def read_flight(path: Path | str) -> DataFlashFlight:
    reader = _open(Path(path))
    try:
        return _read(reader)
    finally:
        _close(reader)


def _read(reader: Any) -> DataFlashFlight:
    samples: list[Sample] = []
    sim: list[tuple[float, ...]] = []
    att: list[tuple[float, ...]] = []
    pos: list[tuple[float, ...]] = []
    gps: Any = None

    def flush_gps(gpa: Any) -> None:
        nonlocal gps
        if gps is None:
            return
        g = gps
        gps = None
        same = gpa is not None and gpa.TimeUS == g.TimeUS
        samples.append(GpsFix(
            time_us=int(g.TimeUS), fix_type=int(g.Status), lat_deg=float(g.Lat), lon_deg=float(g.Lng),
            alt_msl_m=float(g.Alt), ground_speed_mps=float(g.Spd), course_rad=math.radians(float(g.GCrs)),
            satellites=int(g.NSats), hdop=float(g.HDop), vdop=float(gpa.VDop) if same else None,
            h_acc_m=float(gpa.HAcc) if same else None, v_acc_m=float(gpa.VAcc) if same else None,
            vel_acc_mps=float(gpa.SAcc) if same else None))

    while True:
        m = reader.recv_match(type=TYPES)
        if m is None:
            break
        kind = m.get_type()
        if kind == "GPA":
            flush_gps(m)
            continue
        flush_gps(None)
        t = int(m.TimeUS)
        if kind == "IMU":
            samples.append(ImuSample(t, (float(m.AccX), float(m.AccY), float(m.AccZ)),
                                     (float(m.GyrX), float(m.GyrY), float(m.GyrZ))))
        elif kind == "GPS":
            gps = m
        elif kind == "ARSP":
            samples.append(AirData(t, float(m.Airspeed), bool(m.Health), False, "ARSP"))
        elif kind == "BARO":
            temp = float(m.Temp)
            samples.append(BaroSample(t, float(m.Press), temp + 273.15 if math.isfinite(temp) else None,
                                      float(m.Alt)))
        elif kind == "SIM":
            sim.append((t, m.Lat, m.Lng, m.Alt, m.Roll, m.Pitch, m.Yaw))
        elif kind == "POS":
            pos.append((t, m.Lat, m.Lng, m.Alt))
        elif kind == "ATT":
            att.append((t, m.Roll, m.Pitch, m.Yaw))
    flush_gps(None)
    return DataFlashFlight(samples, _track(sim), _merge(att, pos))


def _merge(att: list[tuple[float, ...]], pos: list[tuple[float, ...]]) -> Track:
    """ATT's attitude and POS's position (interpolated to ATT's times; both 25 Hz, logged in the same loop)."""
    a = np.array(att, dtype=float).reshape(-1, 4)
    p = np.array(pos, dtype=float).reshape(-1, 4)
    t = a[:, 0]
    return Track(t.astype(np.int64), np.interp(t, p[:, 0], p[:, 1]), np.interp(t, p[:, 0], p[:, 2]),
                 np.interp(t, p[:, 0], p[:, 3]), a[:, 1], a[:, 2], a[:, 3])
