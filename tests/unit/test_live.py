"""The live view (companion/live.py): a WebSocket client speaking Foxglove's protocol connects to the daemon's live
server during an in-process SITL flight, subscribes to channels, and receives and decodes their messages."""

from __future__ import annotations

import dataclasses
import json
import logging
import socket
import struct
import time
from typing import Any

import pytest

pytest.importorskip("foxglove", reason="the live view needs the foxglove-sdk package (the [live] extra)")
ws_client = pytest.importorskip("websockets.sync.client", reason="the test's WebSocket client is the websockets "
                                "package (the dev extra)")
jsonschema = pytest.importorskip("jsonschema")

from _sitl_flight import flight_config, start_flight  # noqa: E402

from companion.config import CompanionConfig, LiveConfig, RecordConfig  # noqa: E402
from companion.live import LIVE_TOPICS, LiveView, open_live_view  # noqa: E402
from companion.logs.layout import FG_GPS, FG_LOG, FG_TF, LINK, NAV, SETPOINT  # noqa: E402
from companion.logs.schema import schema_bytes  # noqa: E402
from companion.types import NavState  # noqa: E402

# foxglove-sdk 0.30 speaks the protocol under the name foxglove.sdk.v1 (its successor of foxglove.websocket.v1;
# the same messages): a client asking only for foxglove.websocket.v1 is refused with HTTP 400.
SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01


def live_config(record_dir: Any = None, **live: Any) -> CompanionConfig:
    cfg = flight_config(record_dir)
    return dataclasses.replace(cfg, live=LiveConfig(enabled=True, port=0, **live))


def connect(port: int) -> Any:
    return ws_client.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], open_timeout=5)


def advertised(ws: Any) -> dict[str, dict[str, Any]]:
    """The channels the server advertises (serverInfo comes first), by topic."""
    channels: dict[str, dict[str, Any]] = {}
    deadline = time.monotonic() + 5.0
    while len(channels) < len(LIVE_TOPICS) and time.monotonic() < deadline:
        msg = json.loads(ws.recv(timeout=5))
        if msg["op"] == "advertise":
            channels.update({c["topic"]: c for c in msg["channels"]})
    return channels


def subscribe(ws: Any, channels: dict[str, dict[str, Any]], topics: list[str]) -> dict[int, str]:
    subs = {i + 1: topic for i, topic in enumerate(topics)}
    ws.send(json.dumps({"op": "subscribe", "subscriptions": [
        {"id": sid, "channelId": channels[topic]["id"]} for sid, topic in subs.items()]}))
    return subs


def receive(ws: Any, subs: dict[int, str], seconds: float) -> dict[str, list[tuple[int, Any]]]:
    """The binary messageData frames received within ``seconds``: per topic, (timestamp, decoded JSON)."""
    got: dict[str, list[tuple[int, Any]]] = {t: [] for t in subs.values()}
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            frame = ws.recv(timeout=max(deadline - time.monotonic(), 0.01))
        except TimeoutError:
            break
        if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
            _, sid, t_ns = struct.unpack_from("<BIQ", frame)
            got[subs[sid]].append((t_ns, json.loads(frame[13:])))
    return got


def test_a_client_subscribes_and_decodes_the_flight_live() -> None:
    flight = start_flight(live_config())
    live = flight.service.live
    assert isinstance(live, LiveView) and live.port > 0
    try:
        flight.fly(2.0)
        with connect(live.port) as ws:
            assert ws.subprotocol == SUBPROTOCOL
            channels = advertised(ws)
            assert set(channels) == set(LIVE_TOPICS)
            # the schemas are the MCAP channels' (the same generated JSON Schema, under the same name)
            nav_ch = channels[NAV]
            assert nav_ch["schemaName"] == "companion.NavState" and nav_ch["encoding"] == "json"
            assert nav_ch["schemaEncoding"] == "jsonschema"
            assert nav_ch["schema"].encode() == schema_bytes(NavState)
            assert channels[FG_GPS]["schemaName"] == "foxglove.LocationFix"
            subs = subscribe(ws, channels, [NAV, FG_GPS, FG_TF, SETPOINT])
            time.sleep(0.3)  # the subscription reaches the server
            flight.fly(20.0)
            got = receive(ws, subs, 2.0)
    finally:
        flight.service.sink.close()
    for topic in (NAV, FG_GPS, FG_TF, SETPOINT):
        assert got[topic], f"nothing received on {topic}"
        schema = json.loads(channels[topic]["schema"])
        for _, value in got[topic]:
            jsonschema.validate(value, schema)
    navs = [v for _, v in got[NAV]]
    # /nav/estimate at every setpoint tick (25 Hz) over 20 s of flight, the GPS view thinned to 12.5 Hz at most
    assert len(navs) > 300 and len(got[FG_GPS]) <= 20 * 12.5 + 2
    assert any(n["healthy"] for n in navs)
    times = [n["time_us"] for n in navs]
    assert times == sorted(times) and times[-1] - times[0] > 15e6
    stamps = [t for t, _ in got[NAV]]
    assert stamps == sorted(stamps)  # log_time, the local monotonic clock (here the simulated one), in order
    assert got[FG_TF][0][1]["parent_frame_id"] == "map" and got[FG_TF][0][1]["child_frame_id"] == "base_link"
    s = flight.service.summary()["live"]
    assert s["sent"] >= len(navs) and s["dropped"] == 0


