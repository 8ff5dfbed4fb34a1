"""Find MAVLink frames in a byte stream with bounded work per byte, whatever the bytes are.

Every position holding a magic byte is a candidate. Cheap rejections come first, in this order: the incompat flags
(only the signing flag is known), a message id the dialect knows, a payload length that id allows (MAVLink 2: 1 up
to the full length, trailing zeros being truncated; MAVLink 1: exactly a base or full length). Only a candidate that
passes them and is complete gets its CRC computed (CRC-16/MCRF4XX with the id's CRC_EXTRA, in C via ``fastcrc``,
which pymavlink itself uses). A rejected candidate costs one byte: the scan moves one byte past the false magic,
as the C library does, so a single corrupt byte costs one frame. A frame whose CRC is good is consumed whole even
when it is then refused for its signature: it is a real frame, not a false start.

No valid frame waits behind a false start: when the candidate at the head of the buffer is incomplete, the bytes
after it are searched for a complete frame with a good CRC; if one is there, the head was a false start. Each
candidate is CRC-checked at most twice (once in this look-ahead, once as the head), and the look-ahead remembers
what it has examined across feeds, so the total work stays linear in the bytes received (``crc_bytes`` and
``candidates`` count it).
The price: a real frame still arriving that carries a whole valid frame inside its payload (a tunnelled
MAVLink frame) is taken for a false start when that inner frame is complete first.

Accounting: every byte fed ends up in exactly one of ``frame_bytes`` (returned frames), ``skipped_bytes`` (noise,
false starts, refused frames, buffer overflow) and ``buffered``.
"""

from __future__ import annotations

import re
from typing import Any

from companion.mavlink.dialect import mavlink

MAGIC_V1 = 0xFE
MAGIC_V2 = 0xFD
MAX_BUFFER = 1 << 16
HEADER_V1 = 6
HEADER_V2 = 10
SIGNATURE_LEN = 13
MAX_FRAME = HEADER_V2 + 255 + 2 + SIGNATURE_LEN
IFLAG_SIGNED = 0x01

_MAGIC = re.compile(b"[\xfd\xfe]")
_FIELD_SIZE = {"char": 1, "uint8_t": 1, "int8_t": 1, "uint16_t": 2, "int16_t": 2, "uint32_t": 4, "int32_t": 4,
               "float": 4, "uint64_t": 8, "int64_t": 8, "double": 8}


def _crc_slow(data: bytes | bytearray | memoryview, crc: int = 0xFFFF) -> int:
    for b in data:
        tmp = b ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = (crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)
    return crc


_mcrf4xx: Any
try:
    from fastcrc.crc16 import mcrf4xx as _fast_crc  # C; pymavlink depends on it and uses it the same way

    _mcrf4xx = _fast_crc
except ImportError:  # pragma: no cover
    _mcrf4xx = _crc_slow


def crc16(data: bytes | bytearray | memoryview, crc: int = 0xFFFF) -> int:
    """CRC-16/MCRF4XX (MAVLink's X.25 checksum) of data, continuing from crc."""
    return int(_mcrf4xx(data, crc))


def _crc_step(crc: int, b: int) -> int:
    tmp = b ^ (crc & 0xFF)
    tmp = (tmp ^ (tmp << 4)) & 0xFF
    return (crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)


def _base_lengths(msgtype: Any) -> set[int]:
    """Payload lengths a MAVLink 1 sender sends: the message without its extension fields (the C library), or with
    those of them its own, maybe older, definition has (pymavlink packs every field it knows: 2.4.50's
    MISSION_CURRENT is 6 bytes, ours 18, companion/mavlink/dialect.py), i.e. every field boundary from the base on.

    pymavlink does not say which fields are extensions; CRC_EXTRA covers exactly the base fields, so the base is
    the prefix of the wire-ordered fields whose CRC_EXTRA matches.
    """
    names = list(msgtype.ordered_fieldnames)
    index = {n: i for i, n in enumerate(msgtype.fieldnames)}
    types = [str(msgtype.fieldtypes[index[n]]).replace("_mavlink_version", "") for n in names]
    counts = list(msgtype.array_lengths)
    found: set[int] = set()
    size = 0
    crc = crc16((msgtype.msgname + " ").encode())
    for typ, name, count in zip(types, names, counts, strict=True):
        crc = crc16(f"{typ} {name} ".encode(), crc)
        if count:
            crc = _crc_step(crc, count)
        size += _FIELD_SIZE.get(typ, 0) * max(count, 1)
        if found or (crc & 0xFF) ^ (crc >> 8) == msgtype.crc_extra:
            found.add(size)  # the base, then each extension field's end
    return found


def _tables() -> tuple[dict[int, tuple[int, int]], dict[int, tuple[int, frozenset[int]]]]:
    v2: dict[int, tuple[int, int]] = {}
    v1: dict[int, tuple[int, frozenset[int]]] = {}
    for msg_id, msgtype in mavlink.mavlink_map.items():
        full = int(msgtype.unpacker.size)
        v2[msg_id] = (int(msgtype.crc_extra), full)
        if msg_id < 256:
            v1[msg_id] = (int(msgtype.crc_extra), frozenset(_base_lengths(msgtype) | {full}))
    return v2, v1


