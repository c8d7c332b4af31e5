"""A small LAN of network namespaces for tests: a switch (a bridge in a namespace of its own) and hosts,
each a namespace with one veth port on the switch and a private 10.x address. Nothing is ever put in
the root namespace, and :meth:`Lan.close` deletes every namespace (their links go with them).

The switch can drop multicast (``bridge link set ... mcast_flood off`` on its ports, with snooping
off), which is what many real networks do to DDS discovery; unicast and ARP still pass.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import uuid

import pytest

needs_netns = pytest.mark.skipif(
    os.geteuid() != 0 or shutil.which("ip") is None or shutil.which("bridge") is None,
    reason="network namespaces need root and iproute2",
)


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True)


class Lan:
    """``Lan(subnet="10.231.8")``; ``add_host()`` → the host's namespace name; ``address(ns)``."""

    def __init__(self, subnet: str):
        self.tag = uuid.uuid4().hex[:6]
        self.subnet = subnet
        self.switch = f"cwsw-{self.tag}"
        self.hosts: dict[str, tuple[str, str]] = {}  # namespace -> (its device, its address)
        self._ports: dict[str, str] = {}  # namespace -> its port on the switch
        ip("netns", "add", self.switch)
        try:
            ip("-n", self.switch, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
            ip("-n", self.switch, "link", "set", "br0", "up")
        except subprocess.CalledProcessError:
            self.close()
            raise

    def add_host(self) -> str:
        index = len(self.hosts) + 1
        ns, dev, port = f"cwh{index}-{self.tag}", f"cwh{index}{self.tag}", f"cwp{index}{self.tag}"
        address = f"{self.subnet}.{index}"
        ip("netns", "add", ns)
        self.hosts[ns] = (dev, address)
        ip("link", "add", dev, "type", "veth", "peer", "name", port)
        ip("link", "set", port, "netns", self.switch)
        ip("link", "set", dev, "netns", ns)
        ip("-n", self.switch, "link", "set", port, "master", "br0")
        ip("-n", self.switch, "link", "set", port, "up")
        ip("-n", ns, "addr", "add", f"{address}/24", "dev", dev)
        ip("-n", ns, "link", "set", dev, "up")
        ip("-n", ns, "link", "set", "lo", "up")
        ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)
        self._ports[ns] = port
        return ns

    def address(self, ns: str) -> str:
        return self.hosts[ns][1]

    def block_multicast(self) -> None:
        """The switch stops forwarding multicast between its ports."""
        for port in self._ports.values():
            subprocess.run(
                ["ip", "netns", "exec", self.switch, "bridge", "link", "set", "dev", port, "mcast_flood", "off"],
                check=True,
                capture_output=True,
            )

    def link(self, ns: str, up: bool) -> None:
        """Plug or unplug the host's cable (its own end of the veth)."""
        ip("-n", ns, "link", "set", self.hosts[ns][0], "up" if up else "down")

    def close(self) -> None:
        for ns in [*self.hosts, self.switch]:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def inside(ns: str, argv: list[str]) -> list[str]:
    """``argv`` run in namespace ``ns``."""
    return ["ip", "netns", "exec", ns, *argv]
