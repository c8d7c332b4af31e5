"""The ``game`` node: the single authority over the pipe structure, the players and the turns.

A thin shell around the pure rules (:mod:`catchwater_game.rules.game`): it checks
what the rules cannot — the command's HMAC under the player's key, read from
the raw bytes so that a flood of forgeries costs little, the seq guard
persisted with the journal, the join limits, the sim's signature on Scores
(docs/security.md) — turns messages into actions, journals every accepted
action to SQLite *before* answering (:mod:`catchwater_game.server.journal`), and
publishes the state, signed.
World, GameState and RainControl are latched (transient-local), so a node that
starts or restarts late catches up at once. A seated player whose client has
gone silent — no verified command or heartbeat for AWAY_AFTER_S — is *away*
(``_away``): each Tick names them and the rules pass their turns
(docs/rules.md). Silence is judged only from what the node has read: while it
is behind on its command queue (a flood, or a pause of this process) nobody new
is made away. Only what the player's key signs counts, never the ROS graph. A command sent again with a used seq
but a later stamp, signed anew, is a client's resend of a command whose answer
it missed, and gets its first answer again; a replay of the same bytes is
STALE_SEQ. Killed with -9 and started again
on the same journal, it comes back with the same world, revision, turn,
players and keys; clients carry on without rejoining.

Replay: with ``replay_journal`` set, the node re-applies the recorded joins,
commands and timeouts at their recorded pace (shifted to now) instead of
taking live players, and lets the live simulation's scores decide the end.
"""

from __future__ import annotations

import copy
import math
import os
import sys
import tempfile
import time
from collections import OrderedDict
from pathlib import Path

from catchwater_msgs.msg import CommandResult, Cursors, GameState, PlayerCommand, RainControl, Scores, World
from catchwater_msgs.srv import JoinGame
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from catchwater_game.rules.actions import Command, Join, JoinOutcome, ScoreReport, Tick
from catchwater_game.rules.config import ConfigError, GameConfig
from catchwater_game.rules.game import name_problem
from catchwater_game.server import messages
from catchwater_game.server.journal import Journal, PlayerKeys
from catchwater_msgs_py import node_main, qos, stamps, topics
from catchwater_msgs_py.codes import CommandKind, JoinCode, ResultCode
from catchwater_trust import auth, command_cdr, signing
from catchwater_trust.budget import TokenBucket
from catchwater_trust.gate import Gate, RateLimitedWarnings

