"""The game host's gateway to the internet: one TCP port, and only what the players' screens need.

``catchwater up --wan PORT`` starts it beside the game. Two processes, joined by a pipe, because one
process has one Fast DDS profile:

- the *inner* half (this module's ``main``, a node like the others, on the host's loopback domain)
  subscribes to what goes out and publishes what comes in, and starts
- the *outer* half (``main_outer``): the only participant of the internet side, a Fast DDS discovery
  server listening on ``PORT`` over TCP (catchwater_msgs_py/wan.py); the players' processes connect out to
  it, so nothing is opened at a player's home, and every byte between the game and the internet passes
  this one port.

Messages cross the pipe serialised, as DDS carried them: the game's signatures and the commands' MACs are
untouched, and every receiver checks them as on a LAN. What crosses is chosen by direction:

- out (host → internet): World, GameState, RainControl, CommandResult, Cursors, Flows, Scores, SimStats,
  and the particle clouds at most ``particle_rate_hz`` (a spectator's viewer; players do not subscribe to
  them, so DDS sends them nothing);
- in (internet → host): PlayerCommand (a size check and a rate budget here; the game checks the MAC) and
  the join service (forwarded to the game's own, answered with its answer).

Nothing published on the internet side as World, Scores and the rest ever reaches the host's domain: a
remote impostor can only speak to other remote clients, which check the signatures as they always do.
"""

from __future__ import annotations

import os
import queue
import signal
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import rclpy
from catchwater_msgs.msg import (
    CommandResult,
    Cursors,
    FlowState,
    GameState,
    PlayerCommand,
    RainControl,
    Scores,
    SimStats,
    World,
)
from catchwater_msgs.srv import JoinGame
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import PointCloud2

from catchwater_msgs_py import env as cw_env
from catchwater_msgs_py import host_network, node_main, qos, topics
from catchwater_msgs_py import wan as cw_wan
from catchwater_msgs_py.parent_death import on_parent_death
from catchwater_trust import command_cdr, signing, wan_tls
from catchwater_trust.budget import TokenBucket
from catchwater_trust.gate import RateLimitedWarnings

NODE_NAME = cw_wan.GATEWAY_NODE
#: Host → internet, by channel number (the index).
OUTWARD: tuple[tuple[str, type], ...] = (
    (topics.WORLD, World),
    (topics.GAME_STATE, GameState),
    (topics.RAIN, RainControl),
    (topics.COMMAND_RESULT, CommandResult),
    (topics.CURSORS, Cursors),
    (topics.FLOWS, FlowState),
    (topics.SCORES, Scores),
    (topics.SIM_STATS, SimStats),
    (topics.PARTICLES, PointCloud2),
)
COMMAND_CHANNEL = 100
JOIN_REQUEST, JOIN_REPLY = 101, 102
#: Streams: a frame not yet written when a newer one comes is dropped (the others queue).
_STREAMS = frozenset(i for i, (t, _m) in enumerate(OUTWARD) if qos.for_topic(t) is qos.STREAM)
_PARTICLES = next(i for i, (t, _m) in enumerate(OUTWARD) if t == topics.PARTICLES)
#: Frame header on the pipe: channel, request id (joins; 0 otherwise), payload length.
_HEADER = struct.Struct("<BII")
#: The largest frame either half accepts from the pipe (a cloud of 400 000 points at 40 bytes).
MAX_FRAME_BYTES = 16 << 20
#: A command is a few hundred bytes; anything much larger is not one.
MAX_COMMAND_BYTES = 1024
MAX_JOIN_BYTES = 512
#: Commands in from the internet, all players together (the game's own budget is per player and per key):
#: a flood beyond this is dropped here, before it costs the host's domain anything.
COMMAND_RATE, COMMAND_BURST = 400.0, 800.0
JOIN_RATE, JOIN_BURST = 10.0, 20.0
#: How long a join waits for the game's answer before the caller is told nothing (its client retries).
JOIN_TIMEOUT_S = 10.0
DEFAULT_PARTICLE_RATE_HZ = 2.0
OUTER_FLAG = "--outer"
#: A publish on the internet side that takes longer than this is said (rate-limited) in the log.
SLOW_PUBLISH_S = 0.2


def admissible_command(raw: bytes) -> bool:
    """Whether ``raw``, from the internet, may go on to the host's domain: a command's size and layout (the
    game then checks its MAC, as for any command)."""
    return len(raw) <= MAX_COMMAND_BYTES and command_cdr.parse(raw) is not None


