"""The raw MAVLink channels' block encoding (layouts 2 and 3, ``message_encoding = "companion.mavlink-block"``).

A block holds the reads (``/mavlink/in``) or sends (``/mavlink/out``) of up to 1 s of local time, each with its
own local time, byte for byte. All little-endian::

    u64 base_ns, u8 mode, u32 n                  the first entry's local time (ns); how the bytes are stored; entries
    mode 0 and 1: n x (u32 dt_ns, u32 length)    per entry (a read or a send): its time after base_ns, its length
    mode 0: the entries' bytes, concatenated
    mode 1: u32 p, u8 g, g x (u32 len, u32 count), p x u8 group, then the groups' columns
    mode 2: u32 q, u32 z, z bytes (zstd) of the packed part (q bytes), then the noisy columns; the packed part:
            the n entries, u32 p, u8 g, g x (u32 len, u32 count, u8 flags, u8 crc_extra), per group a bitmap of
            its noisy columns (one bit a stored column), p x u8 group, then the quiet columns

In modes 1 and 2 the entries' bytes are cut into pieces (the MAVLink frames; what is not a frame is a piece of its
own) and the pieces grouped by length and message id (a group: the same message's frames). Each group is stored as
a matrix of ``count`` rows of ``len`` bytes, column by column, each column as byte differences down the rows (the
first row as is, the rest modulo 256): the same field of successive frames (sequence numbers, times, a float's
sign and exponent) then sits side by side, and zstd finds the runs. The piece list gives the order back, so
decoding (:func:`decode_block`) gives exactly the bytes encoded, whatever they are.

Mode 2 (layout 3's) does two things more:

- It leaves out the two CRC bytes of a group whose frames are all MAVLink frames of one message id the dialect
  knows, of one payload length and signing flag, each with a good CRC (the group's flags 1): the decoder computes
  them again (CRC-16/MCRF4XX with the id's CRC_EXTRA, which the group stores: reading needs no dialect), so the
  bytes given back are the same. A group with one bad
  or unknown frame keeps its CRCs. The CRCs of a group are computed at once: the CRC is affine in the bytes over
  GF(2), the CRC of zeros XOR one table entry per byte position (:func:`_group_crcs`).
- It keeps the noisy columns apart (as many distinct byte differences as random bytes would have: a float's low
  mantissa bytes, say) and compresses the rest with zstd in the block. zstd codes a chunk's literals with one
  Huffman table; random bytes in it spread that table thin for everything else in the chunk, the JSON records
  included. Apart, the quiet part compresses better, and the chunk's zstd passes the noisy bytes at their size.
"""

from __future__ import annotations

import struct
import threading

import numpy as np
import zstandard

from companion.errors import CompanionError
from companion.mavlink.dialect import mavlink
from companion.mavlink.framing import frame_length

_HEAD = struct.Struct("<QBI")
_ENTRY = struct.Struct("<II")
_GROUP = struct.Struct("<II")
_GROUP_FLAGS = struct.Struct("<IIBB")  # length, count, flags, the CRC_EXTRA its CRCs were computed with
_PIECES = struct.Struct("<IB")
_SPLIT = struct.Struct("<II")
PLAIN, GROUPED, SPLIT = 0, 1, 2
NO_CRC = 1  # a mode-2 group's flag: its CRCs are left out
MAX_GROUPS = 255
ZSTD_LEVEL = 3  # the quiet part of a mode-2 block
CRC_MIN_ROWS = 8  # smaller groups keep their CRCs (a few bytes a second; the CPU is per group)
RAW_PACKED_SOURCE = 64 * 1024  # the compressor's parameters are fixed for this size (a block holds about 64 KiB)
MAX_PACKED = 1 << 26  # a mode-2 block's packed part is never near this (blocks hold about 64 KiB)


def _crc_byte(crc: int, b: int) -> int:
    tmp = b ^ (crc & 0xFF)
    tmp ^= (tmp << 4) & 0xFF
    return (crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)


_TAB = np.array([_crc_byte(0, b) for b in range(256)], np.uint16)  # one step from 0: linear in the byte
_POS: dict[int, np.ndarray] = {}  # m -> (m, 256) tables: what byte value b at position j adds to the CRC
_CONST: dict[tuple[int, int], int] = {}  # (m, CRC_EXTRA) -> the CRC of m zero bytes
_OFFSETS = np.arange(300, dtype=np.int32) * 256  # row j of a (m, 256) table, flattened


