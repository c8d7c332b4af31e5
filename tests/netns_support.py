"""Several "hosts" on one machine, for the multi-host tests: network namespaces the test makes and removes.

Each host is a network namespace with one interface (``eth0``) on a private /24; the hosts' links end on a
bridge that lives in a namespace of its own, so nothing is created in, or routed through, the machine's
own (root) network namespace. Faults and blocked multicast are made there:

- each host's kernel allows ``socket_buffer_cap`` bytes of socket buffer (net.core.rmem_max / wmem_max
  are per namespace);
- :meth:`Lan.link_down` / :meth:`Lan.link_up` take a host's port on the bridge down and up (the cable pulled at
  the switch: the host keeps its address and routes and sees no carrier);
- :meth:`Lan.block_multicast` takes away every host's multicast route and flag and stops the bridge flooding
  multicast to any port, so only unicast discovery (static peers, a discovery server) can find anyone;
  :meth:`Lan.multicast_reaches` checks it with a real socket.

Everything is removed when the ``with`` block ends, also after a failure; namespaces left by a run that
was killed (their creator's pid is gone) are removed when the next one starts.

    with Lan(["game", "viz", "p1", "p2"]) as lan:
        argv = lan.run_in("game", [sys.executable, "-m", "catchwater_game.server.node"])
"""

from __future__ import annotations

import itertools
import json
import os
import re
import socket
import subprocess
import sys
from dataclasses import dataclass

import machine
from launch_support import pid_alive

from catchwater_msgs_py import env as cw_env

#: The hosts' subnet: private, and only ever inside this module's namespaces.
SUBNET = "10.231.8"
PREFIX = 24
#: Names of this module's namespaces: ``cwlan<pid>x<n>-<host>`` for the creator's n-th LAN; the pid says
#: whether the creator still runs. LANs never share a bridge, so each may use the same subnet.
NS_PREFIX = "cwlan"
_NS_PATTERN = re.compile(rf"^{NS_PREFIX}(\d+)x")
_lans_made = itertools.count(1)
BRIDGE = "br0"
HOST_DEVICE = "eth0"
#: The socket buffer cap each host allows by default: the 4 MiB the multi-host profile asks for.
SOCKET_BUFFER_CAP = 4 * 1024 * 1024
#: Where IPv4 multicast goes (Fast DDS's default discovery group 239.255.0.1 is inside).
MULTICAST_NET = "224.0.0.0/4"


def available() -> str | None:
    """Why these tests cannot run here (not root, no iproute2), or None."""
    return machine.missing("netns")


#: Marks a test that needs network namespaces (skipped, saying why, where they cannot be made).
needs_netns = machine.needs("netns")


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], check=check, capture_output=True, text=True)


def remove_stale() -> None:
    """Remove namespaces of this module whose creating process is gone (a run killed before its cleanup)."""
    listed = _ip("netns", "list", check=False).stdout.split()
    for name in listed:
        match = _NS_PATTERN.match(name)
        if match and not pid_alive(int(match.group(1))):
            _ip("netns", "del", name, check=False)


@dataclass(frozen=True)
class Host:
    name: str
    ns: str
    address: str
    port: str  # its port on the bridge, in the bridge's namespace


class Namespaces:
    """Network namespaces a context manager makes (its ``_build``) and removes at its end, also after a
    failure; a killed run's are removed when the next one starts."""

    def __init__(self) -> None:
        self._made: list[str] = []

    def __enter__(self):
        remove_stale()
        try:
            self._build()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _build(self) -> None:
        raise NotImplementedError

    def _add_ns(self, name: str) -> None:
        _ip("netns", "add", name)
        self._made.append(name)

    def close(self) -> None:
        """Remove every namespace made (their interfaces go with them); processes still inside keep theirs."""
        for name in reversed(self._made):
            _ip("netns", "del", name, check=False)
        self._made.clear()


