"""ArduPlane 4.7, as recorded in ../shared/data/arduplane-sitl-guided-attitude.tlog.

- a 50 Hz loop; SET_MESSAGE_INTERVAL faster than half the loop rate is DENIED, others ACCEPTED;
- SET_ATTITUDE_TARGET honoured only in GUIDED, the mask read the ArduPlane way (inverted, 0b10000111 kept): with
  bit 128 clear roll, pitch *and yaw* come from q and the yaw (cdeg) goes straight to the rudder (4500 = full);
  with bit 128 set each cleared rate bit selects that axis from q; bit 64 clear takes the thrust as throttle;
- throttle = thrust x 100 %, slewing at THR_SLEWRATE (100 %/s); roll and pitch clamped to the limits;
- each commanded axis is held 3 s after its last message, then the autopilot's own GUIDED navigation (a loiter
  round the point where GUIDED was entered) takes that axis back, with no mode change and no message.
Attitude response matched to the recording (scripts/compare_arduplane.py): 63 % rise 0.43 s for a 30 deg roll step,
0.63 s for 60 deg (rate-limited), 0.39 s for a 7 deg pitch step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.fc.profile import FcProfile, NavTuning


@dataclass(frozen=True, slots=True)
class ArduPlaneProfile(FcProfile):
    def attitude_target_axes(self, msg: Any, roll: float, pitch: float, yaw: float) -> dict[str, float]:
        use = (~msg.type_mask) & 0b10000111  # ArduPlane's reading of the mask
        attitude_all = bool(use & 128)
        axes = {}
        if attitude_all or use & 1:
            axes["roll"] = max(-self.roll_limit_rad, min(self.roll_limit_rad, roll))
        if attitude_all or use & 2:
            axes["pitch"] = max(self.pitch_min_rad, min(self.pitch_max_rad, pitch))
        if attitude_all or use & 4:
            # the yaw of q, in centidegrees, is the rudder demand: 4500 = full deflection
            axes["rudder"] = max(-1.0, min(1.0, math.degrees(yaw) * 100.0 / 4500.0))
        if not msg.type_mask & 64:
            axes["throttle"] = max(0.0, min(1.0, msg.thrust))
        return axes


ARDUPLANE = ArduPlaneProfile(
    name="arduplane",
    autopilot_type=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    vehicle_type=mavlink.MAV_TYPE_FIXED_WING,
    modes={"MANUAL": 0, "CIRCLE": 1, "FBWA": 5, "CRUISE": 7, "AUTO": 10, "RTL": 11, "LOITER": 12, "GUIDED": 15},
    guided_mode="GUIDED",
    orbit_modes=frozenset({"GUIDED", "LOITER", "RTL"}),
    orbit_entry_modes=frozenset({"GUIDED", "LOITER"}),
    default_intervals_hz={  # SRx defaults, about 1 Hz
        "HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "ATTITUDE": 1.0, "GPS_RAW_INT": 1.0, "VFR_HUD": 1.0,
        "GLOBAL_POSITION_INT": 1.0, "RAW_IMU": 1.0, "SCALED_PRESSURE": 1.0,
    },
    available=(  # sensors first, the attitude last
        "HEARTBEAT", "SYS_STATUS", "RAW_IMU", "SCALED_IMU2", "HIGHRES_IMU", "GPS_RAW_INT", "AIRSPEED",
        "SCALED_PRESSURE", "VFR_HUD", "GLOBAL_POSITION_INT", "SERVO_OUTPUT_RAW", "ATTITUDE",
    ),
    throttle_slew_per_s=1.0,  # THR_SLEWRATE 100 %/s
    # its own height hold gentle enough not to porpoise a 6-DOF at 22 m/s (the default gains limit-cycle there,
    # as the skeleton's do: ArduPlane's TECS does not)
    nav=NavTuning(alt_to_pitch=0.01, climb_to_pitch=0.03),
)
