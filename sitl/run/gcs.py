"""A second MAVLink port for a ground station, served with the companion's: ``sitl run --gcs-port PORT``.

As ArduPilot's SITL does with ``--out udp:127.0.0.1:14550``, the simulator sends its flight controller's streams to
a ground station listening at 127.0.0.1:PORT (QGroundControl, ``mavutil udpin:``, MAVSDK ``udpin://``) and answers
what comes back: missions, parameters, commands go through the same server as the companion's (its link 1), each
answer to the port that asked. The port has its own parser and its own packet sequence.
"""

from __future__ import annotations

import contextlib
import socket
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.fc import MavlinkServer

GCS_LINK = 1


class GcsPort:
    def __init__(self, port: int, host: str = "127.0.0.1", *, system_id: int = 1) -> None:
        self.addr = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=1)
        self.mav.robust_parsing = True
        self.parser = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=1)
        self.parser.robust_parsing = True
        self.received = 0
        self.sent = 0

    def send(self, msgs: list[Any]) -> None:
        if not msgs:
            return
        data = b"".join(bytes(m.pack(self.mav)) for m in msgs)
        with contextlib.suppress(OSError):  # nobody listening yet
            self.sock.sendto(data, self.addr)
            self.sent += len(msgs)

    def serve(self, server: MavlinkServer, t: float) -> None:
        """Handle everything the ground station has sent; its answers wait in the server for :meth:`send`."""
        while True:
            try:
                data, _ = self.sock.recvfrom(65535)
            except OSError:  # nothing more (or the peer's port closed)
                return
            try:
                msgs = self.parser.parse_buffer(data) or []
            except Exception:  # pymavlink's parser raises plain Exceptions; a bad datagram is dropped
                continue
            for m in msgs:
                if m.get_type() != "BAD_DATA":
                    self.received += 1
                    server.handle(m, t, GCS_LINK)

    def close(self) -> None:
        self.sock.close()
