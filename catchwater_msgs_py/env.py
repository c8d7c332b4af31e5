"""The environment every Catchwater process runs ROS 2 in.

Local-only by default: discovery limited to localhost and the loopback Fast
DDS profile (dds/loopback.xml). Multi-host play is an explicit opt-in, by a
``--multi-host`` flag (passed here as ``multi_host=True``) or by
``CATCHWATER_DDS_PROFILE=multihost`` in the environment. A user's own
FASTRTPS_DEFAULT_PROFILES_FILE is respected. Call :func:`apply` before
``rclpy.init()``; the launcher passes the result on to child processes.

Across hosts, one of three ways to find the others (the *discovery mode*):

- multicast (default): every participant announces itself to a multicast
  group; nothing to configure, but many networks (Wi-Fi with client
  isolation, cloud networks, some switches) drop multicast;
- static peers (``peers=[...]``, ``--peers a,b,c``): ROS_STATIC_PEERS; each
  participant then also announces itself by unicast to every peer (ports of
  the first 16 participants there: ``maxInitialPeersRange`` in the profile),
  so a network that drops multicast does not matter. The discovery range
  stays SUBNET: rmw_fastrtps (Jazzy) ignores static peers when it is OFF,
  which allows no other participant at all. 127.0.0.1 is added so the
  processes of one host find each other even without multicast;
- a Fast DDS discovery server (``discovery_server="HOST[:PORT]"``,
  ``--discovery-server``): ROS_DISCOVERY_SERVER, every process a client of one
  server; ROS_SUPER_CLIENT=TRUE so that tools which list the whole graph
  (``catchwater doctor``, ``catchwater record``) see topics they do not use.

The choice travels to child processes in those ROS_* variables themselves.
The loopback profile removes them: a local game never reaches another host.
"""

from __future__ import annotations

import ipaddress
import os
import re
import sys
from importlib import resources

from catchwater_msgs_py import host_network
from catchwater_msgs_py import wan as cw_wan
from catchwater_msgs_py.key_dir import key_dir

PROFILE_VARIABLE = "CATCHWATER_DDS_PROFILE"
#: Set by the launcher in a child it restarted after a crash, to the restart's number (the viz bridge then
#: adds to its recording instead of starting it anew).
RESTARTED_VARIABLE = "CATCHWATER_RESTARTED"
#: Set by the launcher in a warm spare: a node process that has done its imports and waits on stdin for
#: one JSON line (variables to add) before it starts its node (node_main), so a restart skips the imports.
STANDBY_VARIABLE = "CATCHWATER_STANDBY"
PROFILES = ("loopback", "multihost")
STATIC_PEERS = "ROS_STATIC_PEERS"
DISCOVERY_SERVER = "ROS_DISCOVERY_SERVER"
SUPER_CLIENT = "ROS_SUPER_CLIENT"
DISCOVERY_RANGE = "ROS_AUTOMATIC_DISCOVERY_RANGE"
#: Set once the socket buffer check has warned (or passed), so a launch's children do not repeat it.
BUFFER_CHECKED = "CATCHWATER_BUFFER_CHECKED"
DISCOVERY_VARIABLES = (STATIC_PEERS, DISCOVERY_SERVER, SUPER_CLIENT)

MULTICAST, PEERS, SERVER = "multicast", "static peers", "discovery server"
#: Fast DDS's usual discovery server port (UDP).
DEFAULT_DISCOVERY_SERVER_PORT = 11811
#: Where this host's own processes reach a discovery server started beside them.
LOCAL_SERVER_ADDRESS = "127.0.0.1"
_HOSTNAME = re.compile(
    r"^(?=.{1,253}$)([A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$"
)


class AddressError(ValueError):
    """A peer or server address that does not parse; the message says which and why."""


def profile_path(name: str) -> str:
    if name not in PROFILES:
        raise ValueError(f"unknown DDS profile {name!r}; choose one of {PROFILES}")
    return str(resources.files("catchwater_msgs_py") / "dds" / f"{name}.xml")


