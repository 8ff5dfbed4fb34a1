"""What the daemon tells the ground station (STATUSTEXT), rate-limited so that a flapping state cannot flood it.

At most one text per ``min_interval_s`` (1 s), and the same text at most once per ``repeat_s`` (10 s). Texts that
arrive faster wait in a short queue (``max_pending``, the oldest kept: they say what happened first) and leave one
a second; the rest are counted as suppressed. Pure: the caller passes the time (the service's injected clock).
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass


class Severity(enum.IntEnum):
    """MAV_SEVERITY values."""

    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6


@dataclass(frozen=True, slots=True)
class Announcement:
    severity: Severity
    text: str


class StatusTextLimiter:
    def __init__(self, min_interval_s: float = 1.0, repeat_s: float = 10.0, max_pending: int = 8) -> None:
        self.min_interval_s = min_interval_s
        self.repeat_s = repeat_s
        self._pending: deque[Announcement] = deque()
        self._max_pending = max_pending
        self._last_sent_s: float | None = None
        self._text_sent_s: dict[str, float] = {}
        self.sent = 0
        self.suppressed = 0

    def offer(self, severity: Severity, text: str, now_s: float) -> None:
        """Queue a text unless the same one left within ``repeat_s``, is already queued, or the queue is full."""
        last = self._text_sent_s.get(text)
        if ((last is not None and now_s - last < self.repeat_s) or any(a.text == text for a in self._pending)
                or len(self._pending) >= self._max_pending):
            self.suppressed += 1
            return
        self._pending.append(Announcement(severity, text))

    def due(self, now_s: float) -> Announcement | None:
        """The next text to send now, or None (nothing queued, or one left less than ``min_interval_s`` ago)."""
        if not self._pending or (self._last_sent_s is not None and now_s - self._last_sent_s < self.min_interval_s):
            return None
        out = self._pending.popleft()
        self._last_sent_s = now_s
        self._text_sent_s[out.text] = now_s
        if len(self._text_sent_s) > 64:  # bounded: forget texts older than the repeat window
            self._text_sent_s = {t: s for t, s in self._text_sent_s.items() if now_s - s < self.repeat_s}
        self.sent += 1
        return out