def _zero_step(s: np.ndarray) -> np.ndarray:
    out: np.ndarray = (s >> 8) ^ _TAB[s & 0xFF]
    return out


def _group_crcs(rows: np.ndarray, crc_pos: int, extra: int) -> np.ndarray:
    """The MAVLink CRC of each row (a frame) of ``rows`` (count x length, uint8): of bytes 1 .. crc_pos - 1, then
    CRC_EXTRA. A byte step is ``s -> Z(s) ^ TAB[b]`` with Z linear, so the CRC is the CRC of zeros XOR, for each
    position j, ``Z^(m - j)(TAB[b_j])``."""
    m = crc_pos - 1
    tables = _POS.get(m)
    if tables is None:
        tables = np.empty((m, 256), np.uint16)
        t = _zero_step(_TAB)
        for j in range(m - 1, -1, -1):
            tables[j] = t
            t = _zero_step(t)
        _POS[m] = tables
    const = _CONST.get((m, extra))
    if const is None:
        c = 0xFFFF
        for _ in range(m):
            c = _crc_byte(c, 0)
        const = _CONST[(m, extra)] = _crc_byte(c, extra)
    gathered = tables.ravel().take(rows[:, 1:crc_pos] + _OFFSETS[:m])  # tables[j, row[1 + j]]
    out: np.ndarray = np.bitwise_xor.reduce(gathered, axis=1) ^ np.uint16(const)
    return out


def _crc_pos(m: np.ndarray) -> int | None:
    """Where the CRC is in every row of a group of frames (count x length), or None when the rows are not MAVLink
    frames of one payload length and signing flag (the message id is the group's)."""
    length = m.shape[1]
    if length < 8:
        return None
    magic, plen = int(m[0, 0]), int(m[0, 1])
    if not (m[:, 1] == plen).all():
        return None
    if magic == 0xFD and length >= 12:
        if not (m[:, 2] == m[0, 2]).all():
            return None
        pos = 10 + plen
    elif magic == 0xFE:
        pos = 6 + plen
    else:
        return None
    return pos if pos + 2 <= length else None


def _crc_extra(m: np.ndarray) -> int | None:
    """The CRC_EXTRA of a group's message id, from the dialect (None: an id it does not know)."""
    msg_id = int(m[0, 7]) | int(m[0, 8]) << 8 | int(m[0, 9]) << 16 if m[0, 0] == 0xFD else int(m[0, 5])
    cls = mavlink.mavlink_map.get(msg_id)
    return None if cls is None else int(cls.crc_extra)


class RawBlockError(CompanionError, ValueError):
    """Bytes that are no raw block (a damaged message, or one of another writer)."""


def _pieces(data: bytes) -> list[bytes]:
    out, i, n = [], 0, len(data)
    while i < n:
        length = frame_length(data, i)
        if length is None or i + length > n:
            out.append(data[i:])
            break
        out.append(data[i : i + length])
        i += length
    return out


def _key(piece: bytes) -> tuple[int, bytes]:
    if piece[:1] == b"\xfd":
        return len(piece), piece[7:10]
    if piece[:1] == b"\xfe":
        return len(piece), piece[5:6]
    return len(piece), b""


_SAMPLE_ROWS = 32  # 64 finds the same columns over the PX4-rate stream (the same file size) at twice the sort
_NOISY_DISTINCT = 0.7 * 256.0 * (1.0 - np.exp(-_SAMPLE_ROWS / 256.0))


_LOCAL = threading.local()


def _compressor() -> zstandard.ZstdCompressor:
    """This thread's compressor for the packed parts (compressors are not to be shared between threads)."""
    z: zstandard.ZstdCompressor | None = getattr(_LOCAL, "zstd", None)
    if z is None:
        params = zstandard.ZstdCompressionParameters.from_level(ZSTD_LEVEL, source_size=RAW_PACKED_SOURCE)
        z = _LOCAL.zstd = zstandard.ZstdCompressor(compression_params=params)
    return z


def _noisy_columns(d: np.ndarray) -> np.ndarray:
    """Which columns of a group's byte differences (count x length) look like random bytes: among the first 32 rows,
    more distinct values than 0.7 of what 32 random bytes would have (about 21). Groups of fewer rows: none."""
    if d.shape[0] < _SAMPLE_ROWS:
        return np.zeros(d.shape[1], bool)
    s = np.sort(d[:_SAMPLE_ROWS], axis=0)
    distinct = 1 + np.count_nonzero(s[1:] != s[:-1], axis=0)
    noisy: np.ndarray = distinct > _NOISY_DISTINCT
    return noisy


