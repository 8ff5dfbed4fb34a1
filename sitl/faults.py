"""Where faults act: the four places in every loop's path between the aircraft, its sensors, its flight controller
and the companion.

    plant truth --on_truth--> sensors --on_readings--> flight controller --on_downlink--> companion
                                                       flight controller <--on_uplink-- companion

Every loop of :class:`sitl.run.Simulation` and every byte of :class:`sitl.run.Runner` passes through one
:class:`FaultSeam`. There are no fault kinds yet: the scenario's ``[[faults]]`` section is still refused by name
(sitl/scenario.py), so the seam passes everything through unchanged and only counts what it saw. The fault-injection
issue adds kinds (GPS loss and jumps, sensor bias and freeze, link drops, delay and corruption) as objects the seam
holds, each acting at one of these four places from its start time. The flight controller's attitude loop reads the
truth directly (its AHRS is perfect for now); faults on its own estimate come with the FC estimator in sitl/fc/.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl.plant import Truth
from sitl.sensors import SensorReadings


@dataclass(slots=True)
class SeamCounts:
    truths: int = 0
    readings: int = 0
    downlink_bytes: int = 0
    uplink_bytes: int = 0


class FaultSeam:
    """The empty seam: every value passes unchanged (and is counted)."""

    def __init__(self) -> None:
        self.counts = SeamCounts()

    def on_truth(self, truth: Truth) -> Truth:
        """The truth the sensors measure."""
        self.counts.truths += 1
        return truth

    def on_readings(self, readings: SensorReadings) -> SensorReadings:
        """The sensor readings the flight controller receives."""
        self.counts.readings += 1
        return readings

    def on_downlink(self, data: bytes) -> bytes:
        """The bytes the flight controller sends to the companion."""
        self.counts.downlink_bytes += len(data)
        return data

    def on_uplink(self, data: bytes) -> bytes:
        """The bytes the companion sends to the flight controller."""
        self.counts.uplink_bytes += len(data)
        return data
