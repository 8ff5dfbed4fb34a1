"""How long from a transport failure, or a flight-controller restart, to STREAMING again (injected clock).

The figures are printed (``-s``) and bounded: reopen back-off (0.5 s first), the lock (the next heartbeat with a
configured id, three consistent heartbeats at 1 Hz without one), the reboot belief (three messages on the new clock
and a heartbeat), then one stream window (2 s) of measured rates.
"""

from __future__ import annotations

import pytest
from _flight import Flight, config

from companion.mavlink.link import LinkState


def _until_streaming(f: Flight, limit_s: float = 20.0) -> float:
    start = f.clock.t
    while f.service.link.state is not LinkState.STREAMING:
        f.step()
        assert f.clock.t - start < limit_s, f.service.summary()["link_state"]
    return f.clock.t - start


@pytest.mark.parametrize(("fc_system_id", "bound_s"), [(0, 6.5), (1, 4.5)])
def test_time_to_streaming_after_a_transport_failure(fc_system_id: int, bound_s: float,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    f = Flight(config(fc_system_id=fc_system_id))
    first = _until_streaming(f)
    f.fly(1.0)
    f.tr.fail()  # the device vanishes; the flight controller goes on sending
    f.step()
    assert f.service.link.state is LinkState.DISCONNECTED and f.service.link.target is None
    again = _until_streaming(f)
    with capsys.disabled():
        print(f"\nreconnect (fc_system_id={fc_system_id}): start to streaming {first:.2f} s, "
              f"transport failure to streaming {again:.2f} s")
    assert again <= bound_s
    assert f.service.link.counters["opens"] == 2


@pytest.mark.parametrize(("fc_system_id", "bound_s"), [(0, 6.5), (1, 4.5)])
def test_time_to_streaming_after_a_flight_controller_restart(fc_system_id: int, bound_s: float,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    f = Flight(config(fc_system_id=fc_system_id))
    _until_streaming(f)
    f.fly(2.0)
    f.fly(4.0, fc=False)  # booting: silent for 4 s (the link is lost after 3 s)
    assert f.service.link.state is LinkState.DISCONNECTED
    f.fc_ms, f.k = 300, 0  # its clock restarted; heartbeat first, as at boot
    again = _until_streaming(f)
    s = f.service.summary()
    with capsys.disabled():
        print(f"\nreconnect (fc_system_id={fc_system_id}): flight-controller restart (first message after boot) "
              f"to streaming {again:.2f} s; reboot believed: {s['fc_reboots']}")
    assert s["fc_reboots"] == 1
    assert again <= bound_s