def parse_host(text: str, what: str = "address") -> str:
    """An IPv4 address or a host name, as given; AddressError otherwise (IPv6: the profile is UDPv4 only)."""
    host = text.strip()
    if not host:
        raise AddressError(f"empty {what}")
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        address = None
    if address is not None:
        if address.version != 4:
            raise AddressError(f"{what} {host!r} is IPv6; Catchwater's multi-host profile speaks UDPv4 only")
        if address.is_multicast or address.is_unspecified:
            raise AddressError(f"{what} {host!r} is not the address of one host")
        return host
    if re.fullmatch(r"[0-9.]+", host):
        raise AddressError(f"{what} {host!r} is not an IPv4 address (four numbers 0-255 separated by dots)")
    if ":" in host:
        raise AddressError(f"{what} {host!r} has a port; give the host only")
    if not _HOSTNAME.match(host):
        raise AddressError(f"{what} {host!r} is neither an IPv4 address nor a host name")
    return host


def parse_peers(text: str) -> tuple[str, ...]:
    """``"a,b,c"`` (commas or semicolons) → the hosts, each checked; AddressError names the bad one."""
    items = [item.strip() for item in re.split(r"[,;]", text)]
    if not any(items):
        raise AddressError("--peers needs at least one host, e.g. --peers 192.168.1.10,192.168.1.11")
    peers: list[str] = []
    for item in items:
        if not item:
            raise AddressError(f"--peers {text!r} has an empty entry")
        host = parse_host(item, "peer")
        if host not in peers:
            peers.append(host)
    return tuple(peers)


def parse_server(text: str) -> tuple[str, int]:
    """``"HOST[:PORT]"`` → (host, port), the port 11811 when not given; AddressError otherwise."""
    host, colon, port_text = text.strip().rpartition(":") if ":" in text else (text.strip(), "", "")
    if colon and not port_text.isdigit():
        raise AddressError(f"discovery server {text!r}: the port {port_text!r} is not a number")
    port = int(port_text) if colon else DEFAULT_DISCOVERY_SERVER_PORT
    if not 1 <= port <= 65535:
        raise AddressError(f"discovery server {text!r}: port {port} is outside 1-65535")
    return parse_host(host, "discovery server"), port


def discovery_mode(env: dict[str, str] | None = None) -> str:
    """MULTICAST, PEERS or SERVER: the mode the ROS_* variables of ``env`` (default os.environ) select."""
    env = os.environ if env is None else env
    if env.get(DISCOVERY_SERVER):
        return SERVER
    if env.get(STATIC_PEERS):
        return PEERS
    return MULTICAST


def ros_environment(
    base: dict[str, str] | None = None,
    *,
    multi_host: bool | None = None,
    peers: tuple[str, ...] | list[str] | str | None = None,
    discovery_server: str | None = None,
    wan: str | None = None,
) -> dict[str, str]:
    """A copy of ``base`` (default os.environ) with the project's ROS 2 settings filled in.

    ``peers`` or ``discovery_server`` choose that discovery mode and imply ``multi_host``; without them the
    mode already in ``base`` (its ROS_* variables) stays. ``wan`` (``HOST:PORT``, or CATCHWATER_WAN in
    ``base``): a client of the game host's internet gateway (catchwater_msgs_py/wan.py), instead of any of
    those. AddressError on a bad address or on two modes at once.
    """
    env = dict(os.environ if base is None else base)
    if wan is not None and (peers is not None or discovery_server is not None or multi_host):
        raise AddressError("--wan is a mode of its own: give it without --multi-host, --peers or --discovery-server")
    if peers is not None and discovery_server is not None:
        raise AddressError("choose --peers or --discovery-server, not both")
    if wan is not None or (env.get(cw_wan.WAN_VARIABLE) and peers is None and discovery_server is None):
        return _wan_environment(env, wan if wan is not None else env[cw_wan.WAN_VARIABLE])
    env.pop(cw_wan.WAN_VARIABLE, None)
    if isinstance(peers, str):
        peers = parse_peers(peers)
    elif peers is not None:
        peers = parse_peers(",".join(peers))
    server = parse_server(discovery_server) if discovery_server is not None else None
    if peers is not None or server is not None:
        multi_host = True
        for name in DISCOVERY_VARIABLES:
            env.pop(name, None)
    if multi_host is None:
        multi_host = env.get(PROFILE_VARIABLE, "loopback") == "multihost"
    profile = "multihost" if multi_host else "loopback"
    env[PROFILE_VARIABLE] = profile
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if "FASTRTPS_DEFAULT_PROFILES_FILE" not in env or env.get("CATCHWATER_OWNS_PROFILE") == "1":
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = profile_path(profile)
        env["CATCHWATER_OWNS_PROFILE"] = "1"
    if not multi_host:
        for name in DISCOVERY_VARIABLES:
            env.pop(name, None)
        env[DISCOVERY_RANGE] = "LOCALHOST"
        return env
    if peers is not None:
        env[STATIC_PEERS] = ";".join(peers if LOCAL_SERVER_ADDRESS in peers else (*peers, LOCAL_SERVER_ADDRESS))
    if server is not None:
        env[DISCOVERY_SERVER] = f"{server[0]}:{server[1]}"
    mode = discovery_mode(env)
    if mode == SERVER:
        env.pop(STATIC_PEERS, None)
        env[SUPER_CLIENT] = "TRUE"
    else:
        env.pop(SUPER_CLIENT, None)
    env[DISCOVERY_RANGE] = "SUBNET"  # static peers need it too (see the module docstring)
    return env


