"""Internet play: Fast DDS over one TCP port of the game's host (docs/players.md, "Playing over the internet").

On the game's host, ``catchwater up --wan PORT`` runs the WAN gateway (catchwater_game/ops/wan_gateway.py):
its outer half is the only participant of the internet side, a Fast DDS discovery *server* listening on
one TCP port for discovery and data alike. A player's, a spectator's or the doctor's process started with
``--wan HOST:PORT`` is a discovery *client* with a TCP transport and no listening port: it connects out to
the server, so a home router's NAT lets its traffic through and nothing is opened at home. No UDP, no
multicast, no shared memory on that side.

This module makes the two Fast DDS profiles (XML, written to a file per process: the client's holds the
server's address) and parses the flags' values.
"""

from __future__ import annotations

import hashlib
import ipaddress
import os
import socket
import tempfile
from pathlib import Path
from xml.sax.saxutils import escape

#: The gateway's participant prefix (a discovery server is named by it; "cwan" and the server number 1).
SERVER_PREFIX = "63.77.61.6e.00.00.00.00.00.00.00.01"
#: Over the internet a participant is dropped after this long unheard (the LAN profile: 4 s). Far longer
#: than a home line's usual drop-out, and than TCP's resends after one (they back off: seconds after the
#: line is back): a line that comes back resumes on the same match, where one dropped by the lease must be
#: discovered again, which can fail for good (docs/players.md, "Playing over the internet"). The game does
#: not wait for it: its away rule comes from the players' signed heartbeats.
LEASE_S = 60
ANNOUNCE_S = 1
#: The variable that carries a client's ``HOST:PORT`` to the processes it starts (and says the mode).
WAN_VARIABLE = "CATCHWATER_WAN"
PROFILE_NAME = "wan"
#: The game host's certificate in the key directory (catchwater_trust/wan_tls.py makes it; players copy it).
TLS_CERTIFICATE_NAME = "wan-tls.pem"
#: The gateway's node: the one node of the game's host that the internet side sees.
GATEWAY_NODE = "wan_gateway"

_NS = "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"


class WanAddressError(ValueError):
    """A ``--wan`` value that does not parse or resolve; the message says which and why."""


def parse_port(text: str | int) -> int:
    """The gateway's TCP port: 1024-65535 (a player's router forwards it; below 1024 needs root)."""
    try:
        port = int(str(text).strip())
    except ValueError:
        raise WanAddressError(f"--wan {text!r}: the port is not a number") from None
    if not 1024 <= port <= 65535:
        raise WanAddressError(f"--wan {port}: choose a TCP port in 1024-65535")
    return port


def parse_remote(text: str) -> tuple[str, int]:
    """``HOST:PORT`` → (IPv4 address, port); the host may be a name, resolved here (Fast DDS's TCP locators
    take addresses). WanAddressError names what is wrong."""
    host, colon, port_text = text.strip().rpartition(":")
    if not colon or not host:
        raise WanAddressError(f"--wan {text!r}: give the game's host and port, e.g. --wan game.example.org:7411")
    port = parse_port(port_text)
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        try:
            address = ipaddress.ip_address(socket.gethostbyname(host))
        except (OSError, UnicodeError) as exc:
            raise WanAddressError(f"--wan {text!r}: the host name {host!r} does not resolve ({exc})") from None
    if address.version != 4 or address.is_multicast or address.is_unspecified:
        raise WanAddressError(f"--wan {text!r}: {address} is not the IPv4 address of one host")
    return str(address), port


#: A 4 MiB send buffer on every TCP socket, and no Nagle delay for the small messages of a turn. The
#: buffer is what keeps one dead line from stopping the game for everyone: Fast DDS sends on a blocking
#: socket, and once a socket's buffer is full the participant's sends wait, to every peer. With Linux's
#: own sizing (a quiet connection's buffer stays a few tens of kB) a 10 s cut of one player's line stopped
#: all data to and from the other players after 1-3 s, for the rest of the cut (measured on the emulated
#: internet, 45 kB/s to each player); with 4 MiB the others saw no gap. Linux grants at most
#: net.core.wmem_max: the gateway warns when that is lower (host_network.buffer_warning).
SEND_BUFFER_BYTES = 4 * 1024 * 1024
_TCP_OPTIONS = f"<sendBufferSize>{SEND_BUFFER_BYTES}</sendBufferSize><enable_tcp_nodelay>true</enable_tcp_nodelay>"
#: Every participant of the internet side publishes asynchronously (rmw_fastrtps's variable): a write
#: then returns once queued, and a player's client does not freeze in a send while its own line is down.
PUBLICATION_MODE = {"RMW_FASTRTPS_PUBLICATION_MODE": "ASYNCHRONOUS"}


def _discovery() -> str:
    return (
        f"<leaseDuration><sec>{LEASE_S}</sec><nanosec>0</nanosec></leaseDuration>"
        f"<leaseAnnouncement><sec>{ANNOUNCE_S}</sec><nanosec>0</nanosec></leaseAnnouncement>"
    )


