"""The mission client against the emulated flight controller's MissionProtocol (sitl/fc/mission.py), both profiles:
download on connect, again after a ground station's upload, timeouts and retries, MISSION_CURRENT, MISSION_SET_CURRENT,
and a replay giving the same mission samples back."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.config import CompanionConfig, ControlConfig, RecordConfig
from companion.guidance.mission import AltFrame, MissionCommand
from companion.logs.layout import SAMPLE_TOPICS
from companion.logs.mcapio import scan
from companion.logs.replay import replay
from companion.mavlink.mission_client import MissionClient, Phase
from companion.mavlink.transport import MemoryTransport
from companion.service import CompanionService
from companion.types import MissionCurrent, MissionUpdate, Profile, Sample, StepResult
from sitl.fc.mission import MissionProtocol, waypoint
from sitl.run.simulation import Simulation
from sitl.scenario import load_scenario
from tests.unit._sitl_flight import LOOP_S, SimClock
from tests.unit._sitl_flight import Flight as SitlFlight

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = {"arduplane": REPO / "sitl" / "scenarios" / "heading-hold.toml",
             "px4": REPO / "sitl" / "scenarios" / "heading-hold-px4.toml"}
GCS = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)


class Capture:
    """A sink that keeps the samples and results the core saw."""

    def __init__(self) -> None:
        self.samples: list[Sample] = []
        self.results: list[StepResult] = []

    def record(self, sample: Sample, step: StepResult) -> None:
        self.samples.append(sample)
        self.results.append(step)

    def close(self) -> None:
        pass

    def of(self, kind: type) -> list[Any]:
        return [s for s in self.samples if isinstance(s, kind)]


class Flight(SitlFlight):
    def gcs(self, msg: Any) -> list[Any]:
        """One message from a ground station on the FC's second port; the FC's answers to it."""
        for m in self.sim.server.parse(bytes(msg.pack(GCS))):
            self.sim.server.handle(m, self.sim.time_s, link=1)
        return self.sim.server.answers(1)


def flight(profile: str, items: list[Any], sink: Any = None, record_dir: Path | None = None) -> Flight:
    sim = Simulation(load_scenario(SCENARIOS[profile]))
    sim.server.mission.load(items)
    clock, tr = SimClock(), MemoryTransport()
    config = CompanionConfig(control=ControlConfig(profile=Profile(profile)),
                             record=RecordConfig(dir=str(record_dir) if record_dir else ""))
    return Flight(sim, CompanionService(config, tr, clock, sink=sink), clock, tr)


def square(lat: float, lon: float, n: int = 4) -> list[Any]:
    pts = [(lat + 0.002 * math.cos(2 * math.pi * k / n), lon + 0.003 * math.sin(2 * math.pi * k / n))
           for k in range(n)]
    return [waypoint(a, b, 100.0 + 5 * k) for k, (a, b) in enumerate(pts)]


def upload(f: Flight, items: list[Any]) -> None:
    """A ground station's whole upload, item by item as the FC asks."""
    got = f.gcs(mavlink.MAVLink_mission_count_message(1, 1, len(items)))
    for _ in range(len(items)):
        req = got[-1]
        assert req.get_type() in ("MISSION_REQUEST", "MISSION_REQUEST_INT")
        it = items[req.seq]
        got = f.gcs(mavlink.MAVLink_mission_item_int_message(1, 1, req.seq, it.frame, it.command, 0, 1, *it.params,
                                                             it.x, it.y, it.z))
    assert got[-1].get_type() == "MISSION_ACK" and got[-1].type == mavlink.MAV_MISSION_ACCEPTED


