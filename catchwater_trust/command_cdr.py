"""A PlayerCommand read straight from its CDR bytes, far enough to check its MAC.

Why: under a flood of forged commands the game node's cost per message is what
decides whether a player's real command is taken before the queue overwrites
it, and building the Python message (numpy arrays for ``delta``, ``cell`` and
``mac``) costs several times the MAC check. So the node takes commands raw,
reads the fields here with fixed-offset unpacks, checks the MAC on the same
canonical bytes as :func:`catchwater_trust.auth.command_bytes`, and builds
the message only for a command that verified. ``tests/test_security_fuzz.py``
checks this reader against rclpy's deserialiser on random commands.

Layout (plain CDR, little endian, after the 4-byte encapsulation header;
every field aligned to its size, 8 at most, from the start of the body)::

    stamp.sec int32, stamp.nanosec uint32, frame_id (uint32 length incl. NUL, bytes),
    player uint32, seq uint64, kind uint8, part_type uint8, delta int32[3], axis uint8, turns int8,
    cell int32[3], orientation uint8, use_rotation bool, rotation 4 x float64, mac uint8[32]
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from catchwater_trust.auth import MAC_BYTES, canonical_command_bytes

_HEADER = 4
_CDR_LE = b"\x00\x01"


@dataclass(frozen=True)
class RawCommand:
    """What the game needs of a command before trusting it: who, which seq and kind, and the MAC's input."""

    player: int
    seq: int
    kind: int
    signed: bytes
    mac: bytes


def _align(offset: int, size: int) -> int:
    body = offset - _HEADER
    return offset + (-body % size)


def parse(raw: bytes) -> RawCommand | None:
    """The command in ``raw`` (serialised PlayerCommand), or None when the bytes are not one."""
    try:
        if raw[:2] != _CDR_LE:
            return None
        sec, nanosec, length = struct.unpack_from("<iII", raw, _HEADER)
        start = _HEADER + 12
        if length < 1 or start + length > len(raw):
            return None
        frame = raw[start : start + length - 1].split(b"\0", 1)[0]  # a C string, as rclpy reads it
        o = _align(start + length, 4)
        (player,) = struct.unpack_from("<I", raw, o)
        o = _align(o + 4, 8)
        seq, kind, part_type = struct.unpack_from("<QBB", raw, o)
        o = _align(o + 10, 4)
        dx, dy, dz, axis, turns = struct.unpack_from("<3iBb", raw, o)
        o = _align(o + 14, 4)
        cx, cy, cz, orientation, use_rotation = struct.unpack_from("<3iBB", raw, o)
        o = _align(o + 14, 8)
        x, y, z, w = struct.unpack_from("<4d", raw, o)
        o += 32
        mac = raw[o : o + MAC_BYTES]
        if len(mac) != MAC_BYTES:
            return None
    except struct.error:
        return None
    signed = canonical_command_bytes(
        sec, nanosec, frame, player, seq, kind, part_type, (dx, dy, dz), axis, turns, (cx, cy, cz), orientation,
        bool(use_rotation), (x, y, z, w),
    )  # fmt: skip
    return RawCommand(player, seq, kind, signed, bytes(mac))
