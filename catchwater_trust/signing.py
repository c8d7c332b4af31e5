"""Who may publish the game's state: Ed25519 signatures on the messages one node sends to many.

Without DDS security anything on the domain can publish on any topic, so a
message is believed only when it carries the signature of its rightful node:
World, GameState, RainControl, CommandResult and Cursors of the ``game`` node, Scores
and FlowState of the ``sim`` node (:data:`SIGNER_OF`). The signature (the
message's ``signature`` field) is over a canonical encoding of every other
field, prefixed with the topic name, so a message cannot be replayed onto
another topic and every bit of it is covered.

Keys live in one directory (:func:`key_dir`): ``<role>.key`` (the private key,
hex, mode 0600, only on the host that runs that node) and ``<role>.pub`` (the
public key, hex, to copy to every host that runs a receiver). ``catchwater
up`` and ``catchwater demo`` create both pairs before they start anything; a
node started by hand creates its own pair on first start. A receiver reads a
public key once and keeps it (pinned) for its lifetime. See docs/security.md.
"""

from __future__ import annotations

import fcntl
import os
import struct
import time
from pathlib import Path

import numpy as np
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey
from rclpy.serialization import deserialize_message, serialize_message

from catchwater_msgs_py import topics
from catchwater_msgs_py.key_dir import KEYS_VARIABLE, key_dir  # noqa: F401 - part of this module's interface

SIGNATURE_BYTES = 64
KEY_FILE_MODE = 0o600
GAME, SIM = "game", "sim"
ROLES = (GAME, SIM)
#: topic → the role whose key signs it.
SIGNER_OF = {
    topics.WORLD: GAME,
    topics.GAME_STATE: GAME,
    topics.RAIN: GAME,
    topics.COMMAND_RESULT: GAME,
    topics.CURSORS: GAME,
    topics.SCORES: SIM,
    topics.FLOWS: SIM,
}
_CONTEXT = b"catchwater state v1\0"
#: A receiver that has no public key yet looks for the file again at most this often, s.
_RELOAD_PERIOD_S = 1.0


def _raw_public(key: Ed25519PrivateKey) -> bytes:
    return key.public_key().public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)


