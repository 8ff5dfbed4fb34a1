"""A million mutated MAVLink frames through the real daemon in-process: link (MemoryTransport), decoder and core.

The flight controller (1/1) is locked and armed, in CRUISE (not GUIDED; ``request_guided`` off), and its own stream
(ATTITUDE 25 Hz, GPS and VFR_HUD 5 Hz, HEARTBEAT 1 Hz) arrives intact between the batches of mutated frames. The
mutations: bit flips, truncations, wrong length bytes, unknown message ids, false starts (a magic byte and junk),
and valid frames that are hostile: foreign system ids (heartbeats claiming GUIDED among them), non-finite and
extreme values from the flight controller's ids, forged reboots (its ids, earlier boot times, foreign sequence
numbers) and forged far-future clocks. They are generated with numpy from precomputed packed frames (a padded pool,
gathered and mutated a batch at a time, flattened by a length mask).

What must hold: no exception escapes and none is caught either (no faults); no setpoint, no mode request, no reboot,
the link's target never changes and the flight controller is locked once; every frame is accounted for: the bytes
(returned frames + skipped + buffered = fed), the messages (each returned one is the flight controller's, a
ground station's, or another sender's, counted by sender), the flight controller's (decoded, rejected by reason, or
unread), and the frames (each fed frame comes out, or is a framing count, or its magic byte was destroyed so its
bytes are skipped noise). The rate is printed (``-s``) and bounded so the test stays well under 2 minutes.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit"))
from _flight import CRUISE, Flight, Sender, config

FRAMES = 1_000_000
BATCH = 100  # mutated frames per daemon step (40 ms of the injected clock)
WIDTH = 280  # the pool's padded row: a MAVLink 2 frame is at most 280 bytes
SEED = 20261214

# mutation kinds and their shares
FLIP, TRUNCATE, LENGTH, UNKNOWN_ID, FALSE_START, VALID = range(6)
SHARES = np.array([0.30, 0.12, 0.10, 0.08, 0.10, 0.30])
UNKNOWN_IDS = np.array([3, 8, 9, 10, 12, 13, 14, 15, 16, 17, 60000, 0xFFFFFF], dtype=np.uint32)


def _pool() -> tuple[list[bytes], list[bytes]]:
    """(frames to mutate, valid hostile frames), packed once."""
    rng = np.random.default_rng(SEED)
    fc = Sender(1, 1)
    nan, inf = math.nan, math.inf
    base: list[bytes] = []
    for k in range(40):  # the flight controller's own kinds of messages (mutated: none of them survives intact)
        ms = 5000 + 40 * k
        base += [fc.attitude(ms), fc.gps(ms), fc.vfr_hud(), fc.heartbeat(CRUISE), fc.timesync(k),
                 fc.pack(mavlink.MAVLink_scaled_pressure_message(ms, 1013.0, 0.1, 2000, 0)),
                 fc.pack(mavlink.MAVLink_raw_imu_message(ms * 1000, 1, 2, -1000, 3, 4, 5, 0, 0, 0)),
                 fc.pack(mavlink.MAVLink_global_position_int_message(ms, -353600000, 1491600000, 100000, 50000,
                                                                     100, 0, 0, 9000)),
                 fc.pack(mavlink.MAVLink_sys_status_message(1, 1, 1, 300, 12000, 500, 80, 0, 0, 0, 0, 0, 0)),
                 fc.pack(mavlink.MAVLink_param_value_message(b"RLL2SRV_P", 1.0, 9, 800, k))]
    hostile: list[bytes] = []
    for k in range(300):  # foreign systems: any message, heartbeats claiming GUIDED and autopilots among them
        other = Sender(int(rng.integers(2, 256)), int(rng.integers(0, 256)))
        hostile += [other.heartbeat(15, int(rng.choice([3, 12, 8, 0]))), other.attitude(int(rng.integers(0, 2**32))),
                    other.gps(5000), other.timesync(k), other.ack(),
                    other.pack(mavlink.MAVLink_set_mode_message(1, 1, 15))]
    for _ in range(200):  # the flight controller's ids: non-finite and extreme values, forged reboots
        forger = Sender(1, 1)
        forger.codec.seq = int(rng.integers(0, 256))
        ms = int(rng.integers(1, 2900))  # more than 2 s behind the stream's clock (which starts at 5 s)
        hostile += [
            forger.pack(mavlink.MAVLink_attitude_message(ms, nan, 0, 0, 0, 0, 0)),
            forger.pack(mavlink.MAVLink_attitude_message(ms, 0, inf, 0, 0, 0, 0)),
            forger.pack(mavlink.MAVLink_attitude_message(ms, 1e30, -1e30, 7.5, 0, 0, 0)),
            forger.attitude(ms),  # a forged reboot
            forger.gps(ms),  # a forged reboot
            forger.attitude(int(rng.integers(60_000_000, 2**32))),  # a forged far-future clock
            forger.pack(mavlink.MAVLink_gps_raw_int_message(ms * 1000, 3, 2**31 - 1, -(2**31), 2**31 - 1, 0xFFFF,
                                                            0xFFFF, 0xFFFF, 0xFFFF, 255)),
            forger.pack(mavlink.MAVLink_vfr_hud_message(inf, nan, 0, 0, -1e38, 1e38)),
            forger.pack(mavlink.MAVLink_vfr_hud_message(1e9, 0, 0, 0, 0, 0)),
            forger.pack(mavlink.MAVLink_scaled_pressure_message(ms, nan, inf, -32768, 0)),
            forger.pack(mavlink.MAVLink_highres_imu_message(ms * 1000, inf, nan, 1e38, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
                                                            0xFFFF)),
            forger.pack(mavlink.MAVLink_global_position_int_message(ms, 2**31 - 1, -(2**31), 0, 0, 32767, -32768,
                                                                    0, 0xFFFF)),
            forger.pack(mavlink.MAVLink_sys_status_message(2**32 - 1, 0, 2**32 - 1, 0, 0, 0, -1, 0, 0, 0, 0, 0, 0)),
        ]
    return base, hostile


def _padded(frames: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
    rows = np.zeros((len(frames), WIDTH), dtype=np.uint8)
    for i, f in enumerate(frames):
        rows[i, : len(f)] = np.frombuffer(f, dtype=np.uint8)
    return rows, np.array([len(f) for f in frames], dtype=np.int64)


class Mutator:
    def __init__(self) -> None:
        base, hostile = _pool()
        self.base, self.base_len = _padded(base)
        self.valid, self.valid_len = _padded(hostile)
        self.rng = np.random.default_rng(SEED + 1)
        self.counts = np.zeros(6, dtype=np.int64)
        self.magic_destroyed = 0

    def batch(self, n: int) -> bytes:
        rng = self.rng
        kind = rng.choice(6, size=n, p=SHARES)
        self.counts += np.bincount(kind, minlength=6)
        idx_b = rng.integers(0, len(self.base), n)
        rows, lens = self.base[idx_b], self.base_len[idx_b].copy()
        ar = np.arange(n)
        # bit flips: 1..3 bits anywhere in the frame (the magic byte included)
        flips = kind == FLIP
        for round_ in range(3):
            pos = (rng.random(n) * lens).astype(np.int64)
            bit = rng.integers(0, 8, n).astype(np.uint8)
            hit = flips & ((rng.random(n) < 0.6) | (round_ == 0))
            rows[ar[hit], pos[hit]] ^= np.left_shift(np.uint8(1), bit[hit])
        # truncation: a prefix (the next frame follows at once)
        trunc = kind == TRUNCATE
        lens[trunc] = 1 + (rng.random(trunc.sum()) * (lens[trunc] - 1)).astype(np.int64)
        # wrong length byte
        wrong = kind == LENGTH
        rows[wrong, 1] = rng.integers(0, 256, wrong.sum()).astype(np.uint8)
        # unknown message ids (MAVLink 2 id bytes 7..9)
        unk = kind == UNKNOWN_ID
        ids = rng.choice(UNKNOWN_IDS, unk.sum())
        rows[unk, 7], rows[unk, 8], rows[unk, 9] = ids & 0xFF, (ids >> 8) & 0xFF, (ids >> 16) & 0xFF
        # false starts: a magic byte and 0..24 random bytes
        fs = kind == FALSE_START
        k = int(fs.sum())
        rows[fs, :25] = rng.integers(0, 256, (k, 25)).astype(np.uint8)
        rows[fs, 0] = rng.choice(np.array([0xFD, 0xFE], dtype=np.uint8), k)
        lens[fs] = 1 + rng.integers(0, 25, k)
        # valid hostile frames, intact
        val = kind == VALID
        idx_v = rng.integers(0, len(self.valid), int(val.sum()))
        rows[val], lens[val] = self.valid[idx_v], self.valid_len[idx_v]
        self.magic_destroyed += int(((rows[:, 0] != 0xFD) & (rows[:, 0] != 0xFE)).sum())
        mask = np.arange(WIDTH)[None, :] < lens[:, None]
        return rows[mask].tobytes()


@pytest.mark.fuzz
def test_a_million_mutated_frames_through_link_decoder_and_core(capsys: pytest.CaptureFixture[str]) -> None:
    f = Flight(config(request_guided=False))
    f.mode = CRUISE
    f.fly(4.0)  # locked, streaming, armed in CRUISE: no setpoints, ever
    service, link = f.service, f.service.link
    assert link.target == (1, 1) and service.stats.setpoints_sent == 0
    framer = link._framer
    intact_before, frames_before = link.counters["from_fc"], framer.frames
    mut = Mutator()
    fed = 0
    t0 = time.perf_counter()
    intact = 0
    while fed < FRAMES:
        batch = mut.batch(BATCH)
        intact += (f.k % 25 == 0) + 1 + 2 * (f.k % 5 == 0) + f.acks_due
        f.tr.feed(f.fc_batch())
        f.tr.feed(batch)
        fed += BATCH
        service.step(0.0)
        while link.input_waiting:
            service.step(0.0)
        f.collect()
        assert link.target == (1, 1)
        f.clock.t += f.STEP_S
        f.fc_ms += 40
        f.k += 1
    elapsed = time.perf_counter() - t0
    rate = fed / elapsed
    with capsys.disabled():
        kinds = dict(zip(("flip", "truncate", "length", "unknown_id", "false_start", "valid"), mut.counts.tolist(),
                         strict=True))
        print(f"\nfuzz: {fed} mutated frames (+{intact} intact) in {elapsed:.1f} s: {rate:,.0f} frames/s; "
              f"kinds {kinds}")
    s = service.summary()
    with capsys.disabled():
        dec = service.decoder
        sources = {k: v for k, v in link.counters.items() if k.startswith("from_")}
        print(f"fuzz: framer {framer.counters()}; {sources}; decoded {sum(dec.decoded.values())}, "
              f"rejected {sum(dec.rejected.values())} ({len(dec.rejected)} reasons), unread {dec.unread}, "
              f"reboot claims rejected {s['reboot_claims_rejected']}")
    # nothing escaped, nothing was caught, nothing was steered
    assert s["faults"] == {}
    assert s["setpoints_sent"] == 0 and s["mode_requests"] == 0 and f.setpoints() == [] and f.mode_requests() == []
    assert s["fc_reboots"] == 0 and link.counters["fc_locks"] == 1 and link.target == (1, 1)
    assert s["reboot_claims_rejected"] > 1000
    # bytes: every byte fed is in a returned frame, skipped, or still buffered
    assert framer.frame_bytes + framer.skipped_bytes + framer.buffered == framer.bytes_fed
    # messages: each returned one was the flight controller's, a ground station's, or counted by its sender
    c = link.counters
    assert c["from_fc"] + c["from_gcs"] + c["from_candidate"] + c["from_other"] == framer.frames
    assert c["from_other"] == sum(link.foreign_senders.values()) + c["foreign_other"]
    assert len(link.foreign_senders) <= 64
    dec = service.decoder
    assert sum(dec.decoded.values()) + sum(dec.rejected.values()) + dec.unread == c["from_fc"]
    assert len(dec.rejected) <= 33
    # frames: each fed frame came out, or is a framing count, or its bytes were skipped as noise
    out = framer.frames - frames_before
    framing = framer.bad_frames + framer.unknown_ids + framer.undecodable + framer.unsigned + framer.bad_signatures
    assert out >= mut.counts[VALID] + intact, "every intact frame came out"
    assert fed + intact <= out + framing + mut.magic_destroyed
    assert c["from_fc"] - intact_before >= intact
    assert rate > 12_000, f"{rate:.0f} frames/s: the test would take too long in CI"