def test_nothing_is_built_while_nobody_watches_and_link_changes_are_served() -> None:
    flight = start_flight(live_config())
    live = flight.service.live
    try:
        flight.fly(5.0)
        time.sleep(0.2)
        assert live.sent == 0 and live.skipped > 100  # no client: no record built, none sent
        with connect(live.port) as ws:
            channels = advertised(ws)
            subs = subscribe(ws, channels, [LINK, FG_LOG])
            time.sleep(0.3)
            for _ in range(100):  # the flight controller falls silent for 10 s: the link is lost
                flight.clock.t += 0.1
                flight.service.step(0.0)
            got = receive(ws, subs, 1.0)
    finally:
        flight.service.sink.close()
    assert [v["state"] for _, v in got[LINK]] == ["disconnected"]
    assert any(v["message"] == "link disconnected" for _, v in got[FG_LOG])
    assert live.sent == sum(len(v) for v in got.values())


def test_a_full_queue_drops_and_counts_without_blocking() -> None:
    view = LiveView(LiveConfig(enabled=True, port=0, queue_size=100))
    try:
        flight = start_flight(flight_config(None), sink=view)
        view._stop.set()  # the live thread stops draining: the queue fills
        view._thread.join()
        flight.fly(10.0)
        assert view.dropped > 0 and len(view._queue) == 100
        sent = flight.service.summary()["setpoints_sent"]
        flight.fly(4.0)
        assert flight.service.summary()["setpoints_sent"] >= sent + 95  # control goes on at 25 Hz
    finally:
        view.server.stop()


def test_not_loopback_is_a_warning_and_a_taken_port_leaves_control_alone(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    view = LiveView(LiveConfig(enabled=True, host="0.0.0.0", port=0), RecordConfig())
    try:
        assert any(r.levelno == logging.WARNING and "not loopback" in r.message for r in caplog.records)
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            s.listen()
            taken = s.getsockname()[1]
            assert open_live_view(LiveConfig(enabled=True, port=taken)) is None
        assert any(r.levelno == logging.ERROR and "live view off" in r.message for r in caplog.records)
    finally:
        view.close()


def test_the_live_thread_waits_while_the_loop_is_busy_and_serves_once_it_is_idle(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # GIVEN a watched live view whose loop has said it is busy (its thread's JSON building holds the GIL, as the
    # recorder's writer's does), with a deferral far longer than this test
    import companion.live as live_module

    monkeypatch.setattr(live_module, "MAX_DEFER_S", 60.0)
    view = LiveView(LiveConfig(enabled=True, port=0))
    try:
        with connect(view.port) as ws:
            subs = subscribe(ws, advertised(ws), [LINK])
            time.sleep(0.3)
            view.loop_busy()
            for state in ("connected", "disconnected", "connected"):
                view.on_link_state(state)
            time.sleep(0.3)  # several of the live thread's periods
            # THEN nothing is built or sent while the loop is busy; all of it once the loop is idle
            assert view.sent == 0
            view.loop_idle()
            got = receive(ws, subs, 1.0)
    finally:
        view.close()
    assert [v["state"] for _, v in got[LINK]] == ["connected", "disconnected", "connected"]


def test_a_loop_that_is_never_idle_still_gets_its_live_view(monkeypatch: pytest.MonkeyPatch) -> None:
    import companion.live as live_module

    monkeypatch.setattr(live_module, "MAX_DEFER_S", 0.02)
    view = LiveView(LiveConfig(enabled=True, port=0))
    try:
        with connect(view.port) as ws:
            subs = subscribe(ws, advertised(ws), [LINK])
            time.sleep(0.3)
            view.loop_busy()
            for k in range(40):
                view.on_link_state(f"s{k}")
            got = receive(ws, subs, 2.0)
    finally:
        view.close()
    assert [v["state"] for _, v in got[LINK]] == [f"s{k}" for k in range(40)]