class FramePipe:
    """Frames over a pair of pipes: ``send`` queues (a writer thread writes), ``frames`` reads (blocking)."""

    def __init__(self, reader: BinaryIO, writer: BinaryIO, on_closed: Callable[[], None]):
        self._reader, self._writer, self._on_closed = reader, writer, on_closed
        self._queue: queue.Queue[tuple[int, int, bytes] | None] = queue.Queue()
        #: The newest frame of each stream not yet written (a newer one replaces it).
        self._latest: dict[int, tuple[int, int, bytes]] = {}
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._write, name="wan-pipe-writer", daemon=True)
        self._thread.start()

    def send(self, channel: int, payload: bytes, request: int = 0, *, stream: bool = False) -> None:
        if stream:
            with self._lock:
                fresh = channel not in self._latest
                self._latest[channel] = (channel, request, payload)
            if fresh:
                self._queue.put((channel, -1, b""))  # a marker: write that stream's newest frame
            return
        self._queue.put((channel, request, payload))

    def close(self) -> None:
        self._queue.put(None)

    def _write(self) -> None:
        try:
            while (item := self._queue.get()) is not None:
                channel, request, payload = item
                if request == -1:
                    with self._lock:
                        channel, request, payload = self._latest.pop(channel)
                self._writer.write(_HEADER.pack(channel, request, len(payload)) + payload)
                self._writer.flush()
        except (BrokenPipeError, OSError, ValueError):
            self._on_closed()

    def frames(self):
        """(channel, request, payload) until the other half closes its end."""
        while True:
            head = self._reader.read(_HEADER.size)
            if len(head) < _HEADER.size:
                return
            channel, request, length = _HEADER.unpack(head)
            if length > MAX_FRAME_BYTES:
                raise ValueError(f"a frame of {length} bytes on channel {channel}: the other half is not ours")
            payload = self._reader.read(length)
            if len(payload) < length:
                return
            yield channel, request, payload


# --- the inner half: on the host's domain ---------------------------------------------------------------


