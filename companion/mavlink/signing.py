"""MAVLink 2 signing: the key file, a timestamp that only moves forward across restarts, and pymavlink codecs set up
to sign what they send and verify what they receive.

The key file holds the 32-byte secret, raw, or as 64 hexadecimal digits on one line; it must not be readable by
group or others (mode 0600 or stricter). ``generate_key`` makes one from a random passphrase the way MAVProxy's
``signing setup PASSPHRASE`` does (key = SHA-256 of the passphrase), so the same key can be loaded into the
flight controller; see docs/signing.md.

Incoming frames are verified as the MAVLink C library does it, which differs from pymavlink's own
``check_signature`` in one respect that matters on a hostile link: the signature is checked *before* the frame's
timestamp is believed. pymavlink records the timestamp of a stream first, so one forged frame with a far-future
timestamp would make every genuine frame of that stream look replayed. Replays (a timestamp not newer than the
newest seen from the same link id, system and component) and new streams more than one minute behind our clock are
refused, as the MAVLink signing specification says.

Timestamps are in 10 us units since 2015-01-01 00:00 UTC.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import hmac
import os
import secrets
import stat
import struct
import tempfile
from pathlib import Path
from typing import Any

from companion.errors import ConfigError
from companion.mavlink.dialect import mavlink

KEY_LEN = 32
EPOCH_2015_UNIX_S = 1_420_070_400
TICKS_PER_S = 100_000
NEW_STREAM_MAX_BEHIND = 6_000_000  # one minute, as the specification and both libraries allow
DEFAULT_ALLOW_UNSIGNED = frozenset({"RADIO_STATUS"})


class SigningError(ConfigError):
    """A key file or timestamp file is missing, unsafe or malformed; the message names the file."""


def signing_timestamp(unix_s: float) -> int:
    """The signing timestamp of a UNIX time."""
    return max(int((unix_s - EPOCH_2015_UNIX_S) * TICKS_PER_S), 0)


def passphrase_to_key(passphrase: str) -> bytes:
    """The key MAVProxy's ``signing setup PASSPHRASE`` derives: SHA-256 of the ASCII passphrase."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def _message_id(name: str) -> int:
    msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name.upper()}", None)
    if not isinstance(msg_id, int):
        raise SigningError(f"signing: allow_unsigned: {name!r} is not a MAVLink message name")
    return msg_id


@dataclasses.dataclass(frozen=True)
class SigningConfig:
    """What the daemon needs to sign and verify. ``require``: drop unsigned frames except ``allow_unsigned``."""

    key_path: Path
    link_id: int = 0
    require: bool = True
    allow_unsigned: frozenset[str] = DEFAULT_ALLOW_UNSIGNED
    timestamp_path: Path | None = None  # in the state directory; None: the key file's name + ".timestamp"
    timestamp_write_interval_s: float = 10.0
    timestamp_margin_s: float = 60.0

    def __post_init__(self) -> None:
        if not 0 <= self.link_id <= 255:
            raise SigningError(f"signing: link_id {self.link_id} is out of range 0..255")
        if not self.timestamp_write_interval_s > 0 or not self.timestamp_margin_s > 0:
            raise SigningError("signing: timestamp write interval and margin must be positive")
        for name in self.allow_unsigned:
            _message_id(name)

    @property
    def allow_unsigned_ids(self) -> frozenset[int]:
        return frozenset(_message_id(n) for n in self.allow_unsigned)

    @property
    def timestamp_file(self) -> Path:
        return self.timestamp_path or self.key_path.with_name(self.key_path.name + ".timestamp")


