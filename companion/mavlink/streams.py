"""Stream set-up: ask for each message at its rate, check the ACK, measure what arrives, re-ask when it falls short.

Rates are measured on the flight controller's clock (the newest message timestamp), so they mean the same in real
time and in a faster-than-real-time lockstep simulation. Requests are retried on the wall clock when unacknowledged.

Per autopilot (:data:`PLANS`, :func:`plan_rates`): ArduPlane streams about 1 Hz until asked, so every stream is
asked for at once. PX4 already streams what a companion needs on its onboard link (HIGHRES_IMU 50 Hz with its
biases removed, ATTITUDE 100 Hz, GLOBAL_POSITION_INT 50 Hz, VFR_HUD and its airspeed 10 Hz, GPS_RAW_INT ~8 Hz) and has
no RAW_IMU or AIRSPEED: its plan asks for HIGHRES_IMU in RAW_IMU's place, leaves AIRSPEED to VFR_HUD, and first
watches one window, asking only for what does not already arrive at par (``DEFAULT`` streams are never asked, so
PX4 keeps its own, faster, rates).

Bounded asking: a stream refused as unavailable (MAV_RESULT_UNSUPPORTED, or FAILED as PX4 answers) is asked for
once, logged once, never again for that flight controller, and replaced by its fallback (:data:`FALLBACKS`); the
refusals are in :meth:`StreamManager.refusals` (the daemon's summary). A stream accepted but arriving below par is
asked again at most ``MAX_REASKS`` windows in a row, then left ``SHORT`` until the next restart.
"""

from __future__ import annotations

import dataclasses
import enum
import logging
from collections.abc import Callable, Mapping
from typing import Any

from companion.mavlink import encode
from companion.mavlink.dialect import mavlink
from companion.types import Profile

log = logging.getLogger(__name__)

ACK_TIMEOUT_S = 1.0
MAX_TRIES = 3
MIN_RATE_HZ = 1.0  # after DENIED answers we halve the rate, down to this
# What "this autopilot has no such stream" looks like: MAV_RESULT_UNSUPPORTED (3), and MAV_RESULT_FAILED (4), which
# is what PX4 answers for a message it cannot stream (RAW_IMU, AIRSPEED: ../shared/data/README.md).
REFUSED_RESULTS = frozenset({mavlink.MAV_RESULT_UNSUPPORTED, mavlink.MAV_RESULT_FAILED})
MAX_REASKS = 3  # windows in a row an accepted stream below par is asked again; then it is left SHORT

# A stream refused as unsupported -> what carries the same data (RAW_IMU -> HIGHRES_IMU; AIRSPEED -> VFR_HUD's
# airspeed; HIGHRES_IMU -> RAW_IMU on ArduPilot boards without it). A fallback is added only once, and never when
# it was itself refused.
FALLBACKS: dict[str, str] = {
    "RAW_IMU": "HIGHRES_IMU",
    "SCALED_IMU": "HIGHRES_IMU",
    "AIRSPEED": "VFR_HUD",
    "HIGHRES_IMU": "RAW_IMU",
}


@dataclasses.dataclass(frozen=True, slots=True)
class StreamPlan:
    """What one autopilot is asked for: ``substitutes`` maps a configured stream to the one this autopilot has
    instead (``None``: carried by another stream already asked for); ``observe_first``: watch one window before
    asking, and ask only for what does not already arrive at par."""

    substitutes: Mapping[str, str | None]
    observe_first: bool


PLANS: dict[Profile, StreamPlan] = {
    Profile.ARDUPLANE: StreamPlan(substitutes={}, observe_first=False),
    Profile.PX4: StreamPlan(substitutes={"RAW_IMU": "HIGHRES_IMU", "SCALED_IMU": "HIGHRES_IMU", "AIRSPEED": None},
                            observe_first=True),
}


def plan_rates(profile: Profile, rates_hz: Mapping[str, float]) -> dict[str, float]:
    """The configured rates (names any case) as this autopilot's plan asks for them (upper-case names)."""
    subs = PLANS[profile].substitutes
    out: dict[str, float] = {}
    for name, hz in rates_hz.items():
        if hz <= 0:
            continue
        key = name.upper()
        target = subs.get(key, key)
        if target is None:
            continue
        out[target] = max(out.get(target, 0.0), hz)
    return out


