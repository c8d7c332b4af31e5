"""The one client interface that keyboard players and bots share.

A :class:`GameClient` is one player's connection to the game server: it joins
(X25519 key agreement, docs/architecture.md), signs every command it sends with the
derived player key and a strictly increasing ``seq``, and keeps the latest
World, GameState, Cursors, Scores and FlowState, plus the server's answer to
each of its commands. Its ROS node spins on a background thread on a private
context, so the caller's thread (a curses loop, a bot's turn loop, a test)
only reads snapshots and waits on :meth:`GameClient.wait_for`.

The private key is kept on disk, one file per player name under the state
directory (:func:`default_state_dir`), so a client that restarts and joins
with the same name and key gets its seat back. A client that never joins is
a plain watcher (the demo's progress display is one).

``seq`` starts at the wall clock in nanoseconds and rises by at least one per
command: a restarted client's numbers are then above every number it sent
before, which the server requires, without a counter file written per command.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import rclpy
from catchwater_msgs.msg import CommandResult, Cursors, FlowState, GameState, PlayerCommand, Scores, World
from catchwater_msgs.srv import JoinGame
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, ShutdownException, SingleThreadedExecutor

from catchwater_model import world as world_core
from catchwater_model.parts import by_code, by_name
from catchwater_msgs_py import qos, topics
from catchwater_msgs_py.codes import NO_SEAT, CommandKind, JoinCode, Phase, ResultCode
from catchwater_trust import auth, signing
from catchwater_trust.gate import Gate
from catchwater_trust.wire import NAME_PATTERN

#: Where player keys live unless a state directory is given.
STATE_DIR_VARIABLE = "CATCHWATER_STATE_DIR"
KEY_FILE_SUFFIX = ".key"
#: Owner read/write only: the private key is the player's identity.
KEY_FILE_MODE = 0o600

#: Seconds to wait for the game server's join service, and for its answer to a command.
JOIN_TIMEOUT_S = 30.0
#: A join request still unanswered after this long is sent again (the answer may have been lost, see join).
JOIN_RESEND_S = 5.0
RESULT_TIMEOUT_S = 10.0
#: A command still unanswered after this long is sent again, same seq, stamped later and signed anew, while the
#: server is matched: a command (or its answer) written while a link was down past the DDS lease is gone, and
#: the server answers such a resend of a seq it has seen with its first answer. Commands kept: the latest this many.
RESEND_S = 1.0
#: A joined client sends a signed HEARTBEAT this often: the game knows a player is there from what only
#: their key can sign, never from the ROS graph (docs/rules.md, away players). Never answered.
HEARTBEAT_S = 0.5
UNANSWERED_KEPT = 256
#: Seconds between checks of DDS matching (no message announces a match).
MATCH_POLL_S = 0.02
#: Seconds the spin thread may take to stop when the client closes.
SHUTDOWN_TIMEOUT_S = 5.0
#: How long close() waits for the game to acknowledge the commands already sent (a dead game never does).
LAST_COMMANDS_ACK_S = 2.0


class ClientError(RuntimeError):
    """The client cannot do what was asked (not joined, bad name, no answer in time)."""


class JoinRefused(ClientError):
    """The server refused the join; ``code`` is a :class:`JoinCode`."""

    def __init__(self, code: int, reason: str):
        super().__init__(f"join refused ({_code_name(JoinCode, code)}): {reason}")
        self.code = code
        self.reason = reason


def _code_name(enum, code: int) -> str:
    try:
        return enum(code).name
    except ValueError:
        return str(code)


def check_name(name: str) -> str:
    """``name`` if it is a valid player name, else a ClientError saying what a name may hold."""
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise ClientError(f"player name must be 1-32 letters, digits, '_' or '-', got {name!r}")
    return name


def default_state_dir() -> Path:
    """``$CATCHWATER_STATE_DIR``, else ``$XDG_STATE_HOME/catchwater``, else ``~/.local/state/catchwater``."""
    if os.environ.get(STATE_DIR_VARIABLE):
        return Path(os.environ[STATE_DIR_VARIABLE])
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "catchwater"


class KeyStore:
    """Private keys per player name, so a rejoin with the same name and key gets the seat back."""

    def __init__(self, directory: Path | str | None = None):
        self.directory = Path(directory) if directory is not None else default_state_dir()

    def path(self, name: str) -> Path:
        return self.directory / "players" / f"{check_name(name)}{KEY_FILE_SUFFIX}"

    def load_or_create(self, name: str) -> auth.KeyPair:
        """The stored key pair of ``name``, or a new one written to disk first (mode 0600)."""
        path = self.path(name)
        if path.exists():
            try:
                return auth.KeyPair.from_private_bytes(bytes.fromhex(path.read_text().strip()))
            except ValueError as exc:
                raise ClientError(f"player key file {path} is corrupt ({exc}); delete it to start afresh") from None
        keypair = auth.KeyPair()
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, KEY_FILE_MODE)
        with os.fdopen(fd, "w") as f:
            f.write(keypair.private_bytes().hex() + "\n")
        os.replace(tmp, path)
        return keypair


@dataclass(frozen=True)
class Seat:
    """What the server gave this client at join (the zone as it was then: :meth:`GameClient.zones` is current)."""

    player_id: int
    seat: int
    zone: world_core.Zone
    spectator: bool


def zone_from_msg(msg) -> world_core.Zone:
    return world_core.Zone(
        int(msg.owner), (int(msg.min_cell[0]), int(msg.min_cell[1])), (int(msg.max_cell[0]), int(msg.max_cell[1]))
    )


def world_from_msg(msg) -> world_core.World:
    """The pure :class:`~catchwater_model.world.World` a World message describes (links recomputed)."""
    size = tuple(int(v) for v in msg.size)
    parts = [
        world_core.PlacedPart(
            int(p.id), by_code(p.type), tuple(int(v) for v in p.cell), int(p.orientation), int(p.owner)
        )
        for p in msg.parts
    ]
    world = world_core.World.from_parts(size, parts)
    world.revision = int(msg.revision)
    return world


def node_name_for(name: str, prefix: str) -> str:
    """A valid ROS node name for player ``name`` (node names allow no '-')."""
    return f"{prefix}_{check_name(name).replace('-', '_')}"


class GameClient:
    """One player's connection: join, signed commands, and the latest game state (see the module docstring)."""

    def __init__(
        self,
        name: str,
        *,
        spectator: bool = False,
        state_dir: Path | str | None = None,
        node_prefix: str = "player",
    ):

        self.name = check_name(name)
        self.spectator = spectator
        self.keys = KeyStore(state_dir)
        self._key: bytes | None = None
        self.seat: Seat | None = None
        self._seq = 0
        self._send_lock = threading.Lock()
        self._changed = threading.Condition()
        self._results: dict[int, object] = {}
        self._closing = False
        self._unanswered: dict[int, object] = {}
        self._last_rejection = None
        self._latest: dict[str, object] = {}
        self._listeners: dict[str, list[Callable[[object], None]]] = {}
        self._updates = 0
        self._stopped = threading.Event()

        self._rclpy = rclpy
        self._msg_command = PlayerCommand
        self._srv_join = JoinGame
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(node_name_for(name, node_prefix), context=self.context)
        #: Only the game's and the sim's signed, well-formed, fresh state is kept (docs/security.md).
        self.gate = Gate(lambda text: self.node.get_logger().warning(text))
        self._commands = self.node.create_publisher(PlayerCommand, topics.COMMAND, qos.for_topic(topics.COMMAND))
        self._result_sub = self.node.create_subscription(
            CommandResult, topics.COMMAND_RESULT, self._on_result, qos.for_topic(topics.COMMAND_RESULT)
        )
        for msg_type, topic in (
            (World, topics.WORLD),
            (GameState, topics.GAME_STATE),
            (Cursors, topics.CURSORS),
            (Scores, topics.SCORES),
            (FlowState, topics.FLOWS),
        ):
            self.watch(topic, msg_type)
        self._join_client = self.node.create_client(JoinGame, topics.JOIN)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._heartbeat_timer = self.node.create_timer(HEARTBEAT_S, self._heartbeat)
        self._thread = threading.Thread(target=self._spin, name=f"spin-{self.name}", daemon=True)
        self._thread.start()

    # --- plumbing ----------------------------------------------------------

    def watch(self, topic: str, msg_type) -> None:
        """Also keep the latest message of ``topic`` (read it with :meth:`latest`)."""
        self.node.create_subscription(msg_type, topic, self._keeper(topic), qos.reader(topic))

    def listen(self, topic: str, callback: Callable[[object], None]) -> None:
        """Also pass every message of the watched ``topic`` to ``callback``, under the client's lock and
        before :meth:`wait_for` re-checks its predicate, so a predicate may read what the callback keeps."""
        with self._changed:
            self._listeners.setdefault(topic, []).append(callback)

    def _spin(self) -> None:

        try:
            self._executor.spin()
        except (ExternalShutdownException, ShutdownException):
            pass
        except Exception:  # noqa: BLE001 - the context went away under a wait (a close racing the spin)
            if not self._closing:
                raise
        finally:
            # rclpy's SIGINT/SIGTERM handler shuts the context down: wake every waiter so the caller can stop.
            with self._changed:
                self._stopped.set()
                self._changed.notify_all()

    @property
    def stopped(self) -> bool:
        """True once the client's ROS context has shut down (Ctrl-C, SIGTERM or :meth:`close`)."""
        return self._stopped.is_set()

    def _keeper(self, topic: str) -> Callable[[object], None]:
        def keep(msg) -> None:
            if not self.gate.admit(topic, msg):
                return
            with self._changed:
                self._latest[topic] = msg
                for callback in self._listeners.get(topic, ()):
                    callback(msg)
                self._updates += 1
                self._changed.notify_all()

        return keep

    def _on_result(self, msg) -> None:
        if self.seat is None or msg.player != self.seat.player_id:
            return
        if not self.gate.admit(topics.COMMAND_RESULT, msg):
            return
        with self._changed:
            held = self._results.get(int(msg.seq))
            if held is not None and held.accepted and not msg.accepted:
                return  # an answer to a replay of this command: the command itself was accepted
            self._results[int(msg.seq)] = msg
            self._unanswered.pop(int(msg.seq), None)
            if not msg.accepted:
                self._last_rejection = msg
            self._updates += 1
            self._changed.notify_all()

    def wait_for(self, predicate: Callable[[], object], timeout: float | None = None) -> object:
        """Block until ``predicate()`` is truthy (re-checked on every message), ``timeout`` s pass or the
        client stops; the predicate's last value."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._changed:
            while True:
                value = predicate()
                if value or self._stopped.is_set():
                    return value
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return value
                self._changed.wait(remaining)

    def close(self) -> None:
        """Stop spinning and release the node; the seat stays the player's for a rejoin. The spin thread
        ends before the node and the context go (docs: a node destroyed in use can hang)."""
        self._closing = True
        # The writer's unacknowledged commands go with it: a command sent just before close() and not yet
        # answered (a script's one command) would be lost to a game that is slow to read it.
        if self.context.ok() and self._unanswered:
            self._commands.wait_for_all_acked(Duration(seconds=LAST_COMMANDS_ACK_S))
        self._executor.shutdown(timeout_sec=SHUTDOWN_TIMEOUT_S)
        self._thread.join(timeout=SHUTDOWN_TIMEOUT_S)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> GameClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- joining -----------------------------------------------------------

    def join(self, timeout: float = JOIN_TIMEOUT_S) -> Seat:
        """Take a seat (or watch); raises JoinRefused with the server's code, or ClientError on no answer."""
        deadline = time.monotonic() + timeout
        if not self._join_client.wait_for_service(timeout_sec=timeout):
            raise ClientError(
                f"no game server answers {topics.JOIN} after {timeout:.0f} s (is `catchwater up` running?)"
            )
        keypair = self.keys.load_or_create(self.name)
        request = self._srv_join.Request(
            name=self.name, spectator=self.spectator, client_public_key=list(keypair.public)
        )
        # Sent again every JOIN_RESEND_S until answered: a service's answer is lost when the server has not yet
        # discovered this client's reply reader (DDS discovery is not done when wait_for_service returns). A
        # second request of a join already taken is a rejoin with the same key: the same seat, no new player.
        done = threading.Event()
        futures = []
        while not done.is_set():
            left = deadline - time.monotonic()
            if left <= 0:
                raise ClientError(f"the game server did not answer the join within {timeout:.0f} s")
            futures.append(self._join_client.call_async(request))
            futures[-1].add_done_callback(lambda _f: done.set())
            done.wait(min(JOIN_RESEND_S, left))
        reply = next(f.result() for f in futures if f.done())
        pinned = signing.pinned_server_key()
        if pinned is not None and bytes(bytearray(reply.server_public_key)) != pinned:
            # Anyone can offer a JoinGame service: an answer with another key is not the game's.
            raise ClientError(f"the join was answered with a server key that is not the game's ({signing.key_dir()})")
        if not reply.accepted:
            raise JoinRefused(reply.code, reply.reason)
        try:
            self._key = keypair.derive(bytes(reply.server_public_key), self.name)
        except ValueError as exc:
            raise ClientError(f"the server's public key is unusable: {exc}") from None
        self.seat = Seat(int(reply.player_id), int(reply.seat), zone_from_msg(reply.zone), self.spectator)
        if not self.wait_connected(max(0.0, deadline - time.monotonic())):
            raise ClientError("joined, but the server's command topics did not match in time")
        return self.seat

    def connected(self) -> bool:
        """Whether the server's command subscription and result publisher are matched (a command would arrive)."""
        if self.stopped:
            return False
        return self._commands.get_subscription_count() >= 1 and self._result_sub.get_publisher_count() >= 1

    def wait_connected(self, timeout: float) -> bool:
        """Wait until :meth:`connected` (e.g. after the server restarted): commands sent before are lost."""
        deadline = time.monotonic() + timeout
        while not self.connected():
            if time.monotonic() > deadline or self.stopped:
                return False
            with self._changed:
                self._changed.wait(MATCH_POLL_S)
        return True

    # --- commands ----------------------------------------------------------

    def _next_seq(self) -> int:
        self._seq = max(self._seq + 1, time.time_ns())
        return self._seq

    def send(
        self,
        kind: CommandKind,
        *,
        part_type: int = 0,
        delta: Sequence[int] = (0, 0, 0),
        axis: int = 0,
        turns: int = 0,
        cell: Sequence[int] = (0, 0, 0),
        orientation: int = 0,
    ) -> int:
        """Sign and publish one command; its ``seq`` (the server's answer comes as :meth:`result`)."""
        if self.seat is None or self._key is None:
            raise ClientError("join the game before sending commands")
        if self.stopped:
            raise ClientError("the client has stopped")
        with self._send_lock:
            cmd = self._signed(kind, part_type, delta, axis, turns, cell, orientation)
            with self._changed:
                self._unanswered[cmd.seq] = cmd
                if len(self._unanswered) > UNANSWERED_KEPT:
                    del self._unanswered[next(iter(self._unanswered))]
            self._commands.publish(cmd)
            return cmd.seq

    def _signed(self, kind, part_type=0, delta=(0, 0, 0), axis=0, turns=0, cell=(0, 0, 0), orientation=0):
        """A new command, next seq, stamped now and signed with this player's key (under _send_lock)."""
        cmd = self._msg_command()
        cmd.header.stamp = self.node.get_clock().now().to_msg()
        cmd.header.frame_id = topics.WORLD_FRAME
        cmd.player = self.seat.player_id
        cmd.seq = self._next_seq()
        cmd.kind = int(kind)
        cmd.part_type = int(part_type)
        cmd.delta = [int(v) for v in delta]
        cmd.axis = int(axis)
        cmd.turns = int(turns)
        cmd.cell = [int(v) for v in cell]
        cmd.orientation = int(orientation)
        auth.sign(cmd, self._key)
        return cmd

    def _heartbeat(self) -> None:
        """Tell the game this player is here (a timer of the spin thread; nothing once left or closed)."""
        if self.seat is None or self._key is None or self.stopped or self._closing:
            return
        with self._send_lock:
            self._commands.publish(self._signed(CommandKind.HEARTBEAT))

    def request(self, kind: CommandKind, timeout: float = RESULT_TIMEOUT_S, **fields):
        """Send a command and wait for the server's CommandResult; raises ClientError when none comes."""
        return self.wait_result(self.send(kind, **fields), timeout)

    def result(self, seq: int):
        with self._changed:
            return self._results.get(seq)

    def results(self) -> dict[int, object]:
        """Every answer the server gave this client so far, by seq."""
        with self._changed:
            return dict(self._results)

    def wait_result(self, seq: int, timeout: float = RESULT_TIMEOUT_S):
        """The server's answer to ``seq``; the command is sent again every RESEND_S while it is unanswered."""
        deadline = time.monotonic() + timeout
        while True:
            got = self.wait_for(lambda: self._results.get(seq), max(0.0, min(RESEND_S, deadline - time.monotonic())))
            if got is not None:
                return got
            if time.monotonic() >= deadline or self.stopped:
                raise ClientError(f"no answer from the game server to command seq {seq} within {timeout:.0f} s")
            with self._changed:
                cmd = self._unanswered.get(seq)
            if cmd is not None and self.connected():
                with self._send_lock:
                    # Stamped now and signed again: the server tells a resend from a replay of the first bytes.
                    cmd.header.stamp = self.node.get_clock().now().to_msg()
                    auth.sign(cmd, self._key)
                    self._commands.publish(cmd)

    def move(self, delta: Sequence[int]) -> int:
        return self.send(CommandKind.MOVE, delta=delta)

    def rotate(self, axis: int, turns: int) -> int:
        return self.send(CommandKind.ROTATE, axis=axis, turns=turns)

    def place(self, part: str, cell: Sequence[int], orientation: int) -> int:
        """The absolute placement bots use; it commits, so it ends the turn when accepted."""
        return self.send(CommandKind.PLACE, part_type=by_name(part).code, cell=cell, orientation=orientation)

    def simple(self, kind: CommandKind) -> int:
        """A command without arguments: TOGGLE_MODE, COMMIT, CANCEL, UNDO, REQUEST_RAIN, LEAVE, PASS."""
        return self.send(kind)

    # --- what the client knows ---------------------------------------------

    def latest(self, topic: str):
        """The last message received on ``topic`` (WORLD, GAME_STATE, CURSORS, SCORES, FLOWS or watched), or None."""
        with self._changed:
            return self._latest.get(topic)

    @property
    def world(self):
        return self.latest(topics.WORLD)

    @property
    def game_state(self):
        return self.latest(topics.GAME_STATE)

    @property
    def cursors(self):
        return self.latest(topics.CURSORS)

    @property
    def scores(self):
        return self.latest(topics.SCORES)

    @property
    def flows(self):
        return self.latest(topics.FLOWS)

    @property
    def updates(self) -> int:
        """Messages received so far (a cheap 'has anything changed' counter for redraws)."""
        with self._changed:
            return self._updates

    @property
    def last_rejection(self):
        """The latest CommandResult that refused one of this client's commands, or None."""
        with self._changed:
            return self._last_rejection

    def my_cursor(self):
        cursors = self.cursors
        if cursors is None or self.seat is None:
            return None
        return next((c for c in cursors.cursors if c.player == self.seat.player_id), None)

    def phase(self) -> Phase | None:
        state = self.game_state
        return None if state is None else Phase(state.phase)

    def is_over(self) -> bool:
        return self.phase() is Phase.OVER

    def is_my_turn(self) -> bool:
        state = self.game_state
        return (
            state is not None
            and self.seat is not None
            and state.phase in (Phase.BUILDING, Phase.RAINING)
            and state.current_player == self.seat.player_id
        )

    def zones(self) -> list[world_core.Zone]:
        """Every seated player's ground zone, from GameState (the seat's zone at join changes as others join)."""
        state = self.game_state
        if state is None:
            return []
        return [zone_from_msg(p.zone) for p in state.players if p.seat != NO_SEAT]

    def player_names(self) -> dict[int, str]:
        state = self.game_state
        return {} if state is None else {int(p.id): p.name for p in state.players}


def describe_result(result) -> str:
    """One line for a CommandResult: 'accepted' or the code and the server's reason."""
    if result.accepted:
        return "accepted"
    return f"{_code_name(ResultCode, result.code)}: {result.reason}"
