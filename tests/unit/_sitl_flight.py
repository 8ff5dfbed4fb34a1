"""An in-process SITL flight for the recorder and log-tool tests: the simulator's plant, sensors and ArduPlane
emulator against the real daemon (CompanionService on a MemoryTransport and a simulated clock), in lockstep."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from companion.config import CompanionConfig, ControlConfig, HoldConfig, RecordConfig
from companion.mavlink.transport import MemoryTransport
from companion.service import CompanionService
from companion.sink import StepSink
from sitl.run.simulation import Simulation
from sitl.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "sitl" / "scenarios" / "heading-hold.toml"
LOOP_S = 0.02


class SimClock:
    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def flight_config(record_dir: Path | None, **record: Any) -> CompanionConfig:
    sc = load_scenario(SCENARIO)
    return CompanionConfig(
        control=ControlConfig(request_guided=True),
        hold=HoldConfig(heading_rad=math.radians(sc.hold.heading_deg), alt_msl_m=sc.hold_alt_m,
                        airspeed_mps=sc.hold_airspeed_mps),
        record=RecordConfig(dir=str(record_dir) if record_dir else "", **record),
    )


@dataclasses.dataclass
class Flight:
    sim: Simulation
    service: CompanionService
    clock: SimClock
    transport: MemoryTransport
    dropped: set[str] = dataclasses.field(default_factory=set)  # message types from us the FC never sees

    def fly(self, seconds: float) -> None:
        sim, tr = self.sim, self.transport
        for _ in range(round(seconds / LOOP_S)):
            msgs = sim.step()
            tr.feed(b"".join(sim.server.pack(m) for m in msgs))
            self.service.step(0.0)
            for sent in tr.sent:
                for m in sim.server.parse(sent):
                    if m.get_type() not in self.dropped:
                        sim.server.handle(m, sim.time_s)
            tr.sent.clear()
            self.clock.t += LOOP_S


def start_flight(config: CompanionConfig, sink: StepSink | None = None) -> Flight:
    sim = Simulation(load_scenario(SCENARIO))
    clock, tr = SimClock(), MemoryTransport()
    return Flight(sim, CompanionService(config, tr, clock, sink=sink), clock, tr)
