"""An emulated home internet link between two network namespaces: delay, jitter and loss, and a cut.

This machine's kernel has no netem qdisc (``tc qdisc add ... netem`` answers "Specified qdisc kind is
unknown"), so the link is a process: it makes a TUN device in each namespace (``wan0`` at home, ``lan0`` on
the router) and carries every IP packet from one to the other after a delay drawn uniformly from
``delay ± jitter`` (netem's own default distribution; packets may overtake each other, as with netem), and
drops each with probability ``loss``. SIGUSR1 cuts the link (everything is dropped, both ways), SIGUSR2
mends it. It prints ``ready`` once both devices exist, counts what it carried, and writes the counts to
the JSON file given when it is stopped (SIGTERM/SIGINT).

    wan_link.py HOME_NS ROUTER_NS DELAY_MS JITTER_MS LOSS REPORT_JSON
"""

from __future__ import annotations

import fcntl
import heapq
import json
import os
import random
import select
import signal
import struct
import sys
import time

TUNSETIFF = 0x400454CA
IFF_TUN, IFF_NO_PI = 0x0001, 0x1000
HOME_DEVICE, ROUTER_DEVICE = "wan0", "lan0"
MAX_PACKET = 65535


def open_tun(namespace: str, name: str) -> int:
    """A TUN device ``name`` made inside ``namespace`` (the device stays there; the fd works from anywhere)."""
    own = os.open("/proc/self/ns/net", os.O_RDONLY)
    target = os.open(f"/run/netns/{namespace}", os.O_RDONLY)
    try:
        os.setns(target, os.CLONE_NEWNET)
        fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
        fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI))
    finally:
        os.setns(own, os.CLONE_NEWNET)
        os.close(own)
        os.close(target)
    return fd


def main() -> int:
    home_ns, router_ns = sys.argv[1], sys.argv[2]
    delay, jitter, loss = float(sys.argv[3]) / 1e3, float(sys.argv[4]) / 1e3, float(sys.argv[5])
    report = sys.argv[6]
    fds = {open_tun(home_ns, HOME_DEVICE): "up", open_tun(router_ns, ROUTER_DEVICE): "down"}
    home, router = list(fds)
    other = {home: router, router: home}
    state = {"cut": False, "stop": False}
    counts = {d: {"packets": 0, "bytes": 0, "lost": 0, "cut": 0} for d in fds.values()}
    rng = random.Random(1)
    due: list[tuple[float, int, int, bytes]] = []
    order = 0

    signal.signal(signal.SIGUSR1, lambda *_: state.update(cut=True))
    signal.signal(signal.SIGUSR2, lambda *_: state.update(cut=False))
    signal.signal(signal.SIGTERM, lambda *_: state.update(stop=True))
    signal.signal(signal.SIGINT, lambda *_: state.update(stop=True))
    print("ready", flush=True)
    while not state["stop"]:
        now = time.monotonic()
        while due and due[0][0] <= now:
            _at, _n, fd, packet = heapq.heappop(due)
            try:
                os.write(fd, packet)
            except OSError:
                pass  # the device is down (its namespace going away): the packet is lost
        timeout = max(0.0, due[0][0] - now) if due else 0.5
        try:
            readable, _w, _x = select.select(list(fds), [], [], timeout)
        except InterruptedError:
            continue
        for fd in readable:
            while True:
                try:
                    packet = os.read(fd, MAX_PACKET)
                except BlockingIOError:
                    break
                except OSError:
                    break
                tally = counts[fds[fd]]
                if state["cut"]:
                    tally["cut"] += 1
                    continue
                if rng.random() < loss:
                    tally["lost"] += 1
                    continue
                tally["packets"] += 1
                tally["bytes"] += len(packet)
                order += 1
                heapq.heappush(due, (time.monotonic() + rng.uniform(delay - jitter, delay + jitter), order,
                                     other[fd], packet))  # fmt: skip
    with open(report, "w") as f:
        json.dump(counts, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