_V2_TABLE, _V1_TABLE = _tables()


def _fast_specs() -> dict[int, tuple[Any, Any, int, tuple[int, ...] | None]]:
    """Per message id without arrays or strings: (class, payload unpacker, its size, wire-to-field order or None
    when the wire order is the fields' order)."""
    specs: dict[int, tuple[Any, Any, int, tuple[int, ...] | None]] = {}
    for msg_id, msgtype in mavlink.mavlink_map.items():
        if sum(msgtype.lengths) == len(msgtype.lengths) and "char" not in msgtype.fieldtypes:
            order = tuple(msgtype.orders)
            specs[msg_id] = (msgtype, msgtype.unpacker, int(msgtype.unpacker.size),
                             None if order == tuple(range(len(order))) else order)
    return specs


_FAST = _fast_specs()


def fast_decode(frame: bytearray) -> Any:
    """pymavlink's ``MAVLink.decode`` for an unsigned MAVLink 2 frame of a message without arrays or strings,
    whose length and CRC the framer has checked, in a third of its time: the same message object (fields, header,
    ``_msgbuf``, ``_payload``, ``_crc``, ``_signed``); tests/unit/test_framing_fast.py proves it equal over recorded
    flights. None for any other frame (the caller decodes it with pymavlink)."""
    spec = _FAST.get(frame[7] | (frame[8] << 8) | (frame[9] << 16))
    if spec is None or frame[0] != MAGIC_V2 or frame[2]:
        return None
    cls, unpacker, size, order = spec
    plen = frame[1]
    if plen < size:  # MAVLink 2 truncates trailing zeros
        t = unpacker.unpack(bytes(frame[HEADER_V2 : HEADER_V2 + plen]) + bytes(size - plen))
    else:
        t = unpacker.unpack_from(frame, HEADER_V2)  # the first size bytes of the payload
    m = cls(*t) if order is None else cls(*[t[i] for i in order])
    m._msgbuf = frame
    m._payload = frame[6:-2]  # sic: pymavlink's offset, for MAVLink 2 too
    m._crc = frame[-2] | (frame[-1] << 8)
    # the header the constructor made (msgId set, incompat_flags 0, the rest 0), filled in: as
    # MAVLink_header(cls.id, 0, frame[3], plen, frame[4], frame[5], frame[6]), without making a second one
    h = m._header
    h.mlen, h.seq, h.srcSystem, h.srcComponent, h.compat_flags = plen, frame[4], frame[5], frame[6], frame[3]
    return m


def frame_length(buf: bytes | bytearray, i: int) -> int | None:
    """Length of the MAVLink frame starting at buf[i]; None if too little is there yet or no magic at i."""
    if i + 3 > len(buf):
        return None
    if buf[i] == MAGIC_V2:
        return 12 + buf[i + 1] + (SIGNATURE_LEN if buf[i + 2] & IFLAG_SIGNED else 0)
    if buf[i] == MAGIC_V1:
        return 8 + buf[i + 1]
    return None


# results of probing a candidate
_OK = 0
_NEED = 1  # incomplete; the length is returned when the header is in, else 0
_BAD = 2  # flags, length or CRC: a false start
_UNKNOWN = 3  # a message id the dialect lacks: it cannot be CRC-checked


