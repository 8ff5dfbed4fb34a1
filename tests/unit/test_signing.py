"""MAVLink 2 signing: round trip, wrong key, unsigned, replay, forged timestamps, key files, persisted timestamps."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.mavlink.dialect import new_codec
from companion.mavlink.framing import Framer
from companion.mavlink.signing import (
    KEY_LEN,
    SignatureVerifier,
    Signing,
    SigningConfig,
    SigningError,
    TimestampStore,
    configure_codec,
    generate_key,
    load_key,
    passphrase_to_key,
    signing_timestamp,
)

KEY = bytes(range(1, 33))
OTHER = bytes(range(2, 34))
NOW = 1_765_000_000.0  # a UNIX time in 2025
RADIO = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS})


def fc(key: bytes | None, ts: int = signing_timestamp(NOW), link_id: int = 0) -> mavlink.MAVLink:
    codec = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    if key is not None:
        codec.signing.secret_key = key
        codec.signing.link_id = link_id
        codec.signing.timestamp = ts
        codec.signing.sign_outgoing = True
    return codec


def att(codec: mavlink.MAVLink, ms: int) -> bytes:
    return bytes(mavlink.MAVLink_attitude_message(ms, 0.1, -0.05, 1.5, 0.01, 0.02, 0.03).pack(codec))


def radio(codec: mavlink.MAVLink) -> bytes:
    return bytes(mavlink.MAVLink_radio_status_message(200, 190, 100, 10, 12, 0, 0).pack(codec))


def verifying_framer(require: bool = True) -> tuple[Framer, SignatureVerifier]:
    codec = new_codec(1, 191)
    verifier = configure_codec(codec, KEY, link_id=1, timestamp=signing_timestamp(NOW), require=require,
                               allow_unsigned_ids=RADIO)
    return Framer(codec), verifier


def test_signed_round_trip_between_two_codecs_with_the_same_key() -> None:
    ours = new_codec(1, 191)
    configure_codec(ours, KEY, link_id=3, timestamp=signing_timestamp(NOW))
    frame = att(ours, 42)
    assert len(frame) == 12 + 28 + 13 and frame[2] & 0x01  # signed: 13 more bytes, the flag set
    framer, verifier = verifying_framer()
    out = framer.feed(frame + att(ours, 43))
    assert [m.time_boot_ms for m in out] == [42, 43]
    assert all(m.get_signed() and m.get_link_id() == 3 for m in out)
    assert verifier.good == 2 and framer.bad_signatures == 0
    # and the other way: the flight controller signs, we verify
    out = framer.feed(att(fc(KEY), 1))
    assert len(out) == 1 and out[0].get_signed()


def test_wrong_key_is_dropped_whole_and_counted() -> None:
    framer, verifier = verifying_framer()
    forged = att(fc(OTHER), 7)
    good = att(fc(KEY), 8)
    out = framer.feed(forged + good)
    assert [m.time_boot_ms for m in out] == [8]
    assert framer.bad_signatures == 1 and verifier.bad == 1
    # a badly signed but otherwise valid frame is skipped whole, not byte by byte: no false starts inside it
    assert framer.skipped_bytes == len(forged) and framer.bad_frames == 0
    assert framer.bytes_fed == framer.frame_bytes + framer.skipped_bytes and framer.frames == 1
    # even an id allowed unsigned is refused with a bad signature
    assert framer.feed(radio(fc(OTHER))) == [] and framer.bad_signatures == 2


def test_unsigned_dropped_when_required_passed_when_not() -> None:
    framer, _ = verifying_framer(require=True)
    plain = fc(None)
    out = framer.feed(att(plain, 1) + radio(plain) + att(plain, 2))
    assert [m.get_type() for m in out] == ["RADIO_STATUS"]  # the one id allowed unsigned
    assert framer.unsigned == 2 and framer.skipped_bytes == 2 * len(att(plain, 1))
    assert framer.bytes_fed == framer.frame_bytes + framer.skipped_bytes + framer.buffered  # every byte accounted
    framer, _ = verifying_framer(require=False)
    out = framer.feed(att(plain, 1) + att(plain, 2) + att(fc(OTHER), 3))
    assert [m.time_boot_ms for m in out] == [1, 2]  # unsigned passes; a bad signature never does
    assert framer.unsigned == 0 and framer.bad_signatures == 1


def test_replayed_and_stale_timestamps_are_refused() -> None:
    framer, verifier = verifying_framer()
    sender = fc(KEY)
    first, second = att(sender, 1), att(sender, 2)
    assert len(framer.feed(first + second)) == 2
    assert framer.feed(first) == [] and framer.feed(second) == []  # replays
    assert verifier.replayed == 2 and framer.bad_signatures == 2
    # a new stream (another system) more than a minute behind our clock is refused; 30 s behind is accepted
    old = fc(KEY, ts=signing_timestamp(NOW - 61))
    old.srcSystem = 2
    assert framer.feed(att(old, 3)) == [] and verifier.stale_new_streams == 1
    recent = fc(KEY, ts=signing_timestamp(NOW - 30))
    recent.srcSystem = 3
    assert len(framer.feed(att(recent, 4))) == 1


def test_a_forged_far_future_timestamp_does_not_lock_out_the_real_stream() -> None:
    """pymavlink records a stream's timestamp before checking the signature; we check the signature first."""
    framer, verifier = verifying_framer()
    forged = fc(OTHER, ts=signing_timestamp(NOW + 10**6))
    assert framer.feed(att(forged, 1)) == []
    assert len(framer.feed(att(fc(KEY), 2))) == 1 and verifier.replayed == 0


