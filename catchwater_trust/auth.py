"""Who may act for a player: X25519 key agreement and HMAC-SHA256 on every command.

The PyPI Fast DDS has no DDS security, so everything on the domain is
readable by everyone. A secret is therefore never sent: at
JoinGame each side sends an X25519 public key, both derive the same 32-byte
player key with HKDF-SHA256, and every PlayerCommand carries an HMAC over all
its other fields under that key. The per-player ``seq`` in the MAC makes a
replayed command detectable.
"""

from __future__ import annotations

import hashlib
import hmac
import struct

from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey, X25519PublicKey
from cryptography.hazmat.primitives.kdf.hkdf import HKDF

KEY_BYTES = 32
MAC_BYTES = 32
_HKDF_INFO = b"catchwater player key v1"
#: The field prime of Curve25519: a u-coordinate at or above it is a non-canonical encoding.
_P = 2**255 - 19
#: u-coordinates of the points of small order (RFC 7748 §6.1; the others are non-canonical): a key
#: agreement with one of them gives a shared secret an eavesdropper can compute too.
_LOW_ORDER_U = frozenset(
    {
        0,
        1,
        325606250916557431795983626356110631294008115727848805560023387167927233504,
        39382357235489614581723060781553021112529911719440698176882885853963445705823,
        _P - 1,
    }
)


def check_public_key(raw: bytes) -> bytes:
    """``raw`` if it is a usable X25519 public key; ValueError naming why not.

    Refused: a wrong length, a non-canonical encoding (top bit set or u >= p, e.g. 0xff..ff) and the
    points of small order, whose shared secret does not depend on the other side's private key.
    """
    key = bytes(raw)
    if len(key) != KEY_BYTES:
        raise ValueError(f"public key must be {KEY_BYTES} bytes, got {len(key)}")
    u = int.from_bytes(key, "little")
    if u >> 255:
        raise ValueError("public key is not canonical (top bit set)")
    if u >= _P:
        raise ValueError("public key is not canonical (u >= 2^255 - 19)")
    if u in _LOW_ORDER_U:
        raise ValueError("public key is a point of small order")
    return key


class KeyPair:
    """An X25519 key pair; ``public`` is the 32 raw bytes to put in JoinGame."""

    def __init__(self, private: X25519PrivateKey | None = None):
        self._private = private or X25519PrivateKey.generate()
        self.public = self._private.public_key().public_bytes(
            serialization.Encoding.Raw, serialization.PublicFormat.Raw
        )

    def private_bytes(self) -> bytes:
        return self._private.private_bytes(
            serialization.Encoding.Raw, serialization.PrivateFormat.Raw, serialization.NoEncryption()
        )

    @classmethod
    def from_private_bytes(cls, raw: bytes) -> KeyPair:
        return cls(X25519PrivateKey.from_private_bytes(bytes(raw)))

    def derive(self, peer_public: bytes, player_name: str) -> bytes:
        """The shared player key; raises ValueError for a malformed or degenerate peer key."""
        peer = check_public_key(peer_public)
        shared = self._private.exchange(X25519PublicKey.from_public_bytes(peer))
        return HKDF(
            algorithm=hashes.SHA256(), length=KEY_BYTES, salt=None, info=_HKDF_INFO + player_name.encode()
        ).derive(shared)


_FIELDS = struct.Struct("<IQBB3iBb3iB?4d")


def canonical_command_bytes(
    sec, nanosec, frame: bytes, player, seq, kind, part_type, delta, axis, turns, cell, orientation, use_rotation,
    rotation,
) -> bytes:  # fmt: skip
    """The bytes a command's MAC is over, from its field values (frame_id already encoded)."""
    return b"".join(
        (
            struct.pack("<iII", sec, nanosec, len(frame)),
            frame,
            _FIELDS.pack(
                player, seq, kind, part_type, *delta, axis, turns, *cell, orientation, use_rotation, *rotation
            ),
        )
    )


def command_bytes(cmd) -> bytes:
    """Canonical bytes of every PlayerCommand field except ``mac``; defined for every message that
    deserialised (a frame_id of any length, any float), so that computing a MAC never raises."""
    r = cmd.rotation
    return canonical_command_bytes(
        cmd.header.stamp.sec,
        cmd.header.stamp.nanosec,
        cmd.header.frame_id.encode("utf-8", "surrogatepass"),
        cmd.player,
        cmd.seq,
        cmd.kind,
        cmd.part_type,
        [int(v) for v in cmd.delta],
        cmd.axis,
        cmd.turns,
        [int(v) for v in cmd.cell],
        cmd.orientation,
        bool(cmd.use_rotation),
        (r.x, r.y, r.z, r.w),
    )


def verify_bytes(signed: bytes, mac: bytes, key: bytes) -> bool:
    """True when ``mac`` is the HMAC of ``signed`` under ``key`` (constant-time compare)."""
    return hmac.compare_digest(hmac.new(key, signed, hashlib.sha256).digest(), mac)


def sign(cmd, key: bytes) -> None:
    """Set ``cmd.mac`` to the HMAC-SHA256 of the command under ``key``."""
    cmd.mac = list(hmac.new(key, command_bytes(cmd), hashlib.sha256).digest())


def verify(cmd, key: bytes) -> bool:
    """True when ``cmd.mac`` is the HMAC of the command under ``key`` (constant-time compare)."""
    expected = hmac.new(key, command_bytes(cmd), hashlib.sha256).digest()
    return hmac.compare_digest(expected, bytes(bytearray(cmd.mac)))
