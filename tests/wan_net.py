"""An internet on one machine, for the internet-play tests: public hosts, and homes behind NAT routers.

Every piece is a network namespace this module makes and removes (named as tests/netns_support.py names
its own, so a killed run's are removed by the next): a "switch" namespace with the internet's bridge
(10.231.9.0/24, private addresses standing in for public ones), each public host on it with one address,
and for each home a router on it and the home's host behind it:

- the home host's only link is an emulated home line to its router (tests/wan_link.py: TUN devices, delay
  ``delay_ms ± jitter_ms``, ``loss``; :meth:`Internet.cut` / :meth:`Internet.mend` cut it and mend it);
- a public host allows the 4 MiB socket buffers the game's gateway asks for (the sysctl its warning names);
- the router masquerades the home's private network (192.168.N.0/24) behind its public address and lets
  nothing in that the home did not open (nftables: forward and input drop all but established replies),
  as a home router does with no port forwarded.

    with Internet(["game"], ["p1", "p2"]) as net:
        argv = net.run_in("p1", [sys.executable, "-m", "viz", "--wan", f"{net.address('game')}:7411"])
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import netns_support
from netns_support import _ip

from catchwater_msgs_py.wan import SEND_BUFFER_BYTES

PUBLIC_SUBNET = "10.231.9"
#: Connects to ADDRESS PORT from inside a host and says "open", or "closed" and why. A router drops what
#: it does not let in, so "closed" is mostly a time-out: 1 s is ample, the public side has no emulated delay.
PROBE = """
import socket, sys
try:
    socket.create_connection((sys.argv[1], int(sys.argv[2])), timeout=1).close()
    print("open")
except OSError as exc:
    print("closed", exc)
"""
LINK_SCRIPT = Path(__file__).with_name("wan_link.py")
#: The router's rules: masquerade the home out of its public interface; nothing new comes in.
ROUTER_RULES = """
table ip nat {{
    chain post {{ type nat hook postrouting priority 100; oifname "eth0" ip saddr {home_net} masquerade; }}
}}
table inet guard {{
    chain forward {{ type filter hook forward priority 0; policy drop;
        ct state established,related accept; iifname "lan0" oifname "eth0" accept; }}
    chain input {{ type filter hook input priority 0; policy drop;
        ct state established,related accept; iifname "lo" accept; iifname "lan0" accept; }}
}}
"""


#: A TLS handshake with ADDRESS PORT trusting only the certificate CERT: "tls" and the protocol, or why not.
TLS_PROBE = """
import socket, ssl, sys
context = ssl.create_default_context(cafile=sys.argv[3] if sys.argv[3] != "-" else None)
context.check_hostname = False
try:
    with socket.create_connection((sys.argv[1], int(sys.argv[2])), timeout=5) as raw:
        with context.wrap_socket(raw) as tls:
            print("tls", tls.version())
except (OSError, ssl.SSLError) as exc:
    print("refused", exc)