def test_key_file_modes_sizes_and_text_form(tmp_path: Path) -> None:
    path = tmp_path / "key"
    path.write_bytes(KEY)
    path.chmod(0o644)
    with pytest.raises(SigningError, match=r"mode 0644 .*0600"):
        load_key(path)
    path.chmod(0o640)
    with pytest.raises(SigningError, match="0640"):
        load_key(path)
    path.chmod(0o600)
    assert load_key(path) == KEY
    path.write_text(KEY.hex() + "\n")
    assert load_key(path) == KEY
    path.write_bytes(KEY[:31])
    with pytest.raises(SigningError, match="31 bytes"):
        load_key(path)
    path.write_bytes(bytes(KEY_LEN))
    with pytest.raises(SigningError, match="all zero"):
        load_key(path)
    with pytest.raises(SigningError, match="no such file"):
        load_key(tmp_path / "absent")


def test_generate_key_is_private_atomic_and_matches_its_passphrase(tmp_path: Path) -> None:
    path = tmp_path / "signing.key"
    passphrase = generate_key(path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600 and path.stat().st_size == 32
    assert load_key(path) == passphrase_to_key(passphrase) and len(passphrase) == 64
    assert [p.name for p in tmp_path.iterdir()] == ["signing.key"]  # no temporary file left behind
    with pytest.raises(SigningError, match="already exists"):
        generate_key(path)
    assert generate_key(path, overwrite=True) != passphrase


def test_timestamp_persists_forward_across_a_simulated_restart(tmp_path: Path) -> None:
    path = tmp_path / "ts"
    store = TimestampStore(path, write_interval_s=10.0, margin_s=60.0)
    t0 = store.start(NOW, mono_s=0.0)
    assert t0 == signing_timestamp(NOW) and stat.S_IMODE(path.stat().st_mode) == 0o600
    assert not store.update(t0 + 500, mono_s=5.0)  # not due yet
    assert store.update(t0 + 1000, mono_s=10.0) and int(path.read_text()) == t0 + 1000
    # a jump of more than half the margin is written at once
    assert store.update(t0 + 40 * 100_000, mono_s=11.0)
    used = t0 + 40 * 100_000 + 2000  # what the codec reached before the crash, never written
    # restart with the clock set back a day (no RTC): the timestamp still moves forward, past anything used
    again = TimestampStore(path, margin_s=60.0).start(NOW - 86_400)
    assert again == t0 + 40 * 100_000 + 60 * 100_000 and again > used
    # restart with a correct clock later on: the clock wins
    assert TimestampStore(path).start(NOW + 3600) == signing_timestamp(NOW + 3600)
    path.write_text("garbage")
    os.chmod(path, 0o600)
    with pytest.raises(SigningError, match="not a decimal integer"):
        TimestampStore(path).start(NOW)


def test_signing_bundle_signs_verifies_and_persists(tmp_path: Path) -> None:
    key_path = tmp_path / "k"
    generate_key(key_path)
    cfg = SigningConfig(key_path=key_path, link_id=2)
    assert cfg.allow_unsigned_ids == RADIO and cfg.timestamp_file == tmp_path / "k.timestamp"
    signing = Signing.open(cfg, unix_s=NOW)
    send, recv = new_codec(1, 191), new_codec(1, 191)
    signing.attach(send)
    signing.attach(recv)
    framer = Framer(recv)
    out = framer.feed(b"".join(att(send, i) for i in range(5)))
    assert [m.time_boot_ms for m in out] == list(range(5)) and all(m.get_signed() for m in out)
    sent_ts = int(send.signing.timestamp)
    assert sent_ts == signing_timestamp(NOW) + 5  # one tick per frame sent
    signing.tick(NOW + 20, mono_s=20.0)  # the clock moves on: every codec follows, and it is written
    assert int(send.signing.timestamp) == signing_timestamp(NOW + 20) == int(cfg.timestamp_file.read_text())
    signing.close()
    assert Signing.open(cfg, unix_s=NOW).timestamp > signing_timestamp(NOW + 20)


def test_signing_config_checks_its_values(tmp_path: Path) -> None:
    with pytest.raises(SigningError, match="link_id 300"):
        SigningConfig(key_path=tmp_path / "k", link_id=300)
    with pytest.raises(SigningError, match="NOT_A_MESSAGE"):
        SigningConfig(key_path=tmp_path / "k", allow_unsigned=frozenset({"NOT_A_MESSAGE"}))


def test_companion_keygen_writes_0600_and_prints_the_passphrase(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from companion.cli import main

    out = tmp_path / "signing.key"
    assert main(["keygen", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    passphrase = printed.split("signing setup ")[1].split()[0]
    assert load_key(out) == passphrase_to_key(passphrase) and stat.S_IMODE(out.stat().st_mode) == 0o600
    assert main(["keygen", "--out", str(out)]) == 2  # one line, no traceback, the key kept
    assert "already exists" in capsys.readouterr().err and load_key(out) == passphrase_to_key(passphrase)
