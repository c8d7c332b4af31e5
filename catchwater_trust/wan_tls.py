"""TLS for the internet link: the game host's certificate, made once and pinned by the players.

The gateway's TCP port speaks TLS (Fast DDS's TCP transport, with the OpenSSL the Jazzy wheels bundle).
There is no certificate authority between friends: ``catchwater up --wan`` makes a self-signed P-256
certificate for the game's host once, in the key directory beside the signing keys, and a player's client
trusts exactly that certificate (OpenSSL's VERIFY_PEER against it), as it trusts ``game.pub``: the player
copies ``wan-tls.pem`` (public) with the other public keys (docs/players.md, docs/security.md). The
private half, ``wan-tls.key``, never leaves the game's host. A gateway with another key fails the client's
handshake: nothing it sends is read.
"""

from __future__ import annotations

import datetime
import fcntl
import os
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from catchwater_msgs_py.wan import TLS_CERTIFICATE_NAME as CERTIFICATE_NAME

KEY_NAME = "wan-tls.key"
#: Ten years: a certificate the players copied once keeps working; a new one is made only when the files go.
VALID_DAYS = 3650


def ensure_server_certificate(directory: Path) -> tuple[Path, Path]:
    """The game host's certificate and key in ``directory`` (made now if absent): (certificate, key)."""
    cert_path, key_path = directory / CERTIFICATE_NAME, directory / KEY_NAME
    if cert_path.exists() and key_path.exists():
        return cert_path, key_path
    directory.mkdir(parents=True, exist_ok=True, mode=0o700)
    with open(directory / ".wan-tls.lock", "w") as lock:  # two launches at once make one pair, not two halves
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (cert_path.exists() and key_path.exists()):
            _make(cert_path, key_path)
    return cert_path, key_path


def _make(cert_path: Path, key_path: Path) -> None:
    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "catchwater game host")])
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(days=1))
        .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
        # Its own anchor: the client's trust store holds this certificate and nothing else.
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .sign(key, hashes.SHA256())
    )
    key_bytes = key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.TraditionalOpenSSL, serialization.NoEncryption()
    )
    _write(key_path, key_bytes, 0o600)
    _write(cert_path, cert.public_bytes(serialization.Encoding.PEM), 0o644)


def _write(path: Path, data: bytes, mode: int) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, mode)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)
