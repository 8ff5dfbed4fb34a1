"""Guidance laws. Pure: estimates and targets in, setpoints out, time only from the estimates.

A :class:`Guidance` is one seam of the core: the heading-and-altitude hold (:mod:`companion.guidance.hold`) is its
first implementation; mission path following (NPFG) and energy control (TECS) come next. Each holds its own target
and parameters; :func:`companion.factory.build_core` builds it from the configuration.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:  # companion.types imports companion.guidance.mission: no import of it here at run time
    from companion.types import GuidanceOutput, NavState, Sample


class Guidance(Protocol):
    def observe(self, sample: Sample) -> None:
        """See one input sample (the core hands over every one): a law that flies a mission takes its
        :class:`~companion.types.MissionUpdate` and :class:`~companion.types.MissionCurrent` here; most ignore them."""
        ...

    def not_ready(self) -> str | None:
        """Why this law cannot steer now (no mission, an invalid one ...), or None when it can. While not None the
        engagement waits and sends nothing."""
        ...

    def reset(self) -> None:
        """Start from rest (integrators cleared): on every engagement and after a flight-controller reboot."""
        ...

    def update(self, nav: NavState) -> GuidanceOutput:
        """The setpoint for this estimate, with the law's internals as diagnostics."""
        ...

    def mission_seq(self) -> int | None:
        """The mission item being flown (the flight controller's sequence number), or None when not flying one."""
        ...