# -- files --------------------------------------------------------------------------------------------------------
def _check_private(path: Path, what: str) -> os.stat_result:
    try:
        st = path.stat()
    except FileNotFoundError:
        raise SigningError(f"{what} {path}: no such file") from None
    except OSError as exc:
        raise SigningError(f"{what} {path}: cannot read: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise SigningError(f"{what} {path}: not a regular file")
    mode = stat.S_IMODE(st.st_mode)
    if mode & 0o077:
        raise SigningError(f"{what} {path}: mode {mode:04o} lets group or others read it; "
                           f"it must be 0600 or stricter (chmod 600 {path})")
    return st


def load_key(path: Path | str) -> bytes:
    """The 32-byte secret in a key file (raw, or 64 hex digits); refuses a file group or others can read."""
    path = Path(path)
    st = _check_private(path, "signing key")
    if st.st_size > 1024:
        raise SigningError(f"signing key {path}: {st.st_size} bytes; expected 32 raw bytes or 64 hex digits")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SigningError(f"signing key {path}: cannot read: {exc.strerror}") from None
    if len(data) == KEY_LEN:
        key = data
    else:
        text = data.strip()
        try:
            key = bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            key = b""
        if len(key) != KEY_LEN:
            raise SigningError(f"signing key {path}: {len(data)} bytes; expected 32 raw bytes or 64 hex digits")
    if key == bytes(KEY_LEN):
        raise SigningError(f"signing key {path}: all zero (that key means 'signing off' to a flight controller)")
    return key


def _write_private(path: Path, data: bytes) -> None:
    """Write data to path with mode 0600, atomically (a temporary file in the same directory, then rename)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        os.fchmod(fd, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def generate_key(path: Path | str, *, overwrite: bool = False) -> str:
    """Write a new key (32 bytes, mode 0600, atomically) and return the passphrase it was derived from.

    The passphrase (64 hex digits from the system's random source) is what MAVProxy's ``signing setup`` takes to
    load the same key into a flight controller; it is not stored. An existing key file is kept unless overwrite.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise SigningError(f"signing key {path}: already exists; refusing to replace a key a flight controller "
                           "may hold (remove it first)")
    if not path.parent.is_dir():
        raise SigningError(f"signing key {path}: directory {path.parent} does not exist")
    passphrase = secrets.token_hex(32)
    try:
        _write_private(path, passphrase_to_key(passphrase))
    except OSError as exc:
        raise SigningError(f"signing key {path}: cannot write: {exc.strerror}") from None
    return passphrase


class TimestampStore:
    """The signing timestamp, persisted so that it only moves forward across restarts (and clock resets).

    ``start`` reads the file and returns max(persisted + margin, now); the margin covers whatever the timestamp
    gained after the last write before a crash. ``update`` writes at most every ``write_interval_s``, and also
    whenever the timestamp has moved more than half the margin past what was written (a burst of frames, or a
    peer's newer timestamp adopted), so the margin always holds. ``close`` writes.
    """

    def __init__(self, path: Path | str, *, write_interval_s: float = 10.0, margin_s: float = 60.0) -> None:
        self.path = Path(path)
        self._interval_s = write_interval_s
        self._margin = int(margin_s * TICKS_PER_S)
        self._written = 0
        self._written_at_s: float | None = None
        self.writes = 0

    def read(self) -> int:
        """The persisted timestamp, 0 if there is no file."""
        if not self.path.exists():
            return 0
        _check_private(self.path, "signing timestamp")
        try:
            text = self.path.read_text(encoding="ascii").strip()
            value = int(text)
        except (OSError, UnicodeDecodeError, ValueError):
            raise SigningError(f"signing timestamp {self.path}: not a decimal integer; remove it only if the "
                               "system clock is right (the timestamp then restarts from the clock)") from None
        if not 0 <= value < 1 << 48:
            raise SigningError(f"signing timestamp {self.path}: {value} is out of the 48-bit range")
        return value

    def start(self, unix_s: float, mono_s: float = 0.0) -> int:
        persisted = self.read()
        value = max(persisted + self._margin if persisted else 0, signing_timestamp(unix_s))
        self._write(value, mono_s)
        return value

    def update(self, timestamp: int, mono_s: float) -> bool:
        """Persist the timestamp if due; True if written."""
        due = self._written_at_s is None or mono_s - self._written_at_s >= self._interval_s
        if timestamp > self._written and (due or timestamp - self._written > self._margin // 2):
            self._write(timestamp, mono_s)
            return True
        return False

    def close(self, timestamp: int, mono_s: float = 0.0) -> None:
        if timestamp > self._written:
            self._write(timestamp, mono_s)

    def _write(self, value: int, mono_s: float) -> None:
        try:
            _write_private(self.path, f"{value}\n".encode("ascii"))
        except OSError as exc:
            raise SigningError(f"signing timestamp {self.path}: cannot write: {exc.strerror}") from None
        self._written = value
        self._written_at_s = mono_s
        self.writes += 1


# -- codecs -------------------------------------------------------------------------------------------------------
class SignatureVerifier:
    """Incoming-frame checks for one pymavlink codec, installed by :func:`configure_codec`."""

    def __init__(self, codec: Any, key: bytes, *, require: bool, allow_unsigned_ids: frozenset[int]) -> None:
        self._codec = codec
        self._key = key
        self.require = require
        self.allow_unsigned_ids = allow_unsigned_ids
        self.stream_timestamps: dict[tuple[int, int, int], int] = {}
        self.good = 0
        self.bad = 0
        self.replayed = 0
        self.stale_new_streams = 0
        self._just_failed = False

    def check_signature(self, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        """pymavlink's hook: True if the frame's signature is ours and its timestamp is new."""
        expected = hashlib.sha256(self._key + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(msgbuf[-6:])):
            self.bad += 1
            self._just_failed = True
            return False
        link_id = msgbuf[-13]
        low, high = struct.unpack_from("<IH", msgbuf, len(msgbuf) - 12)
        timestamp = low | (high << 32)
        stream = (link_id, src_system, src_component)
        last = self.stream_timestamps.get(stream)
        signing = self._codec.signing
        if last is not None and timestamp <= last:
            self.replayed += 1
            self._just_failed = True
            return False
        if last is None and timestamp + NEW_STREAM_MAX_BEHIND < signing.timestamp:
            self.stale_new_streams += 1
            self._just_failed = True
            return False
        self.stream_timestamps[stream] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        self.good += 1
        return True

    def allow_unsigned(self, _mav: Any, msg_id: int) -> bool:
        """pymavlink's allow_unsigned_callback, called for unsigned frames and for frames that failed the check.

        A frame that failed its check is never accepted (pymavlink would accept an allowed id with a bad
        signature); an unsigned one is when signing is not required or its id is allowed.
        """
        failed, self._just_failed = self._just_failed, False
        if failed:
            return False
        return not self.require or msg_id in self.allow_unsigned_ids


def configure_codec(codec: Any, key: bytes, *, link_id: int, timestamp: int, require: bool = True,
                    allow_unsigned_ids: frozenset[int] = frozenset()) -> SignatureVerifier:
    """Make a pymavlink codec sign what it packs (MAVLink 2) and verify what it decodes; returns the verifier."""
    if len(key) != KEY_LEN:
        raise SigningError(f"signing: the key is {len(key)} bytes, not {KEY_LEN}")
    verifier = SignatureVerifier(codec, key, require=require, allow_unsigned_ids=allow_unsigned_ids)
    signing = codec.signing
    signing.secret_key = key
    signing.link_id = link_id
    signing.timestamp = max(int(signing.timestamp), timestamp)
    signing.sign_outgoing = True
    signing.allow_unsigned_callback = verifier.allow_unsigned
    codec.check_signature = verifier.check_signature  # the C library's order: signature first, then timestamp
    return verifier


class Signing:
    """Key, timestamp and codecs together; what the link wires in (see docs/signing.md).

        signing = Signing.open(config, unix_s=time.time(), mono_s=time.monotonic())
        signing.attach(send_codec); signing.attach(framer_codec)
        ... every loop: signing.tick(time.time(), time.monotonic())
        ... at stop:    signing.close(time.monotonic())
    """

    def __init__(self, config: SigningConfig, key: bytes, store: TimestampStore, timestamp: int) -> None:
        self.config = config
        self._key = key
        self.store = store
        self._timestamp = timestamp
        self.verifiers: list[SignatureVerifier] = []
        self._codecs: list[Any] = []

    @classmethod
    def open(cls, config: SigningConfig, *, unix_s: float, mono_s: float = 0.0) -> Signing:
        key = load_key(config.key_path)
        store = TimestampStore(config.timestamp_file, write_interval_s=config.timestamp_write_interval_s,
                               margin_s=config.timestamp_margin_s)
        return cls(config, key, store, store.start(unix_s, mono_s))

    def attach(self, codec: Any) -> SignatureVerifier:
        verifier = configure_codec(codec, self._key, link_id=self.config.link_id, timestamp=self.timestamp,
                                   require=self.config.require, allow_unsigned_ids=self.config.allow_unsigned_ids)
        self._codecs.append(codec)
        self.verifiers.append(verifier)
        return verifier

    @property
    def timestamp(self) -> int:
        return max([self._timestamp, *(int(c.signing.timestamp) for c in self._codecs)])

    def tick(self, unix_s: float, mono_s: float) -> None:
        """Keep every codec's timestamp at least the clock and the newest of them; persist when due."""
        now = max(self.timestamp, signing_timestamp(unix_s))
        self._timestamp = now
        for codec in self._codecs:
            codec.signing.timestamp = now
        self.store.update(now, mono_s)

    def close(self, mono_s: float = 0.0) -> None:
        self.store.close(self.timestamp, mono_s)