class StreamState(enum.Enum):
    UNREQUESTED = "unrequested"
    PENDING = "pending"  # asked, no ACK yet
    ACCEPTED = "accepted"
    DENIED = "denied"  # refused even at the lowest rate we ask for
    FAILED = "failed"  # no ACK after MAX_TRIES
    UNSUPPORTED = "unsupported"  # the autopilot has no such message: asked once, never again; fallback instead
    DEFAULT = "default"  # already arrives at par without being asked (PX4's onboard streams): not requested
    SHORT = "short"  # accepted, but still below par after MAX_REASKS re-requests: left alone until a restart


# read on every loop iteration: an enum member read from its class costs ~0.2 us in Python 3.11 (EnumType has a
# __getattr__), a module global a tenth of that
_PENDING = StreamState.PENDING
_ID_COMMAND_ACK = mavlink.MAVLINK_MSG_ID_COMMAND_ACK
_NOT_JUDGED = (StreamState.DENIED, StreamState.UNSUPPORTED)  # a tuple: Enum.__hash__ is Python code


@dataclasses.dataclass(slots=True)
class StreamStatus:
    name: str
    msg_id: int
    wanted_hz: float
    asked_hz: float = 0.0
    state: StreamState = StreamState.UNREQUESTED
    tries: int = 0
    sent_wall_s: float = 0.0
    count: int = 0
    measured_hz: float | None = None
    requests: int = 0
    reasks: int = 0  # re-requests in a row for arriving below par
    fallback_for: str | None = None  # the refused stream this one replaces