class Framer:
    """Turn received bytes into pymavlink messages; see the module docstring for the rules and the counters.

    Signing: configure the codec with :func:`companion.mavlink.signing.configure_codec`; its decode then refuses
    unsigned frames (unless allowed) and frames with a bad signature or a replayed timestamp, which this framer
    counts as ``unsigned`` and ``bad_signatures`` and drops whole.
    """

    def __init__(self, codec: Any) -> None:
        self._codec = codec
        self._buf = bytearray()
        self.bytes_fed = 0
        self.frames = 0
        self.frame_bytes = 0
        self.skipped_bytes = 0
        self.overflow_bytes = 0
        self.bad_frames = 0
        self.unknown_ids = 0
        self.bad_signatures = 0
        self.unsigned = 0
        self.undecodable = 0
        self.crc_bytes = 0
        self.candidates = 0
        # look-ahead past an incomplete frame: positions below _ahead_scanned have been examined; the incomplete
        # candidates among them (position, frame length) are pending, in order
        self._ahead_scanned = 0
        self._ahead_pending: list[tuple[int, int]] = []

    @property
    def buffered(self) -> int:
        return len(self._buf)

    def counters(self) -> dict[str, int]:
        return {name: int(getattr(self, name)) for name in (
            "bytes_fed", "frames", "frame_bytes", "skipped_bytes", "overflow_bytes", "bad_frames", "unknown_ids",
            "bad_signatures", "unsigned", "undecodable", "crc_bytes", "candidates", "buffered")}

    # -- one candidate --------------------------------------------------------------------------------------------
    def _probe(self, buf: bytearray, p: int, n: int) -> tuple[int, int]:
        """(result, frame length) for the candidate at buf[p] (a magic byte)."""
        self.candidates += 1
        if buf[p] == MAGIC_V2:
            if p + HEADER_V2 > n:
                return _NEED, 0
            plen = buf[p + 1]
            flags = buf[p + 2]
            if flags & ~IFLAG_SIGNED:
                return _BAD, 0
            info = _V2_TABLE.get(buf[p + 7] | (buf[p + 8] << 8) | (buf[p + 9] << 16))
            if info is None:
                return _UNKNOWN, 0
            extra, max_len = info
            if plen == 0 or plen > max_len:
                return _BAD, 0
            end = p + HEADER_V2 + plen
            length = HEADER_V2 + plen + 2 + (SIGNATURE_LEN if flags else 0)
        else:
            if p + HEADER_V1 > n:
                return _NEED, 0
            plen = buf[p + 1]
            info1 = _V1_TABLE.get(buf[p + 5])
            if info1 is None:
                return _UNKNOWN, 0
            extra, lengths = info1
            if plen not in lengths:
                return _BAD, 0
            end = p + HEADER_V1 + plen
            length = HEADER_V1 + plen + 2
        if p + length > n:
            return _NEED, length
        self.crc_bytes += end - p
        crc = _mcrf4xx(buf[p + 1 : end], 0xFFFF)
        tmp = extra ^ (crc & 0xFF)  # one more byte, CRC_EXTRA, inline
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = (crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)
        if crc != buf[end] | (buf[end + 1] << 8):
            return _BAD, 0
        return _OK, length

    def _look_ahead(self, buf: bytearray, head: int, n: int) -> int | None:
        """Start of the first complete frame with a good CRC after the incomplete one at head, or None.

        What it learns stays valid while the bytes stay (positions shift at compaction): candidates already found
        false are not looked at again, incomplete ones are looked at once more when their last byte is in.
        """
        pending = self._ahead_pending
        if head >= self._ahead_scanned:
            pending.clear()
            self._ahead_scanned = head + 1
        else:
            while pending and pending[0][0] <= head:
                pending.pop(0)
        keep: list[tuple[int, int]] = []
        found: int | None = None
        for p, length in pending:
            if found is None and p + length <= n:
                if self._probe(buf, p, n)[0] == _OK:
                    found = p
                    keep.append((p, length))
                continue
            keep.append((p, length))
        self._ahead_pending = keep
        if found is not None:
            return found
        p = self._ahead_scanned
        while True:
            m = _MAGIC.search(buf, p, n)
            if m is None:
                self._ahead_scanned = n
                return None
            p = m.start()
            result, length = self._probe(buf, p, n)
            if result == _NEED:
                if length == 0:  # header not in yet: look at it again next time
                    self._ahead_scanned = p
                    return None
                self._ahead_pending.append((p, length))
            self._ahead_scanned = p + 1
            if result == _OK:
                return p
            p += 1

    def _shift_ahead(self, by: int) -> None:
        self._ahead_pending = [(p - by, length) for p, length in self._ahead_pending if p >= by]
        self._ahead_scanned = max(self._ahead_scanned - by, 0)

    # -- the stream -----------------------------------------------------------------------------------------------
    def feed(self, data: bytes | bytearray) -> list[Any]:
        """Every complete frame in the bytes so far, in order; the tail of an incomplete frame stays buffered."""
        buf = self._buf
        buf += data
        self.bytes_fed += len(data)
        out: list[Any] = []
        codec = self._codec
        signing = codec.signing
        i = 0
        n = len(buf)
        while i < n:
            if buf[i] != MAGIC_V2 and buf[i] != MAGIC_V1:
                m = _MAGIC.search(buf, i, n)
                j = n if m is None else m.start()
                self.skipped_bytes += j - i
                i = j
                continue
            result, length = self._probe(buf, i, n)
            if result == _NEED:
                k = self._look_ahead(buf, i, n)
                if k is None:
                    break  # wait for the rest of the frame
                self.bad_frames += 1
                self.skipped_bytes += k - i
                i = k
                continue
            if result != _OK:
                if result == _UNKNOWN:
                    self.unknown_ids += 1
                else:
                    self.bad_frames += 1
                self.skipped_bytes += 1
                i += 1
                continue
            frame = buf[i : i + length]
            rejected = signing.reject_count
            try:
                msg = fast_decode(frame) if signing.secret_key is None else None
                if msg is None:
                    msg = codec.decode(frame)
            except (mavlink.MAVError, ValueError, IndexError, KeyError, TypeError):
                if signing.reject_count != rejected:
                    if frame[0] == MAGIC_V2 and frame[2] & IFLAG_SIGNED:
                        self.bad_signatures += 1
                    else:
                        self.unsigned += 1
                else:
                    self.undecodable += 1
                self.skipped_bytes += length
                i += length
                continue
            out.append(msg)
            self.frames += 1
            self.frame_bytes += length
            i += length
        if i:
            del buf[:i]  # once per feed
            if self._ahead_scanned:
                self._shift_ahead(i)
        if len(buf) > MAX_BUFFER:
            self.skipped_bytes += len(buf)
            self.overflow_bytes += len(buf)
            buf.clear()
            self._ahead_pending, self._ahead_scanned = [], 0
        return out
