"""The emulated flight controller: a MAVLink server (``server.py``, ``encoders.py``) in front of the flight
controller itself (``controller.py``: modes, arming, GUIDED setpoints and their lapse, throttle slew), its inner
attitude loop (``attitude.py``: attitude demands to surfaces; ArduPlane's roll and pitch controllers for a 6-DOF), its
own estimate (``estimator.py``: attitude and position from the sensors), its own navigation modes (``navigation.py``),
and a profile (``profile.py``; ``arduplane.py`` and ``px4.py``).

The flight controller reads only the sensor readings (its estimate), the plant's :class:`sitl.plant.Truth` (for its
own navigation, until that runs on the estimate too), and the trim it was configured with at set-up (as a tuned
ArduPlane has TRIM_THROTTLE); never the plant itself.
"""

from __future__ import annotations

from sitl.fc.arduplane import ARDUPLANE, ArduPlaneProfile
from sitl.fc.controller import Demands, FcStats, FcTrim, FlightController
from sitl.fc.profile import FcProfile
from sitl.fc.px4 import PX4, Px4Profile
from sitl.fc.server import MavlinkServer

PROFILES: dict[str, FcProfile] = {ARDUPLANE.name: ARDUPLANE, PX4.name: PX4}

__all__ = ["ARDUPLANE", "PROFILES", "PX4", "ArduPlaneProfile", "Demands", "FcProfile", "FcStats", "FcTrim",
           "FlightController", "MavlinkServer", "Px4Profile"]