class StreamManager:
    """Requests message intervals and keeps them. A :class:`~companion.mavlink.services.LinkService`."""

    def __init__(
        self,
        rates_hz: Mapping[str, float],
        send: Callable[[Any], None],
        window_s: float = 2.0,
        min_fraction: float = 0.7,
        observe_first: bool = False,
    ) -> None:
        self._send = send
        self._observe_first = observe_first
        self._observing = False  # the first window after a restart, in observe-first mode
        self.refused: dict[str, int] = {}  # stream name -> the MAV_RESULT that refused it (for this target)
        self._window_us = int(window_s * 1e6)
        self._min_fraction = min_fraction
        self.streams: dict[int, StreamStatus] = {}
        for name, hz in rates_hz.items():
            if hz > 0:
                msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name.upper()}")
                self.streams[msg_id] = StreamStatus(name.upper(), msg_id, hz, asked_hz=hz)
        self.target: tuple[int, int] | None = None  # set by restart(); messages from others are not counted
        self._window_start_us: int | None = None
        self._judge = False  # the first window after a restart is not judged: rates are still ramping up

    def restart(self, target: tuple[int, int], wall_s: float) -> None:
        """Ask for everything again (or, observe-first, watch first): after (re)connection or a reboot.

        What this flight controller refused as unsupported stays refused (and is not asked again) while the target
        is the same; a new target clears the refusals.
        """
        if target != self.target:
            self.refused.clear()
        self.target = target
        self._window_start_us = None
        self._judge = False
        self._observing = self._observe_first
        for s in self.streams.values():
            s.asked_hz = s.wanted_hz
            s.tries = 0
            s.measured_hz = None  # rates measured before are not this connection's: STREAMING waits for a window
            s.count = 0
            s.reasks = 0
            if s.name in self.refused:
                s.state = StreamState.UNSUPPORTED
            elif self._observing:
                s.state = StreamState.UNREQUESTED
            else:
                self._request(s, wall_s)

    def _request(self, s: StreamStatus, wall_s: float) -> None:
        if self.target is None:
            return
        s.state = StreamState.PENDING
        s.tries += 1
        s.requests += 1
        s.sent_wall_s = wall_s
        self._send(encode.set_message_interval(*self.target, s.msg_id, s.asked_hz))

    def on_message(self, msg: Any, wall_s: float) -> None:
        """Count the streams' messages from the flight controller and take its ACKs to our requests."""
        msg_id = msg.get_msgId()
        s = self.streams.get(msg_id)
        if s is None and msg_id != _ID_COMMAND_ACK:
            return  # neither a stream's message nor an answer
        if self.target is None or (msg.get_srcSystem(), msg.get_srcComponent()) != self.target:
            return
        if msg_id == _ID_COMMAND_ACK:
            self._on_ack(msg, wall_s)
            s = self.streams.get(msg_id)  # (the answer may have added a fallback stream)
        if s is not None:
            s.count += 1

    def _on_ack(self, msg: Any, wall_s: float) -> None:
        if msg.command != mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return
        pending = [s for s in self.streams.values() if s.state is StreamState.PENDING]
        if not pending:
            return
        # ACKs carry no message id: they answer our requests in order.
        s = min(pending, key=lambda st: st.sent_wall_s)
        if msg.result == mavlink.MAV_RESULT_ACCEPTED:
            s.state = StreamState.ACCEPTED
        elif msg.result in REFUSED_RESULTS:
            self._unsupported(s, int(msg.result), wall_s)
        elif msg.result == mavlink.MAV_RESULT_DENIED and s.asked_hz / 2 >= MIN_RATE_HZ:
            log.warning("flight controller denied %s at %.1f Hz; asking for %.1f Hz", s.name, s.asked_hz,
                        s.asked_hz / 2)
            s.asked_hz /= 2
            s.tries = 0
            self._request(s, wall_s)
        else:
            s.state = StreamState.DENIED
            log.warning("flight controller refused %s at %.1f Hz (result %d)", s.name, s.asked_hz, msg.result)

    def _unsupported(self, s: StreamStatus, result: int, wall_s: float) -> None:
        s.state = StreamState.UNSUPPORTED
        self.refused[s.name] = result
        fallback = FALLBACKS.get(s.name)
        if fallback is None or fallback in self.refused:
            log.warning("flight controller has no %s (result %d); no fallback: not asked again", s.name, result)
            return
        msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{fallback}")
        if msg_id in self.streams:
            log.warning("flight controller has no %s (result %d); %s, already asked for, stands in; not asked again",
                        s.name, result, fallback)
            return
        log.warning("flight controller has no %s (result %d); asking for %s at %.1f Hz instead; not asked again",
                    s.name, result, fallback, s.wanted_hz)
        f = StreamStatus(fallback, msg_id, s.wanted_hz, asked_hz=s.wanted_hz, fallback_for=s.name)
        self.streams[msg_id] = f
        self._request(f, wall_s)

    def tick(self, fc_time_us: int, wall_s: float) -> None:
        """Retry unacknowledged requests; at the end of each window, measure rates and re-ask those below par."""
        for s in self.streams.values():
            if s.state is _PENDING and wall_s - s.sent_wall_s > ACK_TIMEOUT_S:
                if s.tries < MAX_TRIES:
                    self._request(s, wall_s)
                else:
                    s.state = StreamState.FAILED
                    log.warning("no answer to the interval request for %s after %d tries", s.name, s.tries)
        if self._window_start_us is None:
            self._window_start_us = fc_time_us
            for s in self.streams.values():
                s.count = 0
            return
        elapsed_us = fc_time_us - self._window_start_us
        if elapsed_us < self._window_us:
            return
        for s in list(self.streams.values()):
            s.measured_hz = s.count * 1e6 / elapsed_us
            s.count = 0
            at_par = s.measured_hz >= self._min_fraction * s.asked_hz
            if self._observing and s.state is StreamState.UNREQUESTED:
                if at_par:
                    s.state = StreamState.DEFAULT
                    log.info("%s already arrives at %.1f Hz (%.1f Hz wanted): not requested", s.name,
                             s.measured_hz, s.wanted_hz)
                else:
                    self._request(s, wall_s)
            elif self._judge and s.state in (StreamState.ACCEPTED, StreamState.DEFAULT):
                if at_par:
                    s.reasks = 0
                elif s.reasks >= MAX_REASKS:
                    s.state = StreamState.SHORT
                    log.warning("%s still arrives at %.1f Hz of %.1f Hz after %d requests: not asked again until "
                                "the flight controller restarts", s.name, s.measured_hz, s.asked_hz, s.reasks)
                else:
                    log.info("%s arrives at %.1f Hz of %.1f Hz asked: asking again", s.name, s.measured_hz,
                             s.asked_hz)
                    s.reasks += 1
                    s.tries = 0
                    self._request(s, wall_s)
        self._window_start_us = fc_time_us
        self._judge = True
        self._observing = False

    @property
    def all_streaming(self) -> bool:
        if not self.streams:
            return False
        fraction = self._min_fraction
        for s in self.streams.values():  # (a loop: read every iteration, and cheaper than all() of a generator)
            if s.state not in _NOT_JUDGED and (s.measured_hz is None or not s.measured_hz >= fraction * s.asked_hz):
                return False
        return True

    def summary(self) -> dict[str, dict[str, Any]]:
        return {
            s.name: {"asked_hz": s.asked_hz, "measured_hz": s.measured_hz, "state": s.state.value,
                     "requests": s.requests}
            for s in self.streams.values()
        }

    def refusals(self) -> dict[str, dict[str, Any]]:
        """What the flight controller refused as unsupported, and what stands in for it."""
        stand_in = {s.fallback_for: s.name for s in self.streams.values() if s.fallback_for}
        return {name: {"result": result, "fallback": stand_in.get(name, FALLBACKS.get(name))}
                for name, result in self.refused.items()}