def _wan_environment(env: dict[str, str], remote: str) -> dict[str, str]:
    """``env`` made a client of the gateway at ``remote`` (``HOST:PORT``): the TCP client profile (TLS, trusting
    the game host's certificate in the key directory), no other
    discovery variable (ROS_DISCOVERY_SERVER would make Fast DDS a UDP client besides). The discovery range
    is SUBNET: LOCALHOST makes rmw_fastrtps add a UDP transport of its own; TCP out to one server is all
    this participant speaks."""
    try:
        address, port = cw_wan.parse_remote(remote)
    except cw_wan.WanAddressError as exc:
        raise AddressError(str(exc)) from None
    certificate = key_dir() / cw_wan.TLS_CERTIFICATE_NAME
    if not certificate.is_file():
        raise AddressError(
            f"--wan {remote}: the game host's certificate {certificate} is missing: copy {cw_wan.TLS_CERTIFICATE_NAME} "
            "from the game host's key directory, with game.pub, sim.pub and game-x25519.pub (docs/players.md)"
        )
    for name in DISCOVERY_VARIABLES:
        env.pop(name, None)
    env[cw_wan.WAN_VARIABLE] = f"{address}:{port}"
    env[PROFILE_VARIABLE] = cw_wan.PROFILE_NAME
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if "FASTRTPS_DEFAULT_PROFILES_FILE" not in env or env.get("CATCHWATER_OWNS_PROFILE") == "1":
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(cw_wan.client_profile_file(address, port, certificate))
        env["CATCHWATER_OWNS_PROFILE"] = "1"
    env[DISCOVERY_RANGE] = "SUBNET"
    env.update(cw_wan.PUBLICATION_MODE)
    return env


def describe(env: dict[str, str] | None = None) -> str:
    """One line for a user: the profile and the discovery mode ``env`` (default os.environ) puts in force."""
    env = os.environ if env is None else env
    if env.get(PROFILE_VARIABLE) == cw_wan.PROFILE_NAME:
        return f"over the internet, through the game host's gateway at {env.get(cw_wan.WAN_VARIABLE)} (TCP out only)"
    if env.get(PROFILE_VARIABLE) != "multihost":
        return "this machine only (loopback profile; --multi-host to play across machines)"
    mode = discovery_mode(env)
    if mode == PEERS:
        return f"across machines, static peers {env[STATIC_PEERS].replace(';', ', ')} (no multicast needed)"
    if mode == SERVER:
        return f"across machines, through the discovery server at {env[DISCOVERY_SERVER]}"
    return "across machines, multicast discovery"


def apply(
    *,
    multi_host: bool | None = None,
    peers: tuple[str, ...] | list[str] | str | None = None,
    discovery_server: str | None = None,
    wan: str | None = None,
) -> None:
    """Set the project's ROS 2 environment in this process (before rclpy.init); with the multi-host profile,
    warn once (on stderr) when the kernel caps socket buffers below what the profile asks."""
    env = ros_environment(multi_host=multi_host, peers=peers, discovery_server=discovery_server, wan=wan)
    for name in (*DISCOVERY_VARIABLES, cw_wan.WAN_VARIABLE):
        if name not in env:
            os.environ.pop(name, None)
    os.environ.update(env)
    if env[PROFILE_VARIABLE] == "multihost" and os.environ.get(BUFFER_CHECKED) != "1":
        warning = host_network.buffer_warning(host_network.profile_buffer_sizes(env["FASTRTPS_DEFAULT_PROFILES_FILE"]))
        if warning is not None:
            print(warning, file=sys.stderr, flush=True)
        os.environ[BUFFER_CHECKED] = "1"
