"""The setpoint schedule, on the flight controller's clock. Pure.

A clock sample (the estimator says which kind: ATTITUDE today, IMU samples once the INS filter lands) at or past
the next due time, with a quarter-period of tolerance for jitter, is due and triggers one setpoint; the next due
time then advances by one period. After a gap longer than a period the schedule re-phases on the sample that ends
it.
"""

from __future__ import annotations


class SetpointSchedule:
    def __init__(self, rate_hz: float) -> None:
        self.period_us = round(1e6 / rate_hz)
        self._next_due_us: int | None = None

    def reset(self) -> None:
        self._next_due_us = None

    def due(self, time_us: int) -> bool:
        """Whether a setpoint is due at this clock sample's time (advancing the schedule if so)."""
        period = self.period_us
        if self._next_due_us is not None and time_us < self._next_due_us - period // 4:
            return False
        if self._next_due_us is None or time_us - self._next_due_us > period:
            self._next_due_us = time_us + period
        else:
            self._next_due_us += period
        return True
