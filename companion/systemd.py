"""What the daemon tells systemd, and where systemd lets it keep files. A no-op outside systemd.

- :class:`Notifier` speaks the ``sd_notify`` protocol (a datagram per message to ``$NOTIFY_SOCKET``, a path or an
  abstract ``@name``): ``READY=1`` once (the service calls it when the link first streams), ``STATUS=...`` lines,
  ``WATCHDOG=1`` and ``STOPPING=1``. The watchdog period is half of ``$WATCHDOG_USEC`` (when ``$WATCHDOG_PID`` is
  unset or ours), and :meth:`Notifier.pet` is called by the control loop itself once per iteration: a loop that
  hangs stops petting, and systemd kills and restarts the daemon after ``WatchdogSec``.
- :func:`state_directory` and :func:`logs_directory`: ``$STATE_DIRECTORY`` / ``$LOGS_DIRECTORY`` (set by the unit's
  ``StateDirectory=companion`` / ``LogsDirectory=companion``), or None outside systemd.

The shell's module: it reads the environment and opens a socket; the core never imports it.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Callable, Mapping
from pathlib import Path

log = logging.getLogger(__name__)

MIN_WATCHDOG_PERIOD_S = 0.05  # a WATCHDOG_USEC this small is a misconfiguration; do not spin on it
SEND_TIMEOUT_S = 0.1  # a datagram to systemd waits at most this long when its queue is full


def _watchdog_period_s(env: Mapping[str, str], pid: int) -> float | None:
    usec = env.get("WATCHDOG_USEC", "")
    watchdog_pid = env.get("WATCHDOG_PID", "")
    if not usec.isdigit() or int(usec) == 0:
        return None
    if watchdog_pid and watchdog_pid != str(pid):
        return None  # meant for another process (we were started by a wrapper that forwarded the environment)
    return max(int(usec) / 2e6, MIN_WATCHDOG_PERIOD_S)


class Notifier:
    """sd_notify to systemd; every method is a no-op without ``$NOTIFY_SOCKET``. Times from the injected clock."""

    def __init__(self, env: Mapping[str, str] | None = None, clock: Callable[[], float] | None = None) -> None:
        env = os.environ if env is None else env
        self._clock = clock or time.monotonic
        addr = env.get("NOTIFY_SOCKET", "")
        self._addr: str | None = ("\0" + addr[1:] if addr.startswith("@") else addr) or None
        self.watchdog_period_s = _watchdog_period_s(env, os.getpid()) if self._addr else None
        self._last_pet_s: float | None = None
        self._last_status = ""
        self.ready_sent = False
        self.sent = 0  # messages sent (for the summary and the tests)
        self.failed = 0

    @property
    def enabled(self) -> bool:
        return self._addr is not None

    def notify(self, message: str) -> bool:
        """Send one message (``KEY=VALUE`` lines); False when there is no systemd or the send failed."""
        if self._addr is None:
            return False
        try:  # a socket per message (a few a second at most): nothing to keep open or to leak
            with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
                sock.settimeout(SEND_TIMEOUT_S)  # a stuck systemd cannot stall the loop for long
                sock.sendto(message.encode("utf-8", errors="replace"), self._addr)
        except OSError as exc:
            self.failed += 1
            if self.failed == 1 or self.failed % 1000 == 0:
                log.warning("sd_notify to %r failed (%d so far): %s", self._addr, self.failed, exc)
            return False
        self.sent += 1
        return True

    def ready(self, status: str) -> None:
        """``READY=1`` the first time only (the unit is Type=notify: systemd waits for it to call us started)."""
        if not self.ready_sent:
            self.ready_sent = self.notify(f"READY=1\nSTATUS={status}") or not self.enabled
            self._last_status = status

    def status(self, text: str) -> None:
        """``STATUS=`` when the text changed (``systemctl status`` shows the newest)."""
        if text != self._last_status:
            self._last_status = text
            self.notify(f"STATUS={text}")

    def pet(self) -> None:
        """``WATCHDOG=1`` when half the watchdog period has passed since the last one; call from the loop itself."""
        if self.watchdog_period_s is None:
            return
        now = self._clock()
        if self._last_pet_s is None or now - self._last_pet_s >= self.watchdog_period_s:
            self._last_pet_s = now
            self.notify("WATCHDOG=1")

    def stopping(self, status: str = "stopping") -> None:
        self.notify(f"STOPPING=1\nSTATUS={status}")

    def close(self) -> None:
        """Nothing is held open between messages; kept so that the service's shutdown reads in order."""


def _directory(env: Mapping[str, str] | None, name: str) -> Path | None:
    value = (os.environ if env is None else env).get(name, "")
    if not value:
        return None
    return Path(value.split(":")[0])  # systemd joins several directories with ':'; ours is the first


def state_directory(env: Mapping[str, str] | None = None) -> Path | None:
    """``$STATE_DIRECTORY`` (``/var/lib/companion`` under the unit): the signing key and its timestamp live here."""
    return _directory(env, "STATE_DIRECTORY")


def logs_directory(env: Mapping[str, str] | None = None) -> Path | None:
    """``$LOGS_DIRECTORY`` (``/var/log/companion`` under the unit): the run summary goes here on exit."""
    return _directory(env, "LOGS_DIRECTORY")


def resolve_state_path(path: str | Path, env: Mapping[str, str] | None = None) -> Path:
    """A relative path in the configuration (e.g. a signing key file) is taken in the state directory, if any."""
    p = Path(path)
    base = state_directory(env)
    return base / p if base is not None and not p.is_absolute() else p