"""


class Internet(netns_support.Namespaces):
    """Public hosts and homes behind NAT (module docstring); a context manager that removes it all."""

    def __init__(self, public: list[str], homes: list[str], *, delay_ms: float = 60.0, jitter_ms: float = 20.0,
                 loss: float = 0.01, report_dir: Path):  # fmt: skip
        tag = f"{netns_support.NS_PREFIX}{os.getpid()}x{next(netns_support._lans_made)}"
        self.switch = f"{tag}-net"
        self.public = {name: (f"{tag}-{name}", f"{PUBLIC_SUBNET}.{i + 1}") for i, name in enumerate(public)}
        self.homes = {
            name: {
                "ns": f"{tag}-{name}",
                "router": f"{tag}-r{i + 1}",
                "public": f"{PUBLIC_SUBNET}.{101 + i}",
                "net": f"192.168.{i + 1}",
            }
            for i, name in enumerate(homes)
        }
        self.delay_ms, self.jitter_ms, self.loss = delay_ms, jitter_ms, loss
        self.report_dir = report_dir
        self._links: dict[str, subprocess.Popen] = {}
        super().__init__()

    def _on_bridge(self, ns: str, port: str, address: str) -> None:
        _ip("-n", self.switch, "link", "add", port, "type", "veth", "peer", "name", "eth0", "netns", ns)
        _ip("-n", self.switch, "link", "set", port, "master", "br0", "up")
        _ip("-n", ns, "addr", "add", f"{address}/24", "dev", "eth0")
        _ip("-n", ns, "link", "set", "eth0", "up")
        _ip("-n", ns, "link", "set", "lo", "up")

    def _build(self) -> None:
        self._add_ns(self.switch)
        _ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
        _ip("-n", self.switch, "link", "set", "br0", "up")
        for i, (ns, address) in enumerate(self.public.values()):
            self._add_ns(ns)
            self._on_bridge(ns, f"pub{i + 1}", address)
            # As the gateway's warning asks of the game's host (catchwater_msgs_py/wan.py, SEND_BUFFER_BYTES).
            cap = f"{SEND_BUFFER_BYTES}"
            self._exec(ns, ["sysctl", "-q", "-w", f"net.core.wmem_max={cap}", f"net.core.rmem_max={cap}"])
        for i, (name, home) in enumerate(self.homes.items()):
            self._add_ns(home["router"])
            self._add_ns(home["ns"])
            self._on_bridge(home["router"], f"home{i + 1}", home["public"])
            _ip("-n", home["ns"], "link", "set", "lo", "up")
            self._start_link(name, home)
            net, router = home["net"], home["router"]
            _ip("-n", home["ns"], "addr", "add", f"{net}.2", "peer", f"{net}.1", "dev", "wan0")
            _ip("-n", home["ns"], "link", "set", "wan0", "up")
            _ip("-n", home["ns"], "route", "add", "default", "via", f"{net}.1", "dev", "wan0")
            _ip("-n", router, "addr", "add", f"{net}.1", "peer", f"{net}.2", "dev", "lan0")
            _ip("-n", router, "link", "set", "lan0", "up")
            self._exec(router, ["sysctl", "-q", "-w", "net.ipv4.ip_forward=1"])
            rules = ROUTER_RULES.format(home_net=f"{net}.0/24")
            subprocess.run(self.run_in_ns(router, ["nft", "-f", "-"]), input=rules, text=True, check=True,
                           capture_output=True)  # fmt: skip

    def _start_link(self, name: str, home: dict) -> None:
        argv = [sys.executable, str(LINK_SCRIPT), home["ns"], home["router"], str(self.delay_ms),
                str(self.jitter_ms), str(self.loss), str(self.report_dir / f"link-{name}.json")]  # fmt: skip
        link = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self._links[name] = link
        line = link.stdout.readline().strip()
        if line != "ready":
            link.kill()
            raise RuntimeError(f"the link emulator of {name} did not start: {line!r} {link.communicate()[1][-2000:]}")

    def _exec(self, ns: str, argv: list[str]) -> None:
        subprocess.run(self.run_in_ns(ns, argv), check=True, capture_output=True)

    def close(self) -> None:
        for link in self._links.values():
            if link.poll() is None:
                link.terminate()
        for link in self._links.values():
            try:
                link.wait(10)
            except subprocess.TimeoutExpired:
                link.kill()
                link.wait(5)
            link.stdout.close()
            link.stderr.close()
        self._links.clear()
        super().close()

    # --- using it ---------------------------------------------------------------

    @staticmethod
    def run_in_ns(ns: str, argv: list[str]) -> list[str]:
        return ["ip", "netns", "exec", ns, *argv]

    def run_in(self, host: str, argv: list[str]) -> list[str]:
        """``argv`` run on ``host`` (a public host, a home's host, or ``r:<home>`` for its router)."""
        if host.startswith("r:"):
            return self.run_in_ns(self.homes[host[2:]]["router"], argv)
        ns = self.public[host][0] if host in self.public else self.homes[host]["ns"]
        return self.run_in_ns(ns, argv)

    def address(self, host: str) -> str:
        """The address the internet sees of ``host``: its own (public) or its router's (a home)."""
        return self.public[host][1] if host in self.public else self.homes[host]["public"]

    def private_address(self, home: str) -> str:
        return f"{self.homes[home]['net']}.2"

    def cut(self, home: str) -> None:
        self._links[home].send_signal(signal.SIGUSR1)

    def mend(self, home: str) -> None:
        self._links[home].send_signal(signal.SIGUSR2)

    def link_counts(self, home: str) -> dict:
        """What the home's link carried (``up``: home → router, ``down``: router → home), once it is stopped."""
        link = self._links.get(home)
        if link is not None and link.poll() is None:
            link.terminate()
            link.wait(10)
        return json.loads((self.report_dir / f"link-{home}.json").read_text())

    def received_bytes(self, host: str) -> int:
        """Bytes the host's interface has received so far (its namespace's kernel counter)."""
        device = "eth0" if host in self.public else "wan0"
        out = subprocess.run(self.run_in(host, ["cat", f"/sys/class/net/{device}/statistics/rx_bytes"]),
                             capture_output=True, text=True, check=True)  # fmt: skip
        return int(out.stdout.strip())

    def probe(self, source: str, address: str, port: int) -> str:
        """From ``source``, a TCP connection to ``address:port``: "open", or "closed" and why."""
        out = subprocess.run(self.run_in(source, [sys.executable, "-c", PROBE, address, str(port)]),
                             capture_output=True, text=True, timeout=30)  # fmt: skip
        return out.stdout.strip()

    def tls_probe(self, source: str, address: str, port: int, certificate: Path | None) -> str:
        """From ``source``, a TLS handshake with ``address:port`` trusting ``certificate`` only (None: the
        system's authorities): "tls TLSv1.x", or "refused" and why."""
        argv = [sys.executable, "-c", TLS_PROBE, address, str(port), str(certificate) if certificate else "-"]
        out = subprocess.run(self.run_in(source, argv), capture_output=True, text=True, timeout=30)
        return out.stdout.strip()

    def listening(self, host: str) -> list[str]:
        """The TCP and UDP sockets listening on ``host`` (``ss``), one line each."""
        out = subprocess.run(self.run_in(host, ["ss", "-Htlnu"]), capture_output=True, text=True, check=True)
        return [line for line in out.stdout.splitlines() if line.strip()]
