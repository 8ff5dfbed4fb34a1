"""A serial flight controller that disappears and comes back (USB re-enumeration), on pseudo-terminals."""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.mavlink.link import Link, LinkState
from companion.mavlink.transport import transport_from_url

FC = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
HB = bytes(mavlink.MAVLink_heartbeat_message(1, 3, 129, 10, 4, 3).pack(FC))


def new_pty(link_path: Path) -> int:
    """A fresh pty pair; the by-id style symlink is pointed at its slave, as udev does on re-enumeration."""
    master, slave = os.openpty()
    name = os.ttyname(slave)
    os.close(slave)
    os.set_blocking(master, False)  # a full buffer drops bytes, as a serial line with nobody reading does
    tmp = link_path.with_suffix(".new")
    tmp.symlink_to(name)
    tmp.replace(link_path)
    return master


def pump(link: Link, master: int | None, cond: object, timeout: float = 5.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if master is not None:
            with contextlib.suppress(BlockingIOError, OSError):
                os.write(master, HB)
        link.poll(0.02)
        link.housekeeping(0)
        if cond():  # type: ignore[operator]
            return True
    return False


@pytest.mark.timeout(30)
def test_serial_device_that_disappears_and_returns(tmp_path: Path) -> None:
    by_id = tmp_path / "usb-ArduPilot_fmuv3-if00"
    master = new_pty(by_id)
    link = Link(transport_from_url(str(by_id), 115200), time.monotonic, reconnect_min_s=0.05, reconnect_max_s=0.2,
                loss_timeout_s=1.0)
    try:
        assert pump(link, master, lambda: link.state is LinkState.CONNECTED)
        os.close(master)  # unplugged: the slave side now fails
        by_id.unlink()
        assert pump(link, None, lambda: link.counters["transport_failures"] >= 1)
        assert pump(link, None, lambda: link.counters["open_failures"] >= 1)  # still gone: back-off, no crash
        master = new_pty(by_id)  # plugged back in, as a new device behind the same by-id path
        assert pump(link, master, lambda: link.state is LinkState.CONNECTED and link.counters["opens"] >= 2)
    finally:
        link.close()
        with contextlib.suppress(OSError):
            os.close(master)