def _locator(address: str, port: int) -> str:
    return (
        f"<locator><tcpv4><address>{escape(address)}</address><physical_port>{port}</physical_port>"
        f"<port>{port}</port></tcpv4></locator>"
    )


def _profile(transport: str, rtps: str) -> str:
    return (
        f'<?xml version="1.0" encoding="UTF-8" ?>\n<dds xmlns="{_NS}"><profiles>'
        f"<transport_descriptors><transport_descriptor><transport_id>catchwater_tcp</transport_id>{transport}"
        "</transport_descriptor></transport_descriptors>"
        '<participant profile_name="catchwater_wan" is_default_profile="true"><rtps>'
        "<userTransports><transport_id>catchwater_tcp</transport_id></userTransports>"
        f"<useBuiltinTransports>false</useBuiltinTransports>{rtps}</rtps></participant>"
        # As in the other profiles: a lost reliable sample is asked for again within 100 ms.
        '<data_writer profile_name="catchwater_writer" is_default_profile="true"><times>'
        "<heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod></times></data_writer>"
        "</profiles></dds>\n"
    )


#: TLS 1.2 or later only.
_TLS_OPTIONS = "".join(
    f"<option>{o}</option>" for o in ("DEFAULT_WORKAROUNDS", "NO_SSLV2", "NO_SSLV3", "NO_TLSV1", "NO_TLSV1_1")
)


def _server_tls(certificate: Path, key: Path) -> str:
    return (
        f"<tls><private_key_file>{escape(str(key))}</private_key_file>"
        f"<cert_chain_file>{escape(str(certificate))}</cert_chain_file>"
        f"<verify_mode><verify>VERIFY_NONE</verify></verify_mode><options>{_TLS_OPTIONS}</options>"
        "<handshake_role>SERVER</handshake_role></tls>"
    )


def _client_tls(certificate: Path) -> str:
    """The client trusts the game host's own certificate and nothing else (catchwater_trust/wan_tls.py)."""
    return (
        f"<tls><verify_file>{escape(str(certificate))}</verify_file>"
        f"<verify_mode><verify>VERIFY_PEER</verify></verify_mode><options>{_TLS_OPTIONS}</options>"
        "<handshake_role>CLIENT</handshake_role></tls>"
    )


def server_profile(port: int, tls: tuple[Path, Path], public_address: str | None = None) -> str:
    """The gateway's outer participant: discovery server, TCP listening on ``port`` (every interface), TLS
    only with ``tls``, the game host's (certificate, key). ``public_address``: the address players reach,
    when it is not one of this host's own (a router that forwards the port); announced in the locators so
    that clients connect to it."""
    wan = f"<wan_addr>{escape(public_address)}</wan_addr>" if public_address else ""
    listening = f"<listening_ports><port>{port}</port></listening_ports>"
    transport = f"<type>TCPv4</type>{_TCP_OPTIONS}{wan}{listening}{_server_tls(*tls)}"
    rtps = (
        f"<prefix>{SERVER_PREFIX}</prefix><builtin><discovery_config><discoveryProtocol>SERVER</discoveryProtocol>"
        f"{_discovery()}</discovery_config><metatrafficUnicastLocatorList>"
        f"{_locator(public_address or '0.0.0.0', port)}</metatrafficUnicastLocatorList></builtin>"
    )
    return _profile(transport, rtps)


def client_profile(address: str, port: int, tls: Path) -> str:
    """A player's (or spectator's) participant: TCP, no listening port, a client of the server at
    ``address:port``, trusting ``tls``, the game host's certificate, and nothing else."""
    rtps = (
        "<builtin><discovery_config><discoveryProtocol>CLIENT</discoveryProtocol><discoveryServersList>"
        f'<RemoteServer prefix="{SERVER_PREFIX}"><metatrafficUnicastLocatorList>{_locator(address, port)}'
        f"</metatrafficUnicastLocatorList></RemoteServer></discoveryServersList>{_discovery()}"
        "</discovery_config></builtin>"
    )
    return _profile(f"<type>TCPv4</type>{_TCP_OPTIONS}{_client_tls(tls)}", rtps)


def profile_dir() -> Path:
    """Where this user's generated profiles go (private: 0700)."""
    path = Path(tempfile.gettempdir()) / f"catchwater-wan-{os.getuid()}"
    path.mkdir(mode=0o700, exist_ok=True)
    return path


def write_profile(text: str, name: str) -> Path:
    """Write ``text`` as ``name``-HASH.xml, HASH of the text (atomically: processes of one launch may write the
    same file at once; two profiles of one name, e.g. with certificates of two key directories, never share
    a file)."""
    path = profile_dir() / f"{name}-{hashlib.sha256(text.encode()).hexdigest()[:12]}.xml"
    if path.exists() and path.read_text() == text:
        return path
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def client_profile_file(address: str, port: int, tls: Path) -> Path:
    return write_profile(client_profile(address, port, tls), f"client-{address}-{port}")


def server_profile_file(port: int, tls: tuple[Path, Path], public_address: str | None = None) -> Path:
    suffix = f"-{public_address}" if public_address else ""
    return write_profile(server_profile(port, tls, public_address), f"server-{port}{suffix}")
