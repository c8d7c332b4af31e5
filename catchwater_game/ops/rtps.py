"""Read DDS participant announcements (RTPS SPDP) off the network, to tell which host a node runs on.

The ROS 2 graph names nodes and their endpoints but not their hosts. Every
DDS participant announces itself (SPDP DATA(p)) to the multicast group
239.255.0.1 on port ``7400 + 250 * domain``; the announcement carries its GUID
prefix (the first 12 bytes of every endpoint GID the graph reports) and the
unicast addresses it listens on. Listening to that port beside Fast DDS
(SO_REUSEADDR: every socket on a multicast port gets a copy) therefore maps a
node to its host, and also reveals participants on *other* domain ids. Only
where multicast reaches: with static peers or a discovery server the
announcements go unicast to the peers and stay unseen here.

Every datagram is untrusted input: anything that does not parse is skipped.
"""

from __future__ import annotations

import contextlib
import select
import socket
import struct
import time
from dataclasses import dataclass, field

MULTICAST_GROUP = "239.255.0.1"
#: RTPS well-known ports: PB + DG * domain (+ d0 = 0 for the multicast discovery port).
PORT_BASE, DOMAIN_GAIN = 7400, 250
#: Domain ids whose ports fit below 65536 in Fast DDS's arithmetic.
MAX_DOMAIN_ID = 232

_DATA = 0x15
_SPDP_WRITER = bytes.fromhex("000100c2")
_PID_SENTINEL, _PID_PARTICIPANT_GUID = 0x0001, 0x0050
_PID_DEFAULT_UNICAST, _PID_METATRAFFIC_UNICAST = 0x0031, 0x0032
_LOCATOR_UDPV4 = 1


def discovery_port(domain: int) -> int:
    return PORT_BASE + DOMAIN_GAIN * domain


@dataclass
class Participant:
    """One participant heard announcing itself: its GUID prefix, where it listens, where it sent from."""

    prefix: bytes
    domain: int
    addresses: set[str] = field(default_factory=set)
    sender: str | None = None


def _parameters(data: bytes, little: bool):
    """(pid, value) of an RTPS parameter list, to the sentinel."""
    order = "<" if little else ">"
    at = 0
    while at + 4 <= len(data):
        pid, length = struct.unpack_from(order + "HH", data, at)
        at += 4
        if pid == _PID_SENTINEL or at + length > len(data):
            return
        yield pid, data[at : at + length]
        at += length


def _ipv4(locator: bytes, little: bool) -> str | None:
    if len(locator) < 24:
        return None
    kind = struct.unpack_from("<i" if little else ">i", locator)[0]
    return socket.inet_ntoa(locator[20:24]) if kind == _LOCATOR_UDPV4 else None


def parse_spdp(datagram: bytes) -> tuple[bytes, set[str]] | None:
    """(GUID prefix, unicast IPv4 addresses) of an SPDP participant announcement, or None for anything else."""
    if len(datagram) < 20 or datagram[:4] != b"RTPS":
        return None
    prefix, at = datagram[8:20], 20
    while at + 4 <= len(datagram):
        kind, flags = datagram[at], datagram[at + 1]
        little = bool(flags & 0x01)
        size = struct.unpack_from("<H" if little else ">H", datagram, at + 2)[0]
        body = datagram[at + 4 : at + 4 + size] if size else datagram[at + 4 :]
        at += 4 + (size or len(datagram))
        if kind != _DATA or len(body) < 20 or body[8:12] != _SPDP_WRITER or not flags & 0x04:
            continue
        to_inline = struct.unpack_from("<H" if little else ">H", body, 2)[0]
        payload_at = 4 + to_inline
        if flags & 0x02:  # inline QoS: a parameter list to skip
            payload_at = _skip_parameters(body, payload_at, little)
        payload = body[payload_at:]
        if len(payload) < 4 or payload[0] != 0 or payload[1] not in (2, 3):
            continue
        plist_little = payload[1] == 3
        addresses: set[str] = set()
        for pid, value in _parameters(payload[4:], plist_little):
            if pid == _PID_PARTICIPANT_GUID and len(value) >= 12:
                prefix = value[:12]
            elif pid in (_PID_DEFAULT_UNICAST, _PID_METATRAFFIC_UNICAST):
                address = _ipv4(value, plist_little)
                if address is not None:
                    addresses.add(address)
        return prefix, addresses
    return None


def _skip_parameters(body: bytes, at: int, little: bool) -> int:
    order = "<" if little else ">"
    while at + 4 <= len(body):
        pid, length = struct.unpack_from(order + "HH", body, at)
        at += 4 + length
        if pid == _PID_SENTINEL:
            break
    return at


class Listener:
    """Sockets on the SPDP multicast ports of ``domains``, joined to the group on ``interface_addresses``."""

    def __init__(self, domains, interface_addresses):
        self.sockets: dict[socket.socket, int] = {}
        self.heard: dict[bytes, Participant] = {}
        for domain in domains:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                s.bind(("", discovery_port(domain)))
                joined = 0
                for address in interface_addresses:
                    group = socket.inet_aton(MULTICAST_GROUP) + socket.inet_aton(address)
                    with contextlib.suppress(OSError):
                        s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, group)
                        joined += 1
                if not joined:
                    raise OSError("no interface joined the group")
            except OSError:
                s.close()
                continue
            s.setblocking(False)
            self.sockets[s] = domain

    def listen(self, seconds: float) -> dict[bytes, Participant]:
        """Collect announcements for ``seconds``; every participant heard so far, by GUID prefix."""
        deadline = time.monotonic() + seconds
        while self.sockets and (left := deadline - time.monotonic()) > 0:
            ready, _, _ = select.select(list(self.sockets), [], [], left)
            for s in ready:
                try:
                    datagram, (sender, _port) = s.recvfrom(65536)
                except OSError:
                    continue
                parsed = parse_spdp(datagram)
                if parsed is None:
                    continue
                prefix, addresses = parsed
                found = self.heard.setdefault(prefix, Participant(prefix, self.sockets[s]))
                found.addresses |= addresses
                found.sender = sender
        return self.heard

    def close(self) -> None:
        for s in self.sockets:
            s.close()
        self.sockets.clear()