def encode_block(base_ns: int, entries: list[tuple[int, bytes]], legacy: bool = False) -> bytes:
    """``entries``: (local time ns, bytes) of each read or send, in order, none before ``base_ns``. Mode 2 (layout
    3), or with ``legacy`` mode 1 (layout 2's, for tests of old files); mode 0 when there are too many groups."""
    table = bytearray()
    for t_ns, data in entries:
        table += _ENTRY.pack(t_ns - base_ns, len(data))
    groups: dict[tuple[int, bytes], int] = {}
    members: list[list[bytes]] = []
    order = bytearray()
    for _, data in entries:
        for piece in _pieces(data):
            key = _key(piece)
            g = groups.get(key)
            if g is None:
                if len(groups) == MAX_GROUPS:
                    return _HEAD.pack(base_ns, PLAIN, len(entries)) + bytes(table) + b"".join(d for _, d in entries)
                g = groups[key] = len(members)
                members.append([])
            members[g].append(piece)
            order.append(g)
    shapes, masks, quiet, noisy = bytearray(), bytearray(), bytearray(), bytearray()
    for (length, _), g in groups.items():
        rows = members[g]
        flag = crc_extra = 0
        if length:
            m = np.frombuffer(b"".join(rows), np.uint8).reshape(len(rows), length)
            if not legacy and len(rows) >= CRC_MIN_ROWS and rows[0][0] in (0xFD, 0xFE):
                pos = _crc_pos(m)
                extra = None if pos is None else _crc_extra(m)
                if pos is not None and extra is not None:
                    stored = np.ascontiguousarray(m[:, pos : pos + 2]).view("<u2").ravel()
                    if np.array_equal(_group_crcs(m, pos, extra), stored):
                        flag, crc_extra = NO_CRC, extra
                        m = np.concatenate((m[:, :pos], m[:, pos + 2 :]), axis=1)
            d = m.copy()
            d[1:] -= m[:-1]
            if legacy:
                quiet += d.T.tobytes()
            elif d.shape[1]:
                mask = _noisy_columns(d)
                masks += np.packbits(mask, bitorder="little").tobytes()
                quiet += d.T[~mask].tobytes()
                noisy += d.T[mask].tobytes()
        shapes += _GROUP.pack(length, len(rows)) if legacy else _GROUP_FLAGS.pack(length, len(rows), flag, crc_extra)
    head = bytes(table) + _PIECES.pack(len(order), len(members)) + bytes(shapes)
    if legacy:
        return _HEAD.pack(base_ns, GROUPED, len(entries)) + head + bytes(order) + bytes(quiet)
    packed = head + bytes(masks) + bytes(order) + bytes(quiet)
    z = _compressor().compress(packed)
    return _HEAD.pack(base_ns, SPLIT, len(entries)) + _SPLIT.pack(len(packed), len(z)) + z + bytes(noisy)


def _with_crcs(m: np.ndarray, length: int, extra: int) -> np.ndarray:
    """A mode-2 group's frames (count x (length - 2)) with their CRCs computed (with the CRC_EXTRA the block stored,
    so no dialect is needed to read it) and put back in place."""
    if m.shape[1] < 6:
        raise RawBlockError("a group without CRCs is too short to be frames")
    probe = np.zeros((m.shape[0], length), np.uint8)
    probe[:, : m.shape[1]] = m
    pos = _crc_pos(probe)
    if pos is None:
        raise RawBlockError("a group without CRCs is not frames of one length")
    full = np.insert(m, [pos, pos], 0, axis=1)
    crcs = _group_crcs(full, pos, extra)
    full[:, pos] = crcs & 0xFF
    full[:, pos + 1] = crcs >> 8
    return full