class Lan(Namespaces):
    """Hosts on one bridge (see the module docstring); a context manager that removes them all."""

    def __init__(self, names: list[str], socket_buffer_cap: int | None = SOCKET_BUFFER_CAP):
        """``socket_buffer_cap``: each host's net.core.rmem_max and wmem_max (per namespace; None: the kernel's
        default), as a user sets them on each machine when Catchwater's multi-host warning asks to."""
        self.socket_buffer_cap = socket_buffer_cap
        if len(names) > 200:
            raise ValueError("at most 200 hosts on one /24")
        tag = f"{NS_PREFIX}{os.getpid()}x{next(_lans_made)}"
        self.switch_ns = f"{tag}-switch"
        self.hosts = {
            name: Host(name, f"{tag}-{name}", f"{SUBNET}.{i + 1}", f"port{i + 1}") for i, name in enumerate(names)
        }
        super().__init__()

    def _build(self) -> None:
        sw = self.switch_ns
        self._add_ns(sw)
        # Snooping off: the bridge floods multicast to every port (unless a port's mcast_flood is off).
        _ip("-n", sw, "link", "add", BRIDGE, "type", "bridge", "mcast_snooping", "0")
        _ip("-n", sw, "link", "set", BRIDGE, "up")
        _ip("-n", sw, "link", "set", "lo", "up")
        for host in self.hosts.values():
            self._add_ns(host.ns)
            # Both ends made inside namespaces: nothing appears in the root namespace, not even for a moment.
            _ip("-n", sw, "link", "add", host.port, "type", "veth", "peer", "name", HOST_DEVICE, "netns", host.ns)
            _ip("-n", sw, "link", "set", host.port, "master", BRIDGE, "up")
            _ip("-n", host.ns, "addr", "add", f"{host.address}/{PREFIX}", "dev", HOST_DEVICE)
            _ip("-n", host.ns, "link", "set", HOST_DEVICE, "up")
            _ip("-n", host.ns, "link", "set", "lo", "up")
            _ip("-n", host.ns, "route", "add", MULTICAST_NET, "dev", HOST_DEVICE)
            if self.socket_buffer_cap is not None:
                cap = self.socket_buffer_cap
                subprocess.run(
                    self.run_in(
                        host.name, ["sysctl", "-q", "-w", f"net.core.rmem_max={cap}", f"net.core.wmem_max={cap}"]
                    ),
                    check=True,
                    capture_output=True,
                )

    # --- using the hosts --------------------------------------------------------

    def address(self, name: str) -> str:
        return self.hosts[name].address

    def run_in(self, name: str, argv: list[str]) -> list[str]:
        """``argv`` run inside host ``name``'s namespace."""
        return ["ip", "netns", "exec", self.hosts[name].ns, *argv]

    def link_down(self, name: str) -> None:
        """Pull host ``name``'s cable: its port on the bridge goes down (nothing reaches it, nothing leaves)."""
        _ip("-n", self.switch_ns, "link", "set", self.hosts[name].port, "down")

    def link_up(self, name: str) -> None:
        _ip("-n", self.switch_ns, "link", "set", self.hosts[name].port, "up")

    def block_multicast(self) -> None:
        """No multicast between the hosts: no route or flag on their side, no flooding on the bridge."""
        for host in self.hosts.values():
            _ip("-n", host.ns, "route", "del", MULTICAST_NET, "dev", HOST_DEVICE, check=False)  # gone if blocked
            _ip("-n", host.ns, "link", "set", HOST_DEVICE, "multicast", "off")
            subprocess.run(
                ["bridge", "-n", self.switch_ns, "link", "set", "dev", host.port, "mcast_flood", "off"],
                check=True,
                capture_output=True,
            )

    def multicast_reaches(self, sender: str, receiver: str, group: str = "239.255.0.1", port: int = 7399) -> bool:
        """Whether a datagram to ``group`` sent from ``sender`` on its interface arrives at ``receiver``."""
        out = subprocess.run(
            self.run_in(receiver, [sys.executable, __file__, "receive", group, str(port), self.address(receiver)]),
            capture_output=True,
            text=True,
            timeout=30,
            env={**os.environ, "NETNS_SENDER": json.dumps(self.run_in(sender, [sys.executable, __file__, "send"]))},
        )
        return out.stdout.strip() == "received"


def _receive(group: str, port: int, local: str) -> None:
    """Join ``group`` on the interface of ``local``, start the sender (NETNS_SENDER), and say whether it came."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    rx.bind(("", port))
    try:
        rx.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, socket.inet_aton(group) + socket.inet_aton(local))
    except OSError:
        pass  # multicast off on this interface: nothing can be joined, and nothing will come
    rx.settimeout(1.0)
    sender = json.loads(os.environ["NETNS_SENDER"]) + [group, str(port)]
    subprocess.run(sender, check=False, capture_output=True, timeout=20)
    try:
        rx.recvfrom(64)
        print("received")
    except TimeoutError:
        print("nothing")


def _send(group: str, port: int) -> None:
    """Send a few datagrams to ``group`` out of this namespace's interface (chosen explicitly, as DDS does)."""
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    out = subprocess.run(["ip", "-4", "-o", "addr", "show", "dev", HOST_DEVICE], capture_output=True, text=True)
    local = out.stdout.split()[3].split("/")[0]
    for _ in range(5):
        try:
            tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(local))
            tx.sendto(b"hello", (group, port))
        except OSError:
            pass  # no route, or multicast off: the datagram does not leave


if __name__ == "__main__":
    if sys.argv[1] == "receive":
        _receive(sys.argv[2], int(sys.argv[3]), sys.argv[4])
    else:
        _send(sys.argv[2], int(sys.argv[3]))


def multihost_env(ros_env: dict[str, str], **discovery) -> dict[str, str]:
    """The test run's environment (its domain id, logs, home) with the multi-host profile and ``discovery``."""
    base = {k: v for k, v in ros_env.items() if k not in ("FASTRTPS_DEFAULT_PROFILES_FILE", cw_env.DISCOVERY_RANGE)}
    return cw_env.ros_environment(base, multi_host=True, **discovery)