@pytest.mark.parametrize("profile", ["arduplane", "px4"])
def test_downloads_the_mission_on_connect_and_feeds_it_to_the_core(profile: str) -> None:
    sink = Capture()
    sim0 = Simulation(load_scenario(SCENARIOS[profile]))
    lat, lon = sim0.server.frame.lat_deg, sim0.server.frame.lon_deg
    items = square(lat, lon, 6)
    f = flight(profile, items, sink)
    f.fly(5.0)
    client = f.service.missions
    updates = sink.of(MissionUpdate)
    assert len(updates) == 1
    mission = updates[0].mission
    assert mission is not None and client.mission == mission
    assert len(mission.items) == 6
    offset = 1 if profile == "arduplane" else 0  # ArduPlane's item 0 is home
    assert [i.seq for i in mission.items] == list(range(offset, 6 + offset))
    first = mission.items[0]
    assert first.command is MissionCommand.WAYPOINT and first.alt_frame is AltFrame.RELATIVE_HOME
    assert first.lat_deg == pytest.approx(items[0].x / 1e7, abs=1e-9)
    assert first.alt_m == pytest.approx(100.0)
    assert mission.items[5].alt_m == pytest.approx(125.0)
    # home: ArduPlane's item 0; PX4's HOME_POSITION (asked for on connect)
    assert mission.home is not None
    assert mission.home.lat_deg == pytest.approx(lat, abs=1e-7)
    assert mission.home.alt_msl_m == pytest.approx(sim0.server.frame.alt_m, abs=1e-3)
    assert updates[0].time_us > 0
    assert client.downloads == 1 and client.phase is Phase.IDLE and client.timeouts == 0
    assert client.download_s is not None and client.download_s < 0.5  # 1 + 7 round trips of one 20 ms loop each
    currents = sink.of(MissionCurrent)
    assert [c.seq for c in currents] == [offset]  # on change only, though the FC sends it at 1 Hz
    assert f.service.summary()["mission"]["items"] == 6


def flying_a_downloaded_square(profile: str) -> tuple[Any, Capture, float, float]:
    """The companion 3 s into a flight with a 4-item square downloaded once: (flight, its sink, lat, lon of home)."""
    sink = Capture()
    sim0 = Simulation(load_scenario(SCENARIOS[profile]))
    lat, lon = sim0.server.frame.lat_deg, sim0.server.frame.lon_deg
    f = flight(profile, square(lat, lon, 4), sink)
    f.fly(3.0)
    assert f.service.missions.downloads == 1
    return f, sink, lat, lon


@pytest.mark.parametrize("profile", ["arduplane", "px4"])
def test_downloads_again_after_a_ground_station_uploads_another_mission(profile: str) -> None:
    f, sink, lat, lon = flying_a_downloaded_square(profile)
    new = square(lat + 0.001, lon, 5)
    upload(f, ([waypoint(lat, lon, 0.0)] if profile == "arduplane" else []) + new)
    f.fly(3.0)  # MISSION_CURRENT's total moved: downloaded again
    updates = sink.of(MissionUpdate)
    assert len(updates) == 2
    mission = updates[1].mission
    assert mission is not None and len(mission.items) == 5
    assert mission.items[0].lat_deg == pytest.approx(new[0].x / 1e7, abs=1e-9)
    assert f.service.missions.downloads == 2


@pytest.mark.parametrize("profile", ["arduplane", "px4"])
def test_a_reupload_with_the_same_item_count_is_noticed_by_its_mission_id(profile: str) -> None:
    # GIVEN the companion flying a downloaded 4-item mission
    f, sink, lat, lon = flying_a_downloaded_square(profile)
    first_id = f.sim.server.mission.mission_id()
    # WHEN a ground station uploads another mission of 4 items (its MISSION_ACK goes to the ground station only)
    new = square(lat + 0.001, lon, 4)
    upload(f, ([waypoint(lat, lon, 0.0)] if profile == "arduplane" else []) + new)
    assert f.sim.server.mission.mission_id() != first_id
    f.fly(3.0)
    # THEN MISSION_CURRENT's mission_id moved though its total did not, and the new mission was downloaded
    updates = sink.of(MissionUpdate)
    assert len(updates) == 2 and f.service.missions.downloads == 2
    mission = updates[1].mission
    assert mission is not None and len(mission.items) == 4
    assert mission.items[0].lat_deg == pytest.approx(new[0].x / 1e7, abs=1e-9)