def _groups(buf: bytes, i: int, mode: int, noisy: bytes) -> tuple[bytes, int]:
    """The pieces of a mode-1 or mode-2 block in order, from the piece count at ``buf[i]``; and the offset after."""
    p, g = _PIECES.unpack_from(buf, i)
    i += _PIECES.size
    shapes = []
    extras = []
    for _ in range(g):
        if mode == GROUPED:
            shapes.append((*_GROUP.unpack_from(buf, i), 0))
            extras.append(0)
            i += _GROUP.size
        else:
            length, count, flag, extra = _GROUP_FLAGS.unpack_from(buf, i)
            shapes.append((length, count, flag))
            extras.append(extra)
            i += _GROUP_FLAGS.size
    widths = []
    for length, count, flag in shapes:
        width = length - 2 if flag & NO_CRC else length
        if width < 0 or (flag & NO_CRC and not count) or flag & ~NO_CRC or (width and not count):
            raise RawBlockError("a group's shape or flags are wrong")
        widths.append(width)
    masks = []
    for width in widths:
        if mode == GROUPED or not width:
            masks.append(np.zeros(width, bool))
            continue
        nbytes = (width + 7) // 8
        if i + nbytes > len(buf):
            raise RawBlockError("the column masks run past the block's end")
        masks.append(np.unpackbits(np.frombuffer(buf, np.uint8, nbytes, i), count=width, bitorder="little")
                     .astype(bool))
        i += nbytes
    order = buf[i : i + p]
    if len(order) != p:
        raise RawBlockError("the piece list runs past the block's end")
    i += p
    rows: list[bytes] = []
    starts: list[int] = []
    k = 0  # into noisy
    for (length, count, flag), width, mask, extra in zip(shapes, widths, masks, extras, strict=True):
        starts.append(len(rows))
        if not length:
            rows += [b""] * count
            continue
        n_noisy = int(np.count_nonzero(mask))
        n_quiet = width - n_noisy
        if i + n_quiet * count > len(buf) or k + n_noisy * count > len(noisy):
            raise RawBlockError("group runs past the block's end")
        d = np.empty((width, count), np.uint8)
        d[~mask] = np.frombuffer(buf, np.uint8, n_quiet * count, i).reshape(n_quiet, count)
        d[mask] = np.frombuffer(noisy, np.uint8, n_noisy * count, k).reshape(n_noisy, count)
        i += n_quiet * count
        k += n_noisy * count
        m = np.cumsum(d, axis=1, dtype=np.uint8).T
        if flag & NO_CRC:
            m = _with_crcs(m, length, extra)
        flat = m.tobytes()
        rows += [flat[r * length : (r + 1) * length] for r in range(count)]
    if k != len(noisy):
        raise RawBlockError("noisy bytes left over after the groups")
    taken = [0] * g
    parts = []
    for grp in order:
        if grp >= g or taken[grp] >= shapes[grp][1]:
            raise RawBlockError("the piece list does not match the groups")
        parts.append(rows[starts[grp] + taken[grp]])
        taken[grp] += 1
    if taken != [count for _, count, _ in shapes]:
        raise RawBlockError("the piece list does not match the groups")
    return b"".join(parts), i


def decode_block(data: bytes) -> list[tuple[int, bytes]]:
    """The (local time ns, bytes) of each entry of a block; :class:`RawBlockError` (a ValueError) if it is not one."""
    try:
        base, mode, n = _HEAD.unpack_from(data, 0)
        i = _HEAD.size
        if mode == SPLIT:
            packed_len, z_len = _SPLIT.unpack_from(data, i)
            i += _SPLIT.size
            if i + z_len > len(data) or packed_len > MAX_PACKED:
                raise RawBlockError("the packed part runs past the block's end")
            try:
                buf = zstandard.ZstdDecompressor().decompress(data[i : i + z_len], max_output_size=packed_len)
            except zstandard.ZstdError as exc:
                raise RawBlockError(f"the packed part does not decompress: {exc}") from exc
            if len(buf) != packed_len:
                raise RawBlockError("the packed part has the wrong length")
            noisy = data[i + z_len :]
            i = 0
        else:
            buf, noisy = data, b""
        table = []
        for _ in range(n):
            table.append(_ENTRY.unpack_from(buf, i))
            i += _ENTRY.size
        if mode == PLAIN:
            payload = buf[i:]
        elif mode in (GROUPED, SPLIT):
            payload, i = _groups(buf, i, mode, noisy)
            if i != len(buf):
                raise RawBlockError("bytes left over after the groups")
        else:
            raise RawBlockError(f"unknown raw block mode {mode}")
    except (struct.error, IndexError) as exc:
        raise RawBlockError(f"not a raw block: {exc}") from exc
    out, j = [], 0
    for dt, length in table:
        if j + length > len(payload):
            raise RawBlockError("an entry runs past the block's bytes")
        out.append((base + dt, payload[j : j + length]))
        j += length
    if j != len(payload):
        raise RawBlockError("bytes left over after the block's entries")
    return out
