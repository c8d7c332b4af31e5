"""``catchwater doctor``: what this host sees of a Catchwater game, in plain words, and what to do when
something is missing (docs/players.md, "When two machines do not see each other").

It reports this host's interfaces, the domain id, the discovery mode and DDS
profile in force, the kernel's socket buffer caps; then joins the domain as
an ordinary participant and lists the nodes and /catchwater topics it
discovers, each node with its host, and the round-trip to the game. A node's
host comes from DDS participant discovery: the first 12 bytes of the node's
endpoint GIDs (rclpy graph) are its participant's GUID prefix, and that
participant's own multicast announcement (:mod:`catchwater_game.ops.rtps`)
carries the addresses it listens on. Where no announcement comes by
multicast (static peers, discovery server, a network that drops it), bytes
2-3 of the prefix, Fast DDS's hash of its host's addresses, still tell this
host from another. The round-trip is the time to the
game's answer to a join request with an empty name, which the game refuses
at once and without any change (the cheapest request it already answers).

Over the internet (``--wan HOST:PORT``) it first connects to that TCP port (reachable, and the round trip
of the connection's handshake; refused or timed out, with what that means), then looks through the
game host's gateway, which answers the join requests for the game.

Exit status 0 when the game is seen and answers, 1 otherwise.
"""

from __future__ import annotations

import os
import socket
import statistics
import threading
import time
from dataclasses import dataclass

import rclpy
from catchwater_msgs.msg import GameState
from catchwater_msgs.srv import JoinGame
from rclpy.executors import SingleThreadedExecutor

from catchwater_game.ops import rtps
from catchwater_msgs_py import env, host_network, qos, topics, wan
from catchwater_msgs_py.codes import Phase
from catchwater_msgs_py.lobby import lobby_line
from catchwater_trust.gate import Gate

EXIT_SEEN, EXIT_NOT_SEEN = 0, 1
#: Seconds to wait for the game to appear before concluding it is not seen.
DEFAULT_WAIT_S = 10.0
#: Seconds to keep listening once the game is seen, so every node's announcement is heard.
SETTLE_S = 1.5
PINGS = 3
PING_TIMEOUT_S = 5.0
NODE_NAME = "catchwater_doctor"


@dataclass
class NodeSeen:
    name: str
    namespace: str
    prefix: bytes | None


def add_arguments(p) -> None:
    p.add_argument(
        "--domain",
        type=int,
        default=None,
        metavar="N",
        help="ROS_DOMAIN_ID to look on (default: the environment's, else 0)",
    )
    p.add_argument(
        "--wait", type=float, default=DEFAULT_WAIT_S, metavar="S", help="seconds to wait for the game to appear"
    )


def domain_id(args) -> int:
    """The domain to look on: --domain, else ROS_DOMAIN_ID, else 0; ValueError with the reason if invalid."""
    text = str(args.domain) if args.domain is not None else os.environ.get("ROS_DOMAIN_ID", "0") or "0"
    if not text.strip().isdigit() or not 0 <= int(text) <= rtps.MAX_DOMAIN_ID:
        raise ValueError(f"domain id {text!r} must be a whole number 0-{rtps.MAX_DOMAIN_ID}")
    return int(text)


def _graph(node) -> tuple[list[NodeSeen], dict[str, tuple[list[str], list[str]]]]:
    """The nodes on the domain (but this one), each with its participant's GUID prefix, and the /catchwater
    topics with the nodes that publish and subscribe to each."""
    prefixes: dict[tuple[str, str], bytes] = {}
    catchwater: dict[str, tuple[list[str], list[str]]] = {}
    for topic, _types in node.get_topic_names_and_types():
        pubs = node.get_publishers_info_by_topic(topic)
        subs = node.get_subscriptions_info_by_topic(topic)
        for info in (*pubs, *subs):
            prefixes.setdefault((info.node_name, info.node_namespace), bytes(info.endpoint_gid[:12]))
        if topic.startswith(topics.NAMESPACE + "/"):
            catchwater[topic] = (sorted({i.node_name for i in pubs}), sorted({i.node_name for i in subs}))
    nodes = [NodeSeen(name, ns, prefixes.get((name, ns))) for name, ns in node.get_node_names_and_namespaces()]
    return sorted(nodes, key=lambda n: (n.name != topics.GAME_NODE, n.name)), catchwater