def test_a_mission_id_that_moves_during_a_download_starts_it_again() -> None:
    # GIVEN a download under way (the list asked for) and a MISSION_CURRENT with id 7 seen
    sent: list[Any] = []
    c = MissionClient(sent.append, system_id=1, component_id=191, home_in_list=False)
    fc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)

    def hear(msg: Any, t: float) -> None:
        for m in fc.parse_buffer(msg.pack(fc)) or []:
            c.on_message(m, t)

    c.restart((1, 1), 0.0)
    c.tick(0, 0.0)
    hear(mavlink.MAVLink_mission_current_message(0, 3, 3, 0, 7), 0.1)
    hear(mavlink.MAVLink_mission_count_message(1, 191, 3), 0.2)
    assert c.phase is Phase.ITEMS
    # WHEN the id moves (another plan of the same count)
    hear(mavlink.MAVLink_mission_current_message(0, 3, 3, 0, 8), 0.3)
    # THEN the download starts again from the list; the same id again changes nothing
    assert c.phase is Phase.WANT_LIST
    sent.clear()
    c.tick(0, 0.3)
    assert [m.get_type() for m in sent] == ["MISSION_REQUEST_LIST"]
    hear(mavlink.MAVLink_mission_current_message(0, 3, 3, 0, 8), 0.4)
    assert c.phase is Phase.LISTING


def test_an_accepted_upload_acknowledged_to_a_ground_station_starts_a_download() -> None:
    sent: list[Any] = []
    c = MissionClient(sent.append, system_id=1, component_id=191, home_in_list=True)
    fc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    c.restart((1, 1), 0.0)
    c.tick(0, 0.0)
    assert [m.get_type() for m in sent] == ["MISSION_REQUEST_LIST"]
    for m in fc.parse_buffer(mavlink.MAVLink_mission_count_message(1, 191, 0).pack(fc)) or []:
        c.on_message(m, 0.1)
    assert c.phase is Phase.IDLE and [type(s) for s in c.take(5)] == [MissionUpdate]
    sent.clear()
    for m in fc.parse_buffer(mavlink.MAVLink_mission_ack_message(255, 190, 0).pack(fc)) or []:
        c.on_message(m, 1.0)
    c.tick(0, 1.0)
    assert [m.get_type() for m in sent] == ["MISSION_REQUEST_LIST"]


@pytest.mark.parametrize("profile", ["arduplane", "px4"])
def test_unanswered_requests_are_retried_then_the_download_is_tried_again_later(profile: str) -> None:
    sim0 = Simulation(load_scenario(SCENARIOS[profile]))
    f = flight(profile, square(sim0.server.frame.lat_deg, sim0.server.frame.lon_deg), Capture())
    f.dropped = {"MISSION_REQUEST_INT"}  # the FC never hears our item requests
    c = f.service.missions
    while c.phase is not Phase.ITEMS:  # connected (the lock takes 3 heartbeats), the count heard
        f.fly(LOOP_S)
        assert f.clock.t < 110.0
    assert c.timeouts == 0
    f.fly(1.5 * 5 + 0.5)  # 5 tries, 1.5 s apart, then abandoned
    assert c.timeouts == 5 and c.abandoned == 1 and c.phase is Phase.WANT_LIST and c.mission is None
    f.dropped = set()
    f.fly(10.0)  # retry_after_s
    assert c.mission is not None and len(c.mission.items) == 4 and c.abandoned == 1


def test_a_lost_item_is_asked_for_again_after_the_timeout() -> None:
    fc_proto = MissionProtocol(home_in_list=True, request_int=False,
                               home=waypoint(47.0, 8.0, 400.0, mavlink.MAV_FRAME_GLOBAL))
    fc_proto.load(square(47.0, 8.0, 3))
    fc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    us = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
    sent: list[Any] = []
    c = MissionClient(sent.append, system_id=1, component_id=191, home_in_list=True)
    c.restart((1, 1), 0.0)
    lost = {2}
    t = 0.0
    while t < 5.0 and c.mission is None:
        c.tick(0, t)
        for m in list(sent):
            sent.remove(m)
            for m2 in us.parse_buffer(m.pack(us)) or []:
                for answer in fc_proto.handle(m2, t):
                    if answer.get_type() == "MISSION_ITEM_INT" and answer.seq in lost:
                        lost.discard(answer.seq)  # lost once
                        continue
                    for a in fc.parse_buffer(answer.pack(fc)) or []:
                        c.on_message(a, t)
        t += 0.1
    assert c.mission is not None and [i.seq for i in c.mission.items] == [1, 2, 3]
    assert c.timeouts == 1 and c.download_s == pytest.approx(0.3 + 1.5, abs=0.15)  # 3 round trips + 1 timeout