#: How often the node ticks the rules (turn timeouts, rain end) and republishes cursors, s.
TICK_PERIOD_S = 0.2
CURSOR_PERIOD_S = 0.5
#: Server key file next to the journal: the X25519 key every player key was derived with.
SERVER_KEY_SUFFIX = ".server-key"
#: Answers to commands that fail authentication (unknown player, bad MAC, malformed before the MAC):
#: at most this many per second overall and per claimed player id; the rest are dropped unanswered,
#: so a flood of forgeries costs the node a MAC check each and nothing more (docs/security.md).
UNAUTHENTICATED_ANSWERS_PER_S = 20.0
UNAUTHENTICATED_ANSWERS_PER_SENDER_PER_S = 5.0
#: How many of those may come at once (a player whose key got lost still hears why a few times).
UNAUTHENTICATED_BURST = 40
UNAUTHENTICATED_BURST_PER_SENDER = 10
#: Answers to verified commands the rules refuse, per player (a seated player's off-turn PLACE, a spectator's
#: anything), and to replays of used seqs (STALE_SEQ, apart): beyond these the command is spent unanswered.
#: Spectators (anyone can join as one) also share one overall budget; seated players have their own only.
REFUSED_ANSWERS_PER_PLAYER_PER_S = 10.0
REFUSED_BURST_PER_PLAYER = 20
REFUSED_ANSWERS_TO_SPECTATORS_PER_S = 50.0
REFUSED_BURST_TO_SPECTATORS = 100
STALE_ANSWERS_PER_PLAYER_PER_S = 5.0
STALE_BURST_PER_PLAYER = 10
#: Refused commands' seqs are written to the journal together, this often, and answered after the write:
#: one sync to disk per period under a flood instead of one per refusal.
REFUSALS_FLUSH_S = 0.025
#: A serialised PlayerCommand is about 150 bytes plus its frame id: anything longer is refused (MALFORMED).
MAX_COMMAND_BYTES = 1024
#: The game's own history of incoming commands: a second of a 1 kHz flood, so that a burst of forgeries
#: (or a pause of this process) does not push a player's command out before the node takes it.
COMMAND_QUEUE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
#: Commands taken from the queue per executor wake-up (the rest wait for the next; timers run between).
COMMANDS_PER_WAKE = 256
#: A seated player the game has heard from (a verified command, or the client's heartbeat every
#: client.HEARTBEAT_S) and has not heard from for this long is away (docs/rules.md): six heartbeats missed.
AWAY_AFTER_S = 3.0
#: How long after the node was behind on its command queue no one new is made away (_away): AWAY_AFTER_S
#: for the heartbeats to be read, and 3 s more: a test's players were not heard from for 3.1 s after a 4.5 s
#: pause (our reading: a sample not delivered meanwhile comes again only after its writer's next reliability
#: heartbeat, every 3 s by Fast DDS's default, and a reliable reader hands on nothing newer before it).
BEHIND_GRACE_S = AWAY_AFTER_S + 3.0
#: A Tick this much later than the one before means this process was paused (a loaded machine, a stop
#: signal): the commands that came meanwhile wait unread in the queue, so silence is not judged yet.
TICK_LATE_S = 1.0
#: A spectator not heard from for this long no longer holds one of the ``max_spectators`` places (they
#: keep their id: coming back with the same name and key is a rejoin).
SPECTATOR_EXPIRY_S = 10.0
#: Answers kept per player, so that a command sent again with the same seq (its answer was lost, e.g. on a
#: link that went down) gets the same answer instead of STALE_SEQ.
ANSWERS_KEPT = 64
#: Where a kept answer holds the MAC of the command's bytes last seen (the same MAC again is a replay).
KEPT_MAC = 6
#: Node parameters that are not game rules (so not part of the journal's config): name → (default, why).
PARAMETERS = {
    "max_spectators": (32, "places in the gallery; when all are held, a newcomer takes the one held longest"),
    "join_rate_per_s": (2.0, "new players admitted per second, sustained (seats and spectators each)"),
    "join_burst": (16, "new players admitted in a burst (seats and spectators each); beyond, RATE_LIMITED"),
    "spectator_expiry_s": (SPECTATOR_EXPIRY_S, "a spectator not heard from for this long gives up its place"),
}


class FloodGuard:
    """Budgets answers per sender and, for the senders it is asked to, overall (bounded memory)."""

    MAX_SENDERS = 1024

    def __init__(
        self,
        rate: float = UNAUTHENTICATED_ANSWERS_PER_S,
        per_sender: float = UNAUTHENTICATED_ANSWERS_PER_SENDER_PER_S,
        burst: float = UNAUTHENTICATED_BURST,
        burst_per_sender: float = UNAUTHENTICATED_BURST_PER_SENDER,
    ):
        self._overall = TokenBucket(rate, burst)
        self._per_sender = (per_sender, burst_per_sender)
        self._senders: dict[int, TokenBucket] = {}
        self.dropped = 0

    def allow(self, sender: int, overall: bool = True) -> bool:
        """Whether ``sender`` may be answered now; ``overall`` False spends only the sender's own budget."""
        bucket = self._senders.get(sender)
        if bucket is None:
            if len(self._senders) >= self.MAX_SENDERS:
                self._senders.clear()
            bucket = self._senders[sender] = TokenBucket(*self._per_sender)
        if bucket.take() and (not overall or self._overall.take()):
            return True
        self.dropped += 1
        return False

    def count_unreadable(self) -> None:
        """A message on the command topic that is no command (or far too long): dropped unanswered."""
        self.dropped += 1


def _stamp_ns(cmd) -> int:
    return int(cmd.header.stamp.sec) * 10**9 + int(cmd.header.stamp.nanosec)


def _content(cmd) -> tuple:
    """What a command asks, without its header, seq and MAC (a resend must ask the same)."""
    r = cmd.rotation
    return (int(cmd.kind), int(cmd.part_type), tuple(cmd.delta), int(cmd.axis), int(cmd.turns), tuple(cmd.cell),
            int(cmd.orientation), bool(cmd.use_rotation), (r.x, r.y, r.z, r.w))  # fmt: skip