def _ping(node, executor) -> tuple[list[float], str | None]:
    """Round-trips (ms) of nameless join requests, and the game's answer; ([], None) without one."""

    client = node.create_client(JoinGame, topics.JOIN)
    times: list[float] = []
    answer = None
    try:
        deadline = time.monotonic() + PING_TIMEOUT_S
        while not client.service_is_ready() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        for _ in range(PINGS if client.service_is_ready() else 0):
            started = time.monotonic()
            future = client.call_async(JoinGame.Request(name=""))
            while not future.done() and time.monotonic() - started < PING_TIMEOUT_S:
                executor.spin_once(timeout_sec=0.01)
            if not future.done():
                break
            times.append((time.monotonic() - started) * 1000.0)
            answer = future.result().reason
    finally:
        node.destroy_client(client)
    return times, answer


class _Listening:
    """The SPDP listener on a thread of its own while the doctor looks at the graph."""

    def __init__(self, addresses: list[str]):
        self.listener = rtps.Listener(range(rtps.MAX_DOMAIN_ID + 1), addresses)
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                self.listener.listen(0.2)

    def heard(self) -> dict[bytes, rtps.Participant]:
        with self._lock:
            return dict(self.listener.heard)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.listener.close()


def _host_of(seen: NodeSeen, heard: dict[bytes, rtps.Participant], mine: set[str], me: NodeSeen | None) -> str:
    """Where a node runs: by the addresses its participant announced, else by the host id in its GUID prefix."""
    participant = heard.get(seen.prefix) if seen.prefix else None
    if participant is None:
        if seen.prefix is None or me is None or me.prefix is None:
            return "host not known"
        if seen.prefix[2:4] == me.prefix[2:4]:  # Fast DDS puts a hash of the host's addresses there
            return "this host"
        return f"another host (DDS host id {seen.prefix[2:4].hex()}; its address is announced by multicast only)"
    addresses = sorted(a for a in participant.addresses if not a.startswith("127."))
    if participant.addresses & mine:
        return f"this host ({', '.join(addresses) or '127.0.0.1'})"
    return f"host {', '.join(addresses) or participant.sender}"


def tcp_probe(address: str, port: int, tries: int = PINGS) -> tuple[list[float], str | None]:
    """Round trips (ms) of TCP connections to ``address:port`` (the handshake is one round trip), and why
    the last attempt failed (None when every one succeeded)."""
    times: list[float] = []
    why = None
    for _ in range(tries):
        started = time.monotonic()
        try:
            with socket.create_connection((address, port), timeout=PING_TIMEOUT_S):
                times.append((time.monotonic() - started) * 1000.0)
        except ConnectionRefusedError:
            why = "refused"
        except TimeoutError:
            why = "timed out"
        except OSError as exc:
            why = exc.strerror or str(exc)
    return times, why


def _wan_report(out) -> str | None:
    """The internet part of the diagnosis (``--wan HOST:PORT``): the port's reach and round trip. Returns the
    advice when the port cannot be reached (then DDS cannot either), else None."""
    address, port = wan.parse_remote(os.environ[wan.WAN_VARIABLE])
    times, why = tcp_probe(address, port)
    if times:
        out(f"Game host's port {address}:{port} (TCP): reachable, round trip {statistics.median(times):.1f} ms "
            f"(median of {len(times)} connections)")  # fmt: skip
        return None
    out(f"Game host's port {address}:{port} (TCP): NOT reachable ({why})")
    if why == "refused":
        return (
            f"the game's host answers but nothing listens on port {port}: is `catchwater up --wan {port}` running "
            f"there, and does its router forward TCP port {port} to it?"
        )
    return (
        f"no answer from {address}:{port} ({why}): check the address, that the game's router forwards TCP port "
        f"{port} to the game's host and that no firewall there drops it; this host needs nothing open"
    )