class InnerGateway(Node):
    """Subscribes to the outward topics and hands them to the outer half; publishes what it hands back."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        port = cw_wan.parse_port(self.declare_parameter("port", 7411).value)
        public = self.declare_parameter("public_address", "").value or None
        rate = float(self.declare_parameter("particle_rate_hz", DEFAULT_PARTICLE_RATE_HZ).value)
        self._particle_period = 1.0 / rate if rate > 0 else float("inf")
        self._closing = False
        self._last_particles = -float("inf")
        outer_env = outer_environment(port, public, wan_tls.ensure_server_certificate(signing.key_dir()))
        self._outer = subprocess.Popen(
            [sys.executable, "-m", "catchwater_game.ops.wan_gateway", OUTER_FLAG],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=outer_env,
            preexec_fn=on_parent_death(signal.SIGTERM),
        )
        self._pipe = FramePipe(self._outer.stdout, self._outer.stdin, self._outer_gone)
        self._commands = self.create_publisher(PlayerCommand, topics.COMMAND, qos.for_topic(topics.COMMAND))
        self._join = self.create_client(JoinGame, topics.JOIN)
        for channel, (topic, msg_type) in enumerate(OUTWARD):
            self.create_subscription(
                msg_type, topic, lambda raw, c=channel: self._out(c, raw), qos.reader(topic), raw=True
            )
        threading.Thread(target=self._read, name="wan-inner-reader", daemon=True).start()
        asked = host_network.profile_buffer_sizes(outer_env["FASTRTPS_DEFAULT_PROFILES_FILE"])
        short = host_network.buffer_warning(asked, what=host_network.WAN_SHORT)
        if short:
            self.get_logger().warning(short)
        where = f"{public}:{port}" if public else f"THIS_HOST:{port}"
        self.get_logger().info(f"internet gateway on TCP port {port}; players join with --wan {where}")

    def _out(self, channel: int, raw: bytes) -> None:
        if channel == _PARTICLES:
            now = time.monotonic()
            if now - self._last_particles < self._particle_period:
                return
            self._last_particles = now
        self._pipe.send(channel, raw, stream=channel in _STREAMS)

    def _read(self) -> None:
        try:
            for channel, request, payload in self._pipe.frames():
                if channel == COMMAND_CHANNEL:
                    self._commands.publish(payload)
                elif channel == JOIN_REQUEST:
                    self._forward_join(request, payload)
        except ValueError as exc:
            self.get_logger().error(str(exc))
        self._outer_gone()

    def _forward_join(self, request: int, payload: bytes) -> None:
        try:
            msg = deserialize_message(payload, JoinGame.Request)
        except Exception:  # noqa: BLE001 - the outer half checked it; a failure here is answered by silence
            return
        if not self._join.service_is_ready():
            return  # the game is not up: no answer, the client retries
        future = self._join.call_async(msg)
        future.add_done_callback(
            lambda f: f.result() is not None and self._pipe.send(JOIN_REPLY, serialize_message(f.result()), request)
        )

    def _outer_gone(self) -> None:
        """Without its outer half the gateway is nothing: exit, and the launcher starts it again."""
        if self._closing:
            return
        if self._outer.poll() is None:
            self._outer.terminate()
        self.get_logger().error("the gateway's outer half is gone; exiting (the launcher starts it again)")
        os._exit(1)

    def destroy_node(self) -> None:
        self._closing = True
        self._pipe.close()
        if self._outer.poll() is None:
            self._outer.terminate()
            try:
                self._outer.wait(5)
            except subprocess.TimeoutExpired:
                self._outer.kill()
        super().destroy_node()


def outer_environment(port: int, public_address: str | None, tls: tuple[Path, Path]) -> dict[str, str]:
    """The outer half's environment: the WAN server profile (TLS with ``tls``, the host's certificate and
    key), no other discovery setting."""
    env = {k: v for k, v in os.environ.items() if k not in (*cw_env.DISCOVERY_VARIABLES, cw_wan.WAN_VARIABLE)}
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(cw_wan.server_profile_file(port, tls, public_address))
    env["CATCHWATER_OWNS_PROFILE"] = "0"
    env[cw_env.PROFILE_VARIABLE] = cw_wan.PROFILE_NAME
    env[cw_env.DISCOVERY_RANGE] = "SUBNET"  # LOCALHOST would add a UDP transport; TCP is all it speaks
    env.update(cw_wan.PUBLICATION_MODE)
    return env


# --- the outer half: the internet side ------------------------------------------------------------------


class OuterGateway(Node):
    """Publishes what the inner half hands it; takes commands and joins from the internet, checked."""

    def __init__(self, pipe_in: BinaryIO, pipe_out: BinaryIO) -> None:
        super().__init__(NODE_NAME)
        self._warn = RateLimitedWarnings(lambda text: self.get_logger().warning(text))
        self._pipe = FramePipe(pipe_in, pipe_out, self._inner_gone)
        self._publishers = [self.create_publisher(m, t, qos.for_topic(t)) for t, m in OUTWARD]
        self._command_budget = TokenBucket(COMMAND_RATE, COMMAND_BURST)
        self._join_budget = TokenBucket(JOIN_RATE, JOIN_BURST)
        self._pending: dict[int, tuple[threading.Event, list]] = {}
        self._next_request = 1
        self._lock = threading.Lock()
        self.create_subscription(PlayerCommand, topics.COMMAND, self._command, qos.for_topic(topics.COMMAND), raw=True)
        service = self.create_service(JoinGame, topics.JOIN, self._on_join, callback_group=ReentrantCallbackGroup())
        # A join the game did not answer gets no answer here either (the client sends it again): rclpy would
        # send whatever the callback returns, so None is kept from it.
        send = service.send_response
        service.send_response = lambda response, header: None if response is None else send(response, header)
        threading.Thread(target=self._read, name="wan-outer-reader", daemon=True).start()

    def _command(self, raw: bytes) -> None:
        if not admissible_command(raw):
            self._warn.warn("bad", f"dropped a message on {topics.COMMAND} that is not a command ({len(raw)} bytes)")
            return
        if not self._command_budget.take():
            self._warn.warn("flood", f"commands from the internet beyond {COMMAND_RATE:.0f}/s: dropped")
            return
        self._pipe.send(COMMAND_CHANNEL, raw)

    def _on_join(self, request, _response):
        """The game's answer to ``request``, or None (no answer) when it is dropped here or the game is silent."""
        payload = serialize_message(request)
        if len(payload) > MAX_JOIN_BYTES or not self._join_budget.take():
            self._warn.warn("join", "a join from the internet dropped (too large, or beyond the join budget)")
            return None
        with self._lock:
            number = self._next_request
            self._next_request += 1
            done = threading.Event()
            self._pending[number] = (done, [])
        self._pipe.send(JOIN_REQUEST, payload, number)
        answered = done.wait(JOIN_TIMEOUT_S)
        with self._lock:
            _event, box = self._pending.pop(number)
        return box[0] if answered and box else None

    def _read(self) -> None:
        try:
            for channel, request, payload in self._pipe.frames():
                if channel < len(self._publishers):
                    began = time.monotonic()
                    self._publishers[channel].publish(payload)
                    took = time.monotonic() - began
                    if took > SLOW_PUBLISH_S:
                        self._warn.warn("slow", f"publishing {OUTWARD[channel][0]} to the internet took {took:.1f} s")
                elif channel == JOIN_REPLY:
                    with self._lock:
                        pending = self._pending.get(request)
                    if pending is not None:
                        pending[1].append(deserialize_message(payload, JoinGame.Response))
                        pending[0].set()
        except ValueError as exc:
            self.get_logger().error(str(exc))
        self._inner_gone()

    def _inner_gone(self) -> None:
        os._exit(0)


def main_outer() -> int:
    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # nothing but frames on the pipe
    rclpy.init()
    executor = MultiThreadedExecutor(num_threads=4)
    node = OuterGateway(stdin, stdout)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown(timeout_sec=2)
        node.destroy_node()
        rclpy.try_shutdown()
        sys.stderr.flush()
        # Not the interpreter's own exit: the pipe's reader thread is blocked in a read of stdin, and
        # finalising under it aborts the process ("could not acquire lock for stdin").
        os._exit(0)


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv if argv is None else argv)
    if OUTER_FLAG in args:
        return main_outer()
    return node_main.run(InnerGateway, NODE_NAME, config_errors=(cw_wan.WanAddressError, ValueError), argv=args)


if __name__ == "__main__":
    sys.exit(main())
