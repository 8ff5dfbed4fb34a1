"""Guidance laws. Pure: estimates and targets in, setpoints out, time only from the estimates.

A :class:`Guidance` is one seam of the core: the heading-and-altitude hold (:mod:`companion.guidance.hold`) is its
first implementation; mission path following (NPFG) and energy control (TECS) come next. Each holds its own target
and parameters; :func:`companion.factory.build_core` builds it from the configuration.
"""

from __future__ import annotations

from typing import Protocol

from companion.types import GuidanceOutput, NavState


class Guidance(Protocol):
    def reset(self) -> None:
        """Start from rest (integrators cleared): on every engagement and after a flight-controller reboot."""
        ...

    def update(self, nav: NavState) -> GuidanceOutput:
        """The setpoint for this estimate, with the law's internals as diagnostics."""
        ...
