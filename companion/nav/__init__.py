"""Navigation estimators. Pure: samples in, estimates out, time only from the samples.

An :class:`Estimator` is one seam of the core: the pass-through (:mod:`companion.nav.passthrough`) is its first
implementation, the INS filter its next. :func:`companion.factory.build_core` picks one from the configuration.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

from companion.types import FcAttitude, ImuSample, NavState, Sample


class Estimator(Protocol):
    """Samples in, a navigation estimate (with its local frame's origin) out."""

    @property
    def clock_sample(self) -> type[FcAttitude] | type[ImuSample]:
        """The sample type whose arrivals drive the setpoint schedule (FcAttitude for the pass-through, ImuSample
        for an INS filter): a new estimate is worth a setpoint only when this sample has come in."""
        ...

    def reset(self) -> None:
        """Forget everything (the flight controller rebooted)."""
        ...

    def update(self, sample: Sample) -> None:
        """Take one sample (any kind; the estimator ignores those it does not use)."""
        ...

    def settle(self) -> None:
        """Do the work the estimate just given did not need (an INS filter's delayed fusions): called once its
        setpoint is on the wire; a no-op where there is none. Calling it or not changes no result."""
        ...

    def estimate(self, time_us: int) -> NavState | None:
        """The estimate at ``time_us`` (the newest clock sample's time), or None before it has one."""
        ...

    def diagnostics(self) -> Mapping[str, float]:
        """Internals worth logging (innovations, test ratios ...) as of the latest estimate; may be empty."""
        ...