def _config_from_parameters(node: Node) -> GameConfig:
    defaults = GameConfig()
    values = {}
    for name, default in defaults.to_dict().items():
        value = node.declare_parameter(name, default).value
        values[name] = list(value) if name == "size" else value
    return GameConfig.from_dict(values)


def _load_server_key(path: Path) -> auth.KeyPair:
    if path.exists():
        return auth.KeyPair.from_private_bytes(path.read_bytes())
    keys = auth.KeyPair()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(keys.private_bytes())
    return keys


class GameNode(Node):
    def __init__(self):
        super().__init__(topics.GAME_NODE)
        self.config = _config_from_parameters(self)
        self.cell_size = float(self.declare_parameter("cell_size", 1.0).value)
        self.rain_intensity = float(self.declare_parameter("rain_intensity_mm_per_h", 10_000.0).value)
        self.seed = int(self.declare_parameter("seed", 1).value)
        journal_path = str(self.declare_parameter("journal_path", "").value)
        replay_path = str(self.declare_parameter("replay_journal", "").value)
        if not journal_path:
            journal_path = str(Path(tempfile.mkdtemp(prefix="catchwater-game-")) / "journal.sqlite")
        self.journal = Journal(journal_path, self.config)
        restored = self.journal.replay()
        self.game = restored.game
        # Keys of the players the rules still know (a spectator they forgot stays forgotten across a restart).
        self.keys: dict[int, PlayerKeys] = {
            pid: k for pid, k in restored.keys.items() if self.game.player(pid) is not None
        }
        self.server_key = _load_server_key(Path(journal_path + SERVER_KEY_SUFFIX))
        signing.publish_server_key(self.server_key.public)
        # Every verified seq is spent, persisted with the journal (refused commands' seqs too).
        self._seen_seq: dict[int, int] = self.journal.spent_seqs()
        for p in self.game.players:
            if p.last_seq is not None:
                self._seen_seq[p.id] = max(self._seen_seq.get(p.id, -1), p.last_seq)
        self.limits = {
            name: self.declare_parameter(name, default, ParameterDescriptor(description=why)).value
            for name, (default, why) in PARAMETERS.items()
        }
        # Seats and the gallery have a join budget each: spectators (anyone can join as one) cannot spend a seat's.
        self._joins = {
            spectator: TokenBucket(float(self.limits["join_rate_per_s"]), float(self.limits["join_burst"]))
            for spectator in (False, True)
        }
        #: Spectators holding a place in the gallery, by id, oldest place first (see _admit_spectator).
        self._gallery: dict[int, float] = {}
        self._flood = FloodGuard()
        self._refused = FloodGuard(
            REFUSED_ANSWERS_TO_SPECTATORS_PER_S, REFUSED_ANSWERS_PER_PLAYER_PER_S,
            REFUSED_BURST_TO_SPECTATORS, REFUSED_BURST_PER_PLAYER,
        )  # fmt: skip
        self._stale = FloodGuard(
            REFUSED_ANSWERS_TO_SPECTATORS_PER_S, STALE_ANSWERS_PER_PLAYER_PER_S,
            REFUSED_BURST_TO_SPECTATORS, STALE_BURST_PER_PLAYER,
        )  # fmt: skip
        #: Refused commands of the last REFUSALS_FLUSH_S: their seqs go to the journal in one write, then answers.
        self._spent_marks: dict[int, int] = {}
        self._refusals: list[tuple] = []
        # rclpy pins one severity per logging call site: each of these logs from its own line.
        self.warnings = RateLimitedWarnings(lambda text: self.get_logger().warning(text))
        self._rejections = RateLimitedWarnings(lambda text: self.get_logger().info(text), period=1.0)
        self.signer = signing.Signer(signing.GAME)
        self.gate = Gate(lambda text: self.get_logger().warning(text))
        self.gate.bind_game(self.journal.game_id)  # Scores of another game (a replay) are dropped
        self._last = {"world": None, "state": None, "rain": None, "cursors": None}
        #: When each player was last heard from (a verified command or heartbeat, or a join) by this process.
        self._heard_at: dict[int, float] = {}
        #: When this process last found itself behind on the command queue (a full batch taken, or a late
        #: Tick): for BEHIND_GRACE_S after it, silence may be heartbeats not read yet or pushed out of the
        #: queue, so no one new is made away (_away).
        self._behind_at = -math.inf
        self._last_tick = time.time()
        #: The newest heartbeat seq per player: in memory, from the journal's seqs after a restart (a heartbeat
        #: sent after a player's last command and replayed then can only make them look present a moment).
        self._heartbeat_seq: dict[int, int] = dict(self._seen_seq)
        for p in self.game.players:  # after a restart, spectators get their places back until they go silent
            if p.seat is None:
                self._heard_at[p.id] = self._gallery[p.id] = time.time()
        #: When the simulation's signed Scores last moved the rain on (wall clock, see _on_scores); from the
        #: start, so that a node started after the rain's end gives the simulation ``score_wait_s`` to be
        #: heard (Tick.sim_reporting).
        self._scores_at = time.time()
        #: The (rain time, sim time) of the simulation's last report.
        self._reported = (0.0, 0.0)
        #: The latest answers per player: seq -> [stamp, content, code, reason, world revision, part id, MAC].
        self._answers: dict[int, OrderedDict] = {}
        self.get_logger().info(
            f"journal {journal_path}: {len(self.journal.actions())} actions, world revision "
            f"{self.game.world_revision}, phase {self.game.phase.name}"
        )

        pub = self._publisher
        self.world_pub = pub(topics.WORLD, World)
        self.state_pub = pub(topics.GAME_STATE, GameState)
        self.rain_pub = pub(topics.RAIN, RainControl)
        self.cursor_pub = pub(topics.CURSORS, Cursors)
        self.result_pub = pub(topics.COMMAND_RESULT, CommandResult)

        self._replay: list = []
        self._replay_path = replay_path
        if replay_path:
            self._replay = self._load_replay(Path(replay_path))
        else:
            self.create_service(JoinGame, topics.JOIN, self._input(self._on_join))
            command = self._input(self._on_command)
            self._command_sub = self.create_subscription(
                PlayerCommand, topics.COMMAND, lambda raw: self._drain(raw, command), COMMAND_QUEUE, raw=True,
            )  # fmt: skip
        self.get_logger().info(f"signing as {signing.GAME} with the key in {signing.key_dir()}")
        self.create_subscription(Scores, topics.SCORES, self._input(self._on_scores), qos.reader(topics.SCORES))
        self.create_timer(TICK_PERIOD_S, self._on_tick)
        self.create_timer(CURSOR_PERIOD_S, lambda: self._publish_cursors(force=True))
        self.create_timer(REFUSALS_FLUSH_S, self._answer_refusals)
        self._publish_all()

    def _publisher(self, topic: str, msg_type):
        return self.create_publisher(msg_type, topic, qos.for_topic(topic))

    # --- actions in -----------------------------------------------------------

    def _input(self, handler):
        """``handler`` for messages from the domain: a bug it meets is logged (rate-limited) and the message
        dropped, never the node stopped; only a failed journal write (SystemExit) still stops it."""

        def guarded(*args):
            try:
                return handler(*args)
            except Exception as exc:
                self.warnings.warn(
                    f"bug {handler.__name__}", f"dropped input in {handler.__name__}: {type(exc).__name__}: {exc}"
                )
                return args[-1] if handler is self._on_join else None

        return guarded

    def _apply(self, action, keys: PlayerKeys | None = None):
        """Apply through the journal: durable before it returns. A failed write stops the node."""
        try:
            outcome = self.journal.apply(self.game, action, keys=keys)
        except Exception as exc:
            self.get_logger().fatal(f"journal write failed, stopping without acknowledging: {exc}")
            raise SystemExit(1) from exc
        for event in outcome.events:
            self.get_logger().info(event)
        return outcome

    def _on_join(self, request, response):
        now = time.time()
        client_key = bytes(bytearray(request.client_public_key))
        response.server_public_key = list(self.server_key.public)
        if why := name_problem(request.name):  # before any work on it (a name may be megabytes long)
            response.accepted, response.code, response.reason = False, JoinGame.Response.BAD_NAME, why[:200]
            return response
        try:
            derived = self.server_key.derive(client_key, request.name)
        except ValueError as exc:
            response.accepted, response.code, response.reason = (
                False,
                JoinGame.Response.BAD_KEY,
                f"bad public key: {exc}",
            )
            return response
        returning = self._returning_player(request.name, client_key)
        join = Join(request.name, bool(request.spectator), now)
        if returning is not None:
            outcome = JoinOutcome(True, JoinCode.OK, "welcome back", returning.id, returning.seat, returning.zone)
        elif not (trial := self.game.clone().apply(join)).accepted:
            outcome = trial  # the rules' refusal (a taken name, a full table): it spends no one's join budget
        elif refused := self._join_limit(bool(request.spectator)):
            outcome = refused
        else:
            outcome = self._apply(join, PlayerKeys(client_key, derived))
            if outcome.accepted:
                self.keys[outcome.player_id] = PlayerKeys(client_key, derived)
        if outcome.accepted:
            self._heard_at[outcome.player_id] = now  # holds a spectator's place until the heartbeats come
            if outcome.seat is None:
                self._admit_spectator(outcome.player_id, request.name, now)
        response.accepted = outcome.accepted
        response.code = int(outcome.code)
        response.reason = outcome.reason
        response.player_id = outcome.player_id
        response.seat = messages.seat(outcome.seat)
        if outcome.zone is not None:
            response.zone = messages.zone(outcome.zone)
        self._publish_all()
        return response

    def _join_limit(self, spectator: bool) -> JoinOutcome | None:
        """TABLE_FULL when there is no gallery, RATE_LIMITED beyond the join budget (the seats' or the
        gallery's), else None."""
        if spectator and int(self.limits["max_spectators"]) <= 0:
            return JoinOutcome(False, JoinCode.TABLE_FULL, "this game admits no spectators")
        if not self._joins[spectator].take():
            self.warnings.warn("join", "joins arrive faster than join_rate_per_s: refusing with RATE_LIMITED")
            return JoinOutcome(False, JoinCode.RATE_LIMITED, "too many joins just now; try again in a few seconds")
        return None

    def _admit_spectator(self, player_id: int, name: str, now: float) -> None:
        """Gives a spectator a place in the gallery. When all ``max_spectators`` places are held, the place
        held longest goes to the newcomer, so a place is always left for a new spectator: an outsider's
        heartbeating clients cannot fill the gallery for good, only churn it at the join budget."""
        expiry = float(self.limits["spectator_expiry_s"])
        for held in list(self._gallery):
            spectator = self.game.player(held)
            if spectator is None or not spectator.active or now - self._heard_at.get(held, -math.inf) > expiry:
                del self._gallery[held]  # gone silent, or left
        self._gallery.pop(player_id, None)
        while len(self._gallery) >= int(self.limits["max_spectators"]):
            oldest = next(iter(self._gallery))
            del self._gallery[oldest]
            gone = self.game.player(oldest)
            self.get_logger().info(f"the gallery is full: {gone.name if gone else oldest}'s place goes to {name}")
        self._gallery[player_id] = now

    def _returning_player(self, name: str, client_key: bytes):
        for player in self.game.players:
            keys = self.keys.get(player.id)
            if player.name.lower() == name.lower() and keys is not None and keys.client_public_key == client_key:
                return player
        return None

    def _drain(self, first, handle) -> None:
        """Handle ``first`` and then up to COMMANDS_PER_WAKE - 1 more queued commands in one go.

        The executor's per-message overhead, not the MAC check, is what bounds how many commands a second
        the node can take; under a flood the command queue (keep-last) would overwrite a player's command
        before its turn came. Taking a batch per wake-up keeps the queue short."""
        handle(first)
        sub = self._command_sub
        for _ in range(COMMANDS_PER_WAKE - 1):
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                return
            handle(taken[0])
        self._behind_at = time.time()  # a full batch: more may wait, and a long queue drops its oldest

    def _on_command(self, raw: bytes):
        """One command as CDR bytes: read and MAC-checked without building the message (command_cdr), so a
        forgery costs the node little; only a command that verified becomes a PlayerCommand."""

        head = command_cdr.parse(raw)
        if head is None:
            return self._flood.count_unreadable()
        # DDS tells a subscriber nothing unforgeable about the writer: the claimed player id is the sender.
        sender = head.player
        keys = self.keys.get(head.player)
        if len(raw) > MAX_COMMAND_BYTES:
            why = f"the command is {len(raw)} bytes, more than {MAX_COMMAND_BYTES} (header.frame_id too long)"
            return self._refuse_unauthenticated(head, sender, ResultCode.MALFORMED, why)
        if keys is None and head.kind == CommandKind.HEARTBEAT:
            return None  # heartbeats are never answered: a forgotten spectator's client is told nothing twice a second
        if keys is None or self.game.player(head.player) is None:
            return self._refuse_unauthenticated(
                head, sender, ResultCode.UNKNOWN_PLAYER, f"no player with id {head.player}"
            )
        if not auth.verify_bytes(head.signed, head.mac, keys.key):
            why = "the command's MAC does not verify under this player's key"
            return self._refuse_unauthenticated(head, sender, ResultCode.BAD_MAC, why)
        if head.kind == CommandKind.HEARTBEAT:
            # Presence only: never answered or journaled, and fresh by a mark of its own (a heartbeat must not
            # make a command sent just before it, and unanswered, look like a replay when it is sent again).
            if head.seq > self._heartbeat_seq.get(head.player, -1):
                self._heartbeat_seq[head.player] = head.seq
                self._heard_at[head.player] = time.time()  # only the player's key signs a fresh seq
            return None
        fresh = head.seq > self._seen_seq.get(head.player, -1)
        if fresh:
            self._heard_at[head.player] = time.time()
        else:
            kept = self._answers.get(head.player, {}).get(head.seq)
            if kept is None or kept[KEPT_MAC] == head.mac:  # the same signed bytes again: a replay, cheaply
                return self._answer_stale(head.player, raw)
        self._on_verified(deserialize_message(raw, PlayerCommand))

    def _on_verified(self, cmd) -> None:
        now = time.time()
        # Replay protection beyond the rules' accepted-seq mark: every verified seq is spent, durably.
        if cmd.seq <= self._seen_seq.get(cmd.player, -1):
            return self._answer_again(cmd)
        self._seen_seq[cmd.player] = cmd.seq
        action = Command(
            player=cmd.player,
            seq=int(cmd.seq),
            kind=int(cmd.kind),
            now=now,
            part_type=int(cmd.part_type),
            delta=tuple(int(v) for v in cmd.delta),
            axis=int(cmd.axis),
            turns=int(cmd.turns),
            cell=tuple(int(v) for v in cmd.cell),
            orientation=(cmd.rotation.x, cmd.rotation.y, cmd.rotation.z, cmd.rotation.w)
            if cmd.use_rotation
            else int(cmd.orientation),
        )
        outcome = self._apply(action)
        answers = self._answers.setdefault(int(cmd.player), OrderedDict())
        answers[int(cmd.seq)] = [_stamp_ns(cmd), _content(cmd), outcome.code, outcome.reason,
                                 self.game.world_revision, outcome.part_id, bytes(bytearray(cmd.mac))]  # fmt: skip
        if len(answers) > ANSWERS_KEPT:
            answers.popitem(last=False)
        if outcome.accepted:
            self._answer(cmd, outcome.code, outcome.reason, outcome.part_id)
            return self._publish_all()
        # Refused: spent at once here, durably with the others of this period, and answered after that write
        # within the sender's budget (a spectator's also within all spectators' budget).
        self._spent_marks[int(cmd.player)] = int(cmd.seq)
        if self._refused.allow(int(cmd.player), overall=self._is_spectator(int(cmd.player))):
            self._refusals.append((cmd, outcome.code, outcome.reason, self.game.world_revision))
        else:
            self.warnings.warn("refused", f"refused commands of player {cmd.player} beyond their budget: unanswered")

    def _answer_again(self, cmd) -> None:
        """A seq already used. The client sends a command again, same seq and content, stamped later and so
        signed anew, when the answer did not reach it (client.RESEND_S): that gets its first answer again,
        within the sender's budget for refusals. Anything else with a used seq — a replay (the same bytes, the same stamp),
        a command reordered, other content — is STALE_SEQ and changes nothing."""
        player = int(cmd.player)
        kept = self._answers.get(player, {}).get(int(cmd.seq))
        if kept is None or _stamp_ns(cmd) <= kept[0] or _content(cmd) != kept[1]:
            return self._answer_stale(player, cmd=cmd)
        kept[0], kept[KEPT_MAC] = _stamp_ns(cmd), bytes(bytearray(cmd.mac))  # this resend, replayed, is a replay
        if self._refused.allow(player, overall=self._is_spectator(player)):  # replays cannot spend this one
            _stamp, _what, code, reason, revision, part_id, _mac = kept
            self._answer(cmd, code, reason, part_id, revision)

    def _answer_stale(self, player: int, raw: bytes = b"", cmd=None) -> None:
        """STALE_SEQ within a budget of its own, so a flood of replays starves no other answer (and costs
        no message built beyond the budget)."""
        if not self._stale.allow(player, overall=self._is_spectator(player)):
            return self.warnings.warn("stale", f"replayed commands of player {player} beyond their budget: unanswered")
        cmd = cmd if cmd is not None else deserialize_message(raw, PlayerCommand)
        self._answer(cmd, ResultCode.STALE_SEQ, f"seq {cmd.seq} was already used")

    def _is_spectator(self, player_id: int) -> bool:
        player = self.game.player(player_id)
        return player is None or player.seat is None

    def _answer_refusals(self) -> None:
        """Persist the refused seqs of the last REFUSALS_FLUSH_S in one journal write, then answer them
        (answered before the write, a replay after a crash could make a refused command count)."""
        if self._spent_marks:
            try:
                self.journal.spend_seqs(self._spent_marks)
            except Exception as exc:
                self.get_logger().fatal(f"journal write failed, stopping without acknowledging: {exc}")
                raise SystemExit(1) from exc
            self._spent_marks = {}
        refusals, self._refusals = self._refusals, []
        for cmd, code, reason, revision in refusals:
            self._answer(cmd, code, reason, revision=revision)

    def _refuse_unauthenticated(self, cmd, sender: int, code: ResultCode, reason: str) -> None:
        """Answer within the flood budget; beyond it, count and drop (one warning per period)."""
        if self._flood.allow(sender):
            return self._answer(cmd, code, reason)
        self.warnings.warn(
            "flood",
            f"unauthenticated commands beyond {UNAUTHENTICATED_ANSWERS_PER_S:g}/s: dropping them unanswered "
            f"({self._flood.dropped} so far; latest {ResultCode(code).name} for player {cmd.player})",
        )

    def _answer(self, cmd, code: ResultCode, reason: str, part_id: int = 0, revision: int | None = None) -> None:
        revision = self.game.world_revision if revision is None else revision
        result = messages.command_result(cmd, code, reason, revision, part_id)
        result.header = stamps.header(stamps.now(self), frame_id="")
        self.result_pub.publish(self.signer.sign(result, topics.COMMAND_RESULT))
        if code != ResultCode.OK:
            try:
                kind = CommandKind(cmd.kind).name
            except ValueError:
                kind = str(cmd.kind)
            self._rejections.warn(
                f"{cmd.player} {int(code)}",
                f"rejected {kind} from player {cmd.player}: {ResultCode(code).name}: {reason}",
            )

    def _on_scores(self, msg):
        # Only the simulation's signed word may end the game (anyone on the domain can publish Scores).
        if not self.gate.admit(topics.SCORES, msg):
            return
        # Heard only while the rain goes on in it: more rain simulated, or simulated time passing once it
        # rains. A simulation that reports but never rains (it missed the rain) is as good as silent, and the
        # score wait ends the game (a draw) instead of waiting for it for ever.
        moving = msg.rain_time > self._reported[0] or (msg.rain_time > 0 and msg.sim_time > self._reported[1])
        self._reported = (float(msg.rain_time), float(msg.sim_time))  # the last, not the most: a restarted sim
        if moving or msg.rain_over:
            self._scores_at = time.time()
        volumes = {int(p.player): float(p.volume) for p in msg.players}
        outcome = self._apply(
            ScoreReport(time.time(), volumes, float(msg.delivered), bool(msg.rain_over), float(msg.sim_time))
        )
        if outcome.accepted:
            self._publish_all()

    def _on_tick(self):
        now = time.time()
        if now - self._last_tick > TICK_LATE_S:
            self._behind_at = now  # paused: what came meanwhile is still unread (the timer runs first)
        self._last_tick = now
        while self._replay and self._replay[0][0] <= now:
            _, action = self._replay.pop(0)
            # Published after each action, as live: a rain request and the part placed right after it must
            # go out as two states (the rain names the revision it falls on), not one.
            if self._apply(action).accepted:
                self._publish_all()
        reporting = now - self._scores_at < self.config.score_wait_s
        live = not self._replay_path
        away, dismissed = (self._away(now), self._dismissed(now)) if live else ((), ())
        outcome = self._apply(Tick(now, away, reporting, dismissed))
        for pid in dismissed:
            self._forget(pid)
        if outcome.accepted or self._replay:
            self._publish_all()

    def _forget(self, player_id: int) -> None:
        """Drop what this process holds of a spectator the rules forgot (a Tick dismissed them): their commands
        are UNKNOWN_PLAYER from now on."""
        for held in (self.keys, self._heard_at, self._heartbeat_seq, self._seen_seq, self._answers):
            held.pop(player_id, None)

    def _dismissed(self, now: float) -> tuple[int, ...]:
        """Spectators the rules know who hold no place in the gallery now (see _admit_spectator)."""
        expiry = float(self.limits["spectator_expiry_s"])
        for held in [pid for pid in self._gallery if now - self._heard_at.get(pid, -math.inf) > expiry]:
            del self._gallery[held]
        return tuple(p.id for p in self.game.players if p.seat is None and p.id not in self._gallery)

    def _away(self, now: float) -> tuple[int, ...]:
        """Seated players this process has heard from and has not heard from for AWAY_AFTER_S: only what a
        player's key signs counts (a forged graph message once made a present player away).

        Within BEHIND_GRACE_S of being behind on the command queue, only those already away stay so (a
        heartbeat read is still a return): a flood that pushed a player's heartbeats out of the queue, or a
        pause that left them unread, once passed a present player's turn. The turn's time-out still runs."""
        silent = {
            p.id
            for p in self.game.players
            if p.seat is not None and p.active and now - self._heard_at.get(p.id, now) > AWAY_AFTER_S
        }
        if now - self._behind_at <= BEHIND_GRACE_S:
            silent &= self.game.away
        return tuple(p.id for p in self.game.players if p.id in silent)

    def _load_replay(self, path: Path) -> list:
        """The recorded joins, commands and ticks, re-timed to start now (scores come from the live sim)."""
        with Journal(path) as recorded:
            actions = [a for a, _keys in recorded.actions() if not isinstance(a, ScoreReport)]
        if not actions:
            return []
        offset = time.time() + 1.0 - actions[0].now
        self.get_logger().info(f"replaying {len(actions)} actions from {path}")
        return [(a.now + offset, type(a)(**{**a.__dict__, "now": a.now + offset})) for a in actions]

    # --- state out ------------------------------------------------------------

    def _publish_all(self) -> None:
        # Zones are part of World too: they come with the start of building (messages.world_zones).
        if (self.game.world_revision, tuple(messages.world_zones(self.game))) != self._last["world"]:
            self._publish_world()
        self._publish_state()
        self._publish_rain()
        self._publish_cursors()

    def _publish_world(self) -> None:
        msg = messages.world(self.game, self.config.size, self.cell_size)
        msg.game_id = self.journal.game_id
        msg.header = stamps.header(stamps.now(self))
        self.world_pub.publish(self.signer.sign(msg, topics.WORLD))
        self._last["world"] = (self.game.world_revision, tuple(messages.world_zones(self.game)))

    def _publish_state(self) -> None:
        content = messages.game_state(self.game)
        if content == self._last["state"]:  # the content, not the moment it is sent
            return
        self._last["state"] = content
        msg = copy.deepcopy(content)
        msg.header = stamps.header(stamps.now(self), frame_id="")
        self.state_pub.publish(self.signer.sign(msg, topics.GAME_STATE))

    def _publish_rain(self) -> None:
        raining = self.game.raining
        if raining == self._last["rain"]:
            return
        # The World of this revision is published just before (see _publish_all).
        msg = messages.rain(
            raining, self.rain_intensity, self.config.rain_duration_s, self.seed, self.game.world_revision
        )
        msg.game_id = self.journal.game_id
        # The stamp names the rain: its start time, the same after a restart of this node, so the
        # simulation knows a re-published RainControl for the rain it is already simulating.
        started = self.game.rain_ends_at - self.config.rain_duration_s if raining else time.time()
        msg.header = stamps.header(started, frame_id="")
        self.rain_pub.publish(self.signer.sign(msg, topics.RAIN))
        self._last["rain"] = raining

    def _publish_cursors(self, force: bool = False) -> None:
        views = self.game.cursors()
        if not force and views == self._last["cursors"]:
            return
        msg = messages.cursors(views)
        msg.header = stamps.header(stamps.now(self))
        self.cursor_pub.publish(self.signer.sign(msg, topics.CURSORS))
        self._last["cursors"] = views

    def destroy_node(self):
        self.journal.close()
        return super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return node_main.run(GameNode, "catchwater-game", (ConfigError,), argv)


if __name__ == "__main__":
    sys.exit(main())