def test_the_item_guidance_flies_is_made_current_on_the_fc() -> None:
    sim0 = Simulation(load_scenario(SCENARIOS["arduplane"]))
    f = flight("arduplane", square(sim0.server.frame.lat_deg, sim0.server.frame.lon_deg), Capture())
    f.fly(4.0)
    assert f.sim.server.mission.current == 1 and f.service.missions.mission is not None
    f.service.missions.set_current(3)
    f.fly(1.0)
    assert f.sim.server.mission.current == 3
    assert f.service.missions.fc_current == 3 and f.service.missions.set_current_sent == 1
    f.fly(3.0)
    assert f.service.missions.set_current_sent == 1  # reported: not sent again


def test_a_refused_mission_is_an_update_without_mission_and_says_why() -> None:
    sink = Capture()
    sim0 = Simulation(load_scenario(SCENARIOS["arduplane"]))
    lat, lon = sim0.server.frame.lat_deg, sim0.server.frame.lon_deg
    land = dataclasses.replace(waypoint(lat, lon, 0.0), command=mavlink.MAV_CMD_NAV_LAND)
    f = flight("arduplane", [waypoint(lat, lon, 100.0), land], sink)
    f.fly(3.0)
    updates = sink.of(MissionUpdate)
    assert len(updates) == 1 and updates[0].mission is None
    assert f.service.missions.errors == ("item 2 (MAV_CMD_NAV_LAND): command: navigation command not supported "
                                         "(flown: MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_UNLIM, "
                                         "MAV_CMD_NAV_LOITER_TURNS, MAV_CMD_NAV_LOITER_TIME, "
                                         "MAV_CMD_NAV_RETURN_TO_LAUNCH)",)


def test_the_mission_samples_are_recorded_and_come_out_the_same_in_a_replay(tmp_path: Path) -> None:
    sim0 = Simulation(load_scenario(SCENARIOS["arduplane"]))
    f = flight("arduplane", square(sim0.server.frame.lat_deg, sim0.server.frame.lon_deg, 5), None, tmp_path / "rec")
    f.fly(4.0)
    upload(f, [waypoint(0.0, 0.0, 0.0), *square(sim0.server.frame.lat_deg, sim0.server.frame.lon_deg, 3)])
    f.fly(3.0)
    f.service.sink.close()
    rec = sorted((tmp_path / "rec").rglob("*.mcap"))
    assert len(rec) == 1
    out = tmp_path / "replayed.mcap"
    replay(rec[0], out)
    topics = frozenset((SAMPLE_TOPICS[MissionUpdate], SAMPLE_TOPICS[MissionCurrent]))

    def records(path: Path) -> list[tuple[str, bytes]]:
        return [(r.topic, bytes(r.data)) for r in scan(path, topics=topics)]

    got, again = records(rec[0]), records(out)
    assert [t for t, _ in got].count(SAMPLE_TOPICS[MissionUpdate]) == 2
    assert got == again


class _Guided:
    """A guidance that flies on the hold's setpoints and reports flying item 2 once a mission has been seen."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.seen = inner, None

    def observe(self, sample: Sample) -> None:
        if isinstance(sample, MissionUpdate):
            self.seen = sample.mission

    def not_ready(self) -> str | None:
        return None if self.seen is not None else "no mission"

    def reset(self) -> None:
        self.inner.reset()

    def update(self, nav: Any) -> Any:
        return self.inner.update(nav)

    def mission_seq(self) -> int | None:
        return 2 if self.seen is not None else None


def test_the_core_waits_for_the_mission_then_its_mission_seq_reaches_the_fc() -> None:
    sim0 = Simulation(load_scenario(SCENARIOS["arduplane"]))
    items = square(sim0.server.frame.lat_deg, sim0.server.frame.lon_deg)
    sim = Simulation(load_scenario(SCENARIOS["arduplane"]))
    sim.server.mission.load(items)
    clock, tr = SimClock(), MemoryTransport()
    sink = Capture()
    config = CompanionConfig(control=ControlConfig(request_guided=True))
    service = CompanionService(config, tr, clock, sink=sink)
    service.core.guidance = _Guided(service.core.guidance)
    f = Flight(sim, service, clock, tr)
    f.fly(8.0)
    seqs = [r.mission_seq for r in sink.results if r.mission_seq is not None]
    assert seqs == [2]  # announced once
    assert f.sim.server.mission.current == 2 and service.missions.set_current_sent == 1
    assert service.summary()["setpoints_sent"] > 0