def run(args, out=print) -> int:
    """The whole diagnosis, written line by line to ``out``; the exit status."""
    domain = domain_id(args)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    over_internet = os.environ.get(env.PROFILE_VARIABLE) == wan.PROFILE_NAME
    multi_host = os.environ.get(env.PROFILE_VARIABLE) == "multihost"
    mode = env.discovery_mode() if multi_host else None
    ifaces = host_network.interfaces()
    mine = {i.address for i in ifaces if i.address}
    lan = [i for i in ifaces if i.up and i.carrier and not i.loopback and i.address]

    out(f"Catchwater doctor on {socket.gethostname()}")
    out("This host's addresses:")
    for i in ifaces:
        if i.address or i.up:
            kind = "loopback" if i.loopback else ("multicast" if i.multicast else "no multicast")
            state = "down" if not i.up else ("up" if i.carrier else "up, no carrier (no link: cable or Wi-Fi)")
            out(f"  {i.name:<12} {i.address or '(no IPv4 address)':<16} {state}, {kind}")
    if not lan:
        out("  no network interface besides loopback has a link and an IPv4 address")
    out(f"ROS_DOMAIN_ID: {domain}")
    out(f"Discovery: {env.describe()}")
    out(f"DDS profile: {os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE', '(Fast DDS defaults)')}")
    asked = host_network.profile_buffer_sizes(os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"]) if multi_host else {}
    caps = host_network.kernel_buffer_caps()
    out(
        "UDP socket buffer caps (kernel): "
        + ", ".join(f"{d} {caps[d] if caps[d] is not None else 'unknown'} bytes" for d in host_network.CAPS)
        + (f"; the profile asks {max(asked.values())} bytes" if asked else "")
    )
    buffers = host_network.buffer_warning(asked, caps) if asked else None
    if buffers:
        out("  " + buffers)

    if over_internet:
        unreachable = _wan_report(out)
        if unreachable is not None:
            out("The game is NOT seen from this host.")
            out(f"  - {unreachable}")
            return EXIT_NOT_SEEN
    listening = _Listening([i.address for i in lan if i.multicast]) if multi_host and lan else None
    # Over the internet the game's host shows one node, its gateway, which answers for the game.
    game_name = wan.GATEWAY_NODE if over_internet else topics.GAME_NODE
    try:
        nodes, catchwater, times, answer, state = _look(args.wait, game_name)
        heard = listening.heard() if listening is not None else {}
    finally:
        if listening is not None:
            listening.close()

    me = next((n for n in nodes if n.name == NODE_NAME), None)
    nodes = [n for n in nodes if n.name != NODE_NAME]
    game = next((n for n in nodes if n.name == game_name), None)
    out(f"Nodes on domain {domain}: {len(nodes)}")
    for n in nodes:
        # Over the internet the one node seen is the gateway, on the host given to --wan (its participant
        # prefix is fixed, so the prefix says nothing about its host).
        where = f"the game's host {os.environ[wan.WAN_VARIABLE]}" if over_internet else _host_of(n, heard, mine, me)
        out(f"  {n.namespace.rstrip('/')}/{n.name:<20} on {where}")
    out(f"Catchwater topics: {len(catchwater)}")
    for topic, (pubs, subs) in sorted(catchwater.items()):
        out(f"  {topic:<28} published by {', '.join(pubs) or 'nobody'}; read by {', '.join(subs) or 'nobody'}")
    if times:
        out(
            f"Round trip to the game: {statistics.median(times):.1f} ms (median of {len(times)} join requests "
            f"with an empty name, which the game refuses at once: {answer!r})"
        )
    elif game is not None:
        out("Round trip to the game: no answer to a join request")
    if game is not None:
        out(f"Game: {game_line(state, time.time())}")
    others = sorted({p.domain for p in heard.values() if p.domain != domain})
    if game is not None and times:
        out("The game is seen and answers: you can join it from this host.")
        return EXIT_SEEN
    out("The game is NOT seen from this host." if game is None else "The game is seen but does not answer.")
    if over_internet:
        out(f"  - the port answers but {'the gateway is not seen' if game is None else 'the game does not answer'}"
            ": is the game itself running on that host (its log), on ROS_DOMAIN_ID "
            f"{domain} there too? This host's DDS profile: {os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE')}")  # fmt: skip
        return EXIT_NOT_SEEN
    for line in advice(multi_host, mode, domain, others, bool(lan), nodes, game is not None, heard, mine):
        out(f"  - {line}")
    return EXIT_NOT_SEEN


def game_line(state, now_s: float) -> str:
    """The game's phase in words from its signed GameState (the lobby: who sits, what the start waits for)."""
    if state is None:
        return "no signed GameState received (is game.pub in this host's key directory? docs/security.md)"
    phase = Phase(state.phase)
    if phase is Phase.LOBBY:
        return lobby_line(state, now_s)
    names = {p.id: p.name for p in state.players}
    if phase is Phase.OVER:
        return f"over: {state.result}"
    return f"{phase.name.lower()}, turn {state.turn}, {names.get(state.current_player, 'nobody')} to play"


def _look(wait_s: float, game_name: str = topics.GAME_NODE):
    """Join the domain; wait up to ``wait_s`` for the game (the node ``game_name``); then the graph and the
    round-trip."""

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(NODE_NAME, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    gate = Gate(lambda text: None)
    states: list = []
    node.create_subscription(
        GameState, topics.GAME_STATE, lambda m: gate.admit(topics.GAME_STATE, m) and states.append(m),
        qos.reader(topics.GAME_STATE),
    )  # fmt: skip
    try:
        deadline = time.monotonic() + wait_s
        settle = None
        while time.monotonic() < (settle or deadline):
            executor.spin_once(timeout_sec=0.05)
            if settle is None and any(n == game_name for n, _ in node.get_node_names_and_namespaces()):
                settle = time.monotonic() + SETTLE_S
        nodes, catchwater = _graph(node)
        times, answer = _ping(node, executor) if settle is not None else ([], None)
        return nodes, catchwater, times, answer, (states[-1] if states else None)
    finally:
        executor.shutdown(timeout_sec=1)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def advice(multi_host, mode, domain, others, has_lan, nodes, game_seen, heard, mine) -> list[str]:
    """What to do, most likely cause first."""
    lines: list[str] = []
    low, high = rtps.discovery_port(domain), rtps.discovery_port(domain) + rtps.DOMAIN_GAIN - 1
    firewall = f"a firewall on either host may drop UDP ports {low}-{high} (DDS on domain {domain}): allow them"
    if game_seen:
        lines.append(f"the game's discovery reaches this host but its answers do not: {firewall}")
        lines.append("or the game is overloaded: look at its log")
        return lines
    if others:
        ids = ", ".join(str(d) for d in others)
        lines.append(
            f"ROS 2 participants announce on domain {ids}, not on yours ({domain}): the game probably runs with "
            f"another ROS_DOMAIN_ID; use the same one everywhere (--domain N, or export ROS_DOMAIN_ID=N)"
        )
    if not multi_host:
        lines.append(
            "this host uses the loopback profile and sees this machine only: if the game runs on another machine, "
            "add --multi-host (and the game must be started with --multi-host too)"
        )
        lines.append("if the game runs on this machine: is `catchwater up` running, with the same ROS_DOMAIN_ID?")
        return lines
    if not has_lan:
        lines.append(
            "this host has no network link besides loopback: check its cable or Wi-Fi and connect it to the game's network"
        )
    if nodes:
        lines.append("other nodes are visible but no game node: is `catchwater up` running on the game's host?")
    else:
        lines.append("is the game running (catchwater up --multi-host on its host), on the same ROS_DOMAIN_ID?")
    if mode == env.MULTICAST:
        remote = [p for p in heard.values() if not p.addresses & mine]
        if not remote:
            lines.append(
                "nothing from another host reached this one by multicast: the network may drop multicast (Wi-Fi "
                "client isolation, cloud networks, some switches): then use --peers GAME_HOST,OTHER_HOST on every "
                "host, or a discovery server (catchwater up --discovery-server on the game's host, "
                "--discovery-server GAME_HOST everywhere else)"
            )
    elif mode == env.PEERS:
        lines.append(
            f"with static peers ({os.environ.get(env.STATIC_PEERS, '').replace(';', ', ')}), every host must list "
            "the others and the game must be started with --peers too: check those addresses"
        )
    elif mode == env.SERVER:
        lines.append(
            f"is the discovery server running at {os.environ.get(env.DISCOVERY_SERVER)} (catchwater up "
            "--discovery-server on the game's host), and can this host reach it?"
        )
    lines.append(firewall)
    return lines
