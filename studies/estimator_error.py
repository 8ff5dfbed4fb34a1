"""The flight controller's estimate against the truth over a flight (what its ATTITUDE and GLOBAL_POSITION_INT
carry): RMS and maximum roll, pitch and yaw errors, and the horizontal and vertical position errors."""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.geo import wrap_pi
from sitl.run.simulation import Simulation


@dataclass(frozen=True, slots=True)
class EstimateErrors:
    roll_rms_deg: float
    pitch_rms_deg: float
    yaw_rms_deg: float
    roll_max_deg: float
    pitch_max_deg: float
    yaw_max_deg: float
    pos_h_rms_m: float
    alt_rms_m: float
    samples: int

    def row(self) -> str:
        return (f"roll {self.roll_rms_deg:.2f} deg rms (max {self.roll_max_deg:.2f}), pitch {self.pitch_rms_deg:.2f} "
                f"(max {self.pitch_max_deg:.2f}), yaw {self.yaw_rms_deg:.2f} (max {self.yaw_max_deg:.2f}); "
                f"position {self.pos_h_rms_m:.2f} m rms horizontal, {self.alt_rms_m:.2f} m vertical")


class ErrorLog:
    """Fed once per loop with the simulation; the estimate's errors against the truth."""

    def __init__(self) -> None:
        self.d: dict[str, list[float]] = {k: [] for k in ("roll", "pitch", "yaw", "h", "v")}

    def sample(self, sim: Simulation) -> None:
        e, s = sim.fc.estimate, sim.truth
        if e is None:
            return
        self.d["roll"].append(math.degrees(wrap_pi(e.roll_rad - s.roll_rad)))
        self.d["pitch"].append(math.degrees(e.pitch_rad - s.pitch_rad))
        self.d["yaw"].append(math.degrees(wrap_pi(e.yaw_rad - s.yaw_rad)))
        self.d["h"].append(math.hypot(e.north_m - s.north_m, e.east_m - s.east_m))
        self.d["v"].append(e.alt_msl_m - s.alt_msl_m)

    def result(self) -> EstimateErrors:
        def rms(k: str) -> float:
            v = self.d[k]
            return math.sqrt(sum(x * x for x in v) / len(v))

        def mx(k: str) -> float:
            return max(abs(x) for x in self.d[k])

        return EstimateErrors(rms("roll"), rms("pitch"), rms("yaw"), mx("roll"), mx("pitch"), mx("yaw"), rms("h"),
                              rms("v"), len(self.d["roll"]))