def _write_new(path: Path, text: str, mode: int) -> bool:
    """Create ``path`` holding ``text`` unless it exists (atomically: a racing writer's file wins)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, mode)
    with os.fdopen(fd, "w") as f:
        f.write(text + "\n")
    try:
        os.link(tmp, path)
        return True
    except FileExistsError:
        return False
    finally:
        tmp.unlink()


def load_or_create_private(role: str, directory: Path | None = None) -> Ed25519PrivateKey:
    """The private key of ``role`` from the key directory, created (with its .pub) when absent."""
    if role not in ROLES:
        raise ValueError(f"unknown signing role {role!r}; known: {ROLES}")
    folder = directory or key_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{role}.key"
    if not path.exists():
        _write_new(path, Ed25519PrivateKey.generate().private_bytes_raw().hex(), KEY_FILE_MODE)
    try:
        key = Ed25519PrivateKey.from_private_bytes(bytes.fromhex(path.read_text().strip()))
    except ValueError as exc:
        raise ValueError(f"signing key {path} is corrupt ({exc}); delete it and its .pub to start afresh") from None
    public = folder / f"{role}.pub"
    if not public.exists():
        _write_new(public, _raw_public(key).hex(), 0o644)
    return key


#: The game servers' X25519 public keys (the one JoinGame answers with), published beside the signing keys so
#: that a client can tell the real game's answer from a second JoinGame server's. One line per ROS domain,
#: ``<domain id> <key hex>``: two games one user runs at once on one host are on two domains, and each
#: client checks its own domain's (one file for all: a single key of an older game, the file's first format,
#: stands for every domain).
SERVER_KEY_FILE = "game-x25519.pub"


def _domain() -> str:
    return os.environ.get("ROS_DOMAIN_ID", "0").strip() or "0"


def _server_keys(path: Path) -> dict[str, str]:
    """Domain → key hex of the file; a lone key (the first format) under the key ``"*"``."""
    try:
        lines = [line.split() for line in path.read_text().splitlines() if line.strip()]
    except OSError:
        return {}
    if len(lines) == 1 and len(lines[0]) == 1:
        return {"*": lines[0][0]}
    return {fields[0]: fields[1] for fields in lines if len(fields) == 2}


def publish_server_key(public: bytes, directory: Path | None = None) -> Path:
    """Write the game's X25519 public key for this process's ROS domain to the key directory (replacing an
    older game's of that domain, keeping the other domains' games')."""
    folder = directory or key_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / SERVER_KEY_FILE
    with open(folder / f".{SERVER_KEY_FILE}.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # two games starting at once must not drop each other's line
        keys = {d: k for d, k in _server_keys(path).items() if d != "*"}
        keys[_domain()] = public.hex()
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text("".join(f"{d} {k}\n" for d, k in sorted(keys.items())))
        os.replace(tmp, path)
    return path


def pinned_server_key(directory: Path | None = None) -> bytes | None:
    """This ROS domain's game X25519 public key from the key directory, or None when there is none to check
    against."""
    keys = _server_keys((directory or key_dir()) / SERVER_KEY_FILE)
    try:
        found = keys.get(_domain(), keys.get("*"))
        return None if found is None else bytes.fromhex(found)
    except ValueError:
        return None


def ensure_keys(directory: Path | None = None) -> Path:
    """Create every role's key pair that is missing; the key directory (what ``catchwater up`` does first)."""
    folder = directory or key_dir()
    for role in ROLES:
        load_or_create_private(role, folder)
    return folder


#: IDL primitive type → little-endian numpy dtype, as the field is put on the wire.
_DTYPES = {
    "boolean": "?",
    "octet": "u1",
    "uint8": "u1",
    "int8": "i1",
    "uint16": "<u2",
    "int16": "<i2",
    "uint32": "<u4",
    "int32": "<i4",
    "uint64": "<u8",
    "int64": "<i8",
    "float": "<f4",
    "double": "<f8",
}


_STRUCT = {
    kind: struct.Struct("<" + code)
    for kind, code in zip(_DTYPES, ("?", "B", "B", "b", "H", "h", "I", "i", "Q", "q", "f", "d"), strict=True)
}


def _encode(value, kind: str, out: list[bytes]) -> None:
    """Append the canonical encoding of a field of IDL type ``kind``: by the declared type, not the Python
    value's (a sender may hold a numpy float32 in a double field; the receiver gets a Python float)."""
    if kind.startswith("sequence<") or kind.endswith("]"):
        inner = kind[len("sequence<") : -1].split(",")[0] if kind.startswith("sequence<") else kind[: kind.rindex("[")]
        if inner in _DTYPES:
            raw = np.asarray(value, dtype=_DTYPES[inner]).tobytes()
            out.append(struct.pack("<I", len(raw)) + raw)
        else:
            out.append(struct.pack("<I", len(value)))
            for item in value:
                _encode(item, inner, out)
    elif kind in _STRUCT:
        out.append(_STRUCT[kind].pack(value))
    elif kind.startswith("string") or kind.startswith("wstring"):
        raw = value.encode("utf-8", "surrogatepass")
        out.append(struct.pack("<I", len(raw)) + raw)
    else:  # a nested message
        for name, field_kind in value.get_fields_and_field_types().items():
            _encode(getattr(value, name), field_kind, out)


def signed_bytes(msg, topic: str) -> bytes:
    """What a signature covers: the topic, the message type and every field but ``signature``, encoded
    canonically (CDR itself will not do: its padding bytes are not defined, so the same message can
    serialise differently twice)."""
    out = [_CONTEXT, topic.encode(), b"\0", type(msg).__name__.encode(), b"\0"]
    for name, kind in msg.get_fields_and_field_types().items():
        if name != "signature":
            _encode(getattr(msg, name), kind, out)
    return b"".join(out)


class Signer:
    """Signs the messages of one role (the node that owns that role's private key)."""

    def __init__(self, role: str, directory: Path | None = None):
        self.role = role
        self._key = load_or_create_private(role, directory)
        self.public = _raw_public(self._key)

    def sign(self, msg, topic: str):
        """Set ``msg.signature`` for ``topic``; the message, for chaining.

        What is signed is the message as it will arrive: serialised and read back, because the wire is
        what the receiver checks (a numpy float32 in a float64 field, say, does not travel as it reads)."""

        if SIGNER_OF.get(topic) != self.role:
            raise ValueError(f"{topic} is not signed by {self.role}")
        as_sent = deserialize_message(serialize_message(msg), type(msg))
        msg.signature = list(self._key.sign(signed_bytes(as_sent, topic)))
        return msg


class Verifier:
    """Checks one role's signatures with its public key, read from the key directory on first need."""

    def __init__(self, role: str, directory: Path | None = None, public: bytes | None = None):
        self.role = role
        self.path = (directory or key_dir()) / f"{role}.pub"
        self._key = None if public is None else Ed25519PublicKey.from_public_bytes(public)
        self._next_look = 0.0

    def _load(self) -> None:
        now = time.monotonic()
        if self._key is not None or now < self._next_look:
            return
        self._next_look = now + _RELOAD_PERIOD_S
        try:
            self._key = Ed25519PublicKey.from_public_bytes(bytes.fromhex(self.path.read_text().strip()))
        except (OSError, ValueError):
            self._key = None

    def problem(self, msg, topic: str) -> str | None:
        """None when ``msg`` carries a valid signature of this role for ``topic``, else why not."""
        self._load()
        if self._key is None:
            return f"no public key of the {self.role} node to check it with ({self.path})"
        try:
            self._key.verify(bytes(bytearray(msg.signature)), signed_bytes(msg, topic))
        except InvalidSignature:
            return f"not signed by the {self.role} node"
        return None
