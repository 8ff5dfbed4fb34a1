"""Running the simulator: the :class:`Simulation` (plant + sensors + faults + flight controller in fixed loops),
the lockstep :class:`Runner`, the :class:`DaemonPort` to the companion (a real process over UDP, or in-process for
fast campaigns), and the outputs (metrics, truth, summary)."""

from __future__ import annotations

from sitl.run.lockstep import Runner
from sitl.run.outputs import summary_text
from sitl.run.port import DaemonPort, InProcessDaemonPort, SitlError, UdpDaemonPort
from sitl.run.simulation import LOOP_HZ, SUBSTEPS, Simulation

__all__ = [
           "LOOP_HZ",
           "SUBSTEPS",
           "DaemonPort",
           "InProcessDaemonPort",
           "Runner",
           "Simulation",
           "SitlError",
           "UdpDaemonPort",
           "summary_text",
]
