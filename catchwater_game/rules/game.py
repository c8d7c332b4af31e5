"""The Catchwater game rules as a pure state value (open_spiel style).

No ROS, no clock, no I/O. Every action carries ``now``: seconds on the game
node's clock, one that does not go back across restarts (``time.time()``).
The same actions applied to a fresh :class:`Game` give the same state, which
is what the journal (:mod:`catchwater_game.server.journal`) relies on.

Actions (:mod:`catchwater_game.rules.actions`) — the only way the state changes::

    Join(name, spectator, now)                   -> JoinOutcome   (JoinGame.srv)
    Command(player, seq, kind, now, part_type=, delta=, axis=, turns=, cell=, orientation=)
                                                 -> Outcome       (PlayerCommand.msg, MAC already checked)
    Tick(now, away=(), dismissed=())             -> Outcome       (turn timeouts, away players, start, rain end)
    ScoreReport(now, volumes, delivered)         -> Outcome       (Scores.msg: may end the game)

    game = Game(GameConfig(...))
    outcome = game.apply(action)         # never raises for bad content; rejected -> nothing changed
    if outcome.accepted:                 # the state changed: journal it before acknowledging
        journal.append(action)

``Outcome.accepted`` is true exactly when the state changed; for a Command it
is the CommandResult's ``accepted`` and ``code``/``reason`` say why not. Tick
and ScoreReport are accepted only when they changed something (then they must
be journaled too, or replay would miss a timeout or the end of the game).
Only bad *node* input raises: a ``now`` that is not a finite number, or an
object that is not an action (ValueError / TypeError).

Queries for the node: ``phase``, ``players``, ``player(id)``, ``seat_order``,
``current_player`` (0 = nobody), ``turn``, ``turn_deadline``, ``raining``,
``rain_ends_at``, ``winner`` (0 = none), ``draw``, ``result``, ``margin``,
``world`` (read it, never change it), ``world_revision``, ``zones()``,
``cursors()`` (ghosts with legality and would-be links), ``check_commit(id)``,
``standings(volumes, delivered)``. Value semantics: ``to_dict()``,
``Game.from_dict(d)``, ``clone()``, ``==``. Actions: ``actions.action_to_dict``,
``actions.action_from_dict``. Parameters: :class:`catchwater_game.rules.config.GameConfig`.

The rules themselves (joining, the lobby, phases, turns, every command's checks, the rain, scoring and the
verdict, and every parameter) are written once, in docs/rules.md; this module is held to that text.
"""

from __future__ import annotations

import math
import unicodedata
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

from catchwater_game.rules.actions import Action, Command, Join, JoinOutcome, Outcome, ScoreReport, Tick
from catchwater_game.rules.config import GameConfig, RainRule, finite_number, integer
from catchwater_model import orientation
from catchwater_model.parts import BY_CODE, CATALOGUE
from catchwater_model.world import (
    Cell,
    Link,
    PlacementError,
    Verdict,
    World,
    Zone,
    as_cell,
    ground_zones,
)
from catchwater_msgs_py.codes import CommandKind, CursorMode, JoinCode, Phase, ResultCode
from catchwater_trust.wire import NAME_PATTERN

#: Characters (after NFKC and case folding) that look alike in a terminal font, mapped to one of them;
#: then two-letter look-alikes. Two names with the same skeleton are the same name (NAME_TAKEN).
_LOOK_ALIKE = str.maketrans({"1": "l", "i": "l", "|": "l", "!": "l", "0": "o", "5": "s", "2": "z", "8": "b", "-": "_"})
_LOOK_ALIKE_PAIRS = (("rn", "m"), ("vv", "w"))


def name_skeleton(name: str) -> str:
    """What ``name`` looks like: NFKC, case folded, look-alike characters folded to one (``aIice``,
    ``a1ice`` and ``alice`` share a skeleton)."""
    folded = unicodedata.normalize("NFKC", name).casefold().translate(_LOOK_ALIKE)
    for pair, single in _LOOK_ALIKE_PAIRS:
        folded = folded.replace(pair, single)
    return folded


def name_problem(name) -> str | None:
    """Why ``name`` cannot be a player name, or None."""
    if not isinstance(name, str):
        return f"a name is text, got {type(name).__name__}"
    if len(name) > 32:
        return f"a name is at most 32 characters, got {len(name)}"
    if any(unicodedata.category(ch).startswith("C") for ch in name):
        return f"the name {name!r} holds a control or unassigned character"
    if not NAME_PATTERN.fullmatch(name):
        return "a name is 1-32 letters, digits, '_' or '-'"
    return None


#: Player ids start here; 0 means "nobody" in GameState.
FIRST_PLAYER_ID = 1
#: Seq is a uint64 in PlayerCommand.
MAX_SEQ = 2**64 - 1
#: Part a new cursor holds.
DEFAULT_CURSOR_PART = CATALOGUE["straight"].code
#: Serialisation format of Game.to_dict.
STATE_FORMAT = 1
#: Events the game keeps for its story (the newest; GameState carries them to every screen).
STORY_LENGTH = 16


def _check_now(now) -> float:
    if not finite_number(now):
        raise ValueError(f"now must be a finite number of seconds, got {now!r}")
    return float(now)


@dataclass(frozen=True)
class Cursor:
    """A seated player's ghost part."""

    part_type: int
    cell: Cell
    orientation: int = orientation.IDENTITY
    mode: CursorMode = CursorMode.MOVE


@dataclass(frozen=True)
class CursorView:
    """A cursor as Cursor.msg shows it: with legality and the links committing would make (ghost = part 0)."""

    player: int
    part_type: int
    cell: Cell
    orientation: int
    mode: CursorMode
    legal: bool
    reason: str
    links: tuple[Link, ...]


@dataclass(frozen=True)
class Player:
    """One player as the rules know them. ``seat`` is None for a spectator."""

    id: int
    name: str
    seat: int | None
    zone: Zone | None = None
    active: bool = True
    undos: int = 0
    ready: bool = False
    last_seq: int | None = None
    tokens: float = 0.0
    token_time: float | None = None
    cursor: Cursor | None = None

    @property
    def spectator(self) -> bool:
        return self.seat is None


@dataclass(frozen=True)
class Told:
    """One event of the game's story: its number since the game began (from 1), whose doing it was (a player
    id; 0 for the game's own), the part it is about (0: none), and the line the rules wrote."""

    index: int
    player: int
    part: int
    text: str


@dataclass(frozen=True)
class Standing:
    """One seated player's score against their fair share (m³)."""

    player: int
    volume: float
    penalty: float
    score: float
    fair_share: float
    ratio: float


class _Rejected(Exception):
    def __init__(self, code: ResultCode, reason: str) -> None:
        super().__init__(reason)
        self.code = code
        self.reason = reason


# --- the game ----------------------------------------------------------------------


class Game:
    """The whole game state; change it only through :meth:`apply`."""

    def __init__(self, config: GameConfig | None = None) -> None:
        self.config = GameConfig() if config is None else config
        if not isinstance(self.config, GameConfig):
            raise TypeError(f"config must be a GameConfig, got {self.config!r}")
        self.world = World(self.config.size)
        self._players: dict[int, Player] = {}
        self._next_player_id = FIRST_PLAYER_ID
        self._phase = Phase.LOBBY
        self._turn = 0
        self._turn_seat: int | None = None
        self._turn_started_at: float | None = None
        #: Turns in a row that ended without a part placed (passes, time-outs, away players).
        self._idle_turns = 0
        self._min_reached_at: float | None = None
        self._rain_started_at: float | None = None
        self._decided_sim_time = 0.0
        self._winner = 0
        self._draw = False
        self._result = ""
        self._story: list[Told] = []
        self._told = 0
        #: Seated players the last Tick named away.
        self._away: set[int] = set()

    # --- queries ---------------------------------------------------------------

    @property
    def phase(self) -> Phase:
        return self._phase

    @property
    def players(self) -> tuple[Player, ...]:
        """Every player and spectator, by id (left players included: they keep zone and score)."""
        return tuple(self._players[k] for k in sorted(self._players))

    def player(self, player_id: int) -> Player | None:
        return self._players.get(player_id)

    @property
    def seat_order(self) -> tuple[int, ...]:
        seated = [p for p in self._players.values() if p.seat is not None]
        return tuple(p.id for p in sorted(seated, key=lambda p: p.seat))

    @property
    def away(self) -> frozenset[int]:
        """Seated players the last Tick named away (journaled, so they stay so across a restart)."""
        return frozenset(self._away)

    @property
    def current_player(self) -> int:
        if self._turn_seat is None or self._phase not in (Phase.BUILDING, Phase.RAINING):
            return 0
        return self.seat_order[self._turn_seat]

    @property
    def turn(self) -> int:
        """Turns completed so far (commits, places, timeouts and leaves on one's turn)."""
        return self._turn

    @property
    def turn_deadline(self) -> float | None:
        if self.current_player == 0 or self.config.turn_timeout_s == 0:
            return None
        return self._turn_started_at + self.config.turn_timeout_s

    @property
    def raining(self) -> bool:
        return self._phase is Phase.RAINING

    @property
    def rain_ends_at(self) -> float | None:
        return None if self._rain_started_at is None else self._rain_started_at + self.config.rain_duration_s

    @property
    def winner(self) -> int:
        return self._winner

    @property
    def draw(self) -> bool:
        return self._draw

    @property
    def result(self) -> str:
        return self._result

    @property
    def decided_sim_time(self) -> float:
        """Simulation time of the score report that ended the game (0 if no report ended it)."""
        return self._decided_sim_time

    @property
    def margin(self) -> float:
        return self.config.margin

    @property
    def world_revision(self) -> int:
        return self.world.revision

    def zones(self) -> list[Zone]:
        return [self._players[pid].zone for pid in self.seat_order]

    def check_commit(self, player_id: int) -> Verdict:
        """Would this player's COMMIT be accepted now? The code and reason if not, and the links it would make."""
        p = self._players.get(player_id)
        try:
            if p is None:
                raise _Rejected(ResultCode.UNKNOWN_PLAYER, f"no player with id {player_id!r}")
            if self._phase is Phase.OVER:
                raise _Rejected(ResultCode.GAME_OVER, f"the game is over: {self._result}")
            self._need_seated(p, CommandKind.COMMIT)
            self._need_building()
            self._need_turn(p, None)
        except _Rejected as rejected:
            verdict = Verdict(rejected.code, rejected.reason)
            if p is None or p.cursor is None:
                return verdict
            links = self.world.can_place(p.cursor.part_type, p.cursor.cell, p.cursor.orientation).links
            return replace(verdict, links=links)
        c = p.cursor
        return self.world.can_place(c.part_type, c.cell, c.orientation)

    def cursors(self) -> list[CursorView]:
        """The ghost of every active seated player, in seat order; none once the game is over (nobody can place:
        a ghost left standing reads as a part)."""
        if self._phase is Phase.OVER:
            return []
        out = []
        for pid in self.seat_order:
            p = self._players[pid]
            if p.cursor is None or not p.active:
                continue
            v = self.check_commit(pid)
            c = p.cursor
            out.append(CursorView(pid, c.part_type, c.cell, c.orientation, c.mode, v.ok, v.reason, v.links))
        return out

    def standings(self, volumes: Mapping[int, float], delivered: float) -> list[Standing]:
        """Score, fair share and ratio of each seated player, in seat order, for given delivered volumes (m³)."""
        nx, ny, _ = self.config.size
        out = []
        for pid in self.seat_order:
            p = self._players[pid]
            volume = float(volumes.get(pid, 0.0))
            penalty = p.undos * self.config.undo_penalty_m3
            fair = delivered * p.zone.area_cells / (nx * ny)
            ratio = (volume - penalty) / fair if fair > 0 else 0.0
            out.append(Standing(pid, volume, penalty, volume - penalty, fair, ratio))
        return out

    # --- applying actions ---------------------------------------------------------

    def apply(self, action: Action) -> Outcome | JoinOutcome:
        """Apply one action; see the module docstring for what each returns."""
        if isinstance(action, Join):
            outcome = self._join(action)
        elif isinstance(action, Command):
            outcome = self._command(action)
        elif isinstance(action, Tick):
            outcome = self._tick(_check_now(action.now), action.away, action.sim_reporting is True, action.dismissed)
        elif isinstance(action, ScoreReport):
            outcome = self._scores(action)
        else:
            raise TypeError(f"not a game action: {action!r}")
        if outcome.accepted:
            self._tell(outcome.events, getattr(outcome, "part_id", 0))
        return outcome

    @property
    def story(self) -> tuple[Told, ...]:
        """The newest :data:`STORY_LENGTH` events of the game, oldest first."""
        return tuple(self._story)

    def _tell(self, events, part_id: int) -> None:
        """Add events to the story (all but the bare turn changes); each names its actor (the player whose
        name starts it) and, where it mentions the outcome's part (``#id``), that part."""
        names = sorted(self._players.values(), key=lambda p: len(p.name), reverse=True)
        for text in events:
            if any(text == f"{p.name}'s turn" for p in names):
                continue  # whose turn it is, every screen's turn line says; the story tells what was done
            if text.endswith((" watches", " stops watching")):
                continue  # the gallery's comings and goings: anyone can cause them, so they would crowd it out
            actor = next((p.id for p in names if text.startswith((p.name + " ", p.name + "'s "))), 0)
            part = part_id if part_id and f"#{part_id} " in f"{text} " else 0
            self._told += 1
            self._story.append(Told(self._told, actor, part, text))
        del self._story[:-STORY_LENGTH]

    def _outcome(self, events: list[str], part_id: int = 0) -> Outcome:
        return Outcome(True, ResultCode.OK, "", self.world.revision, part_id, tuple(events))

    def _unchanged(self, code: ResultCode = ResultCode.OK, reason: str = "") -> Outcome:
        return Outcome(False, code, reason, self.world.revision)

    # --- joining -----------------------------------------------------------------

    def _join(self, j: Join) -> JoinOutcome:
        now = _check_now(j.now)
        if not isinstance(j.spectator, bool):
            raise ValueError(f"spectator must be a bool, got {j.spectator!r}")
        if why := name_problem(j.name):
            return JoinOutcome(False, JoinCode.BAD_NAME, why)
        skeleton = name_skeleton(j.name)
        taken = next((p.name for p in self._players.values() if name_skeleton(p.name) == skeleton), None)
        if taken is not None:
            alike = "" if taken.casefold() == j.name.casefold() else f" (it looks like {taken!r})"
            return JoinOutcome(False, JoinCode.NAME_TAKEN, f"the name {j.name!r} is taken{alike}")
        seated = self.seat_order
        if not j.spectator:
            if len(seated) >= self.config.max_players:
                return JoinOutcome(False, JoinCode.TABLE_FULL, f"all {self.config.max_players} seats are taken")
            if self._phase is not Phase.LOBBY:
                return JoinOutcome(False, JoinCode.GAME_STARTED, "the game has started; join as a spectator")
        pid = self._next_player_id
        self._next_player_id += 1
        events = []
        if j.spectator:
            self._players[pid] = Player(pid, j.name, None)
            events.append(f"{j.name} watches")
        else:
            self._players[pid] = Player(pid, j.name, len(seated))
            self._rezone()
            events.append(f"{j.name} takes seat {len(seated)}")
            self._maybe_start(now, events, joined=True)
        p = self._players[pid]
        return JoinOutcome(True, JoinCode.OK, "", pid, p.seat, p.zone, tuple(events))

    def _rezone(self) -> None:
        order = self.seat_order
        for seat, (pid, zone) in enumerate(zip(order, ground_zones(self.config.size, order), strict=True)):
            self._players[pid] = replace(self._players[pid], seat=seat, zone=zone)

    def _maybe_start(self, now: float, events: list[str], joined: bool = False) -> None:
        """Start building when the table is full, or when every seated player is ready and the expected
        players are seated; otherwise (re)start the delay, counted from the last join (docs/rules.md)."""
        seated = [self._players[pid] for pid in self.seat_order]
        count, config = len(seated), self.config
        if count < config.min_players:
            self._min_reached_at = None
        elif count >= config.max_players or config.start_delay_s == 0:
            self._start(now, events)
        elif all(p.ready for p in seated) and count >= config.expected_players:
            self._start(now, events, "every seated player is ready")
        elif joined or self._min_reached_at is None:
            self._min_reached_at = now
            events.append(f"building starts in {config.start_delay_s:g} s unless the table fills or all are ready")

    @property
    def lobby_deadline(self) -> float | None:
        """When building starts by itself, unless the table fills or everyone is ready first (None: not set)."""
        if self._phase is not Phase.LOBBY or self._min_reached_at is None:
            return None
        return self._min_reached_at + self.config.start_delay_s

    def _ready(self, p: Player, c: Command, now: float, events: list[str]) -> int:
        if self._phase is not Phase.LOBBY:
            raise _Rejected(ResultCode.WRONG_PHASE, "READY is for the lobby; the game has started")
        if p.ready:
            raise _Rejected(ResultCode.RAIN_ALREADY, f"{p.name} is ready already")
        self._players[p.id] = replace(p, ready=True)
        events.append(f"{p.name} is ready")
        self._maybe_start(now, events)
        return 0

    def _start(self, now: float, events: list[str], why: str = "") -> None:
        self._phase = Phase.BUILDING
        self._min_reached_at = None
        for pid in self.seat_order:
            p = self._players[pid]
            self._players[pid] = replace(p, cursor=self._home(p), ready=False)  # lobby readiness is not rain's
        self._turn_seat = 0
        self._turn_started_at = now
        because = f" ({why})" if why else ""
        events.append(f"building starts{because}; {self._players[self.current_player].name}'s turn")

    def _home(self, p: Player, part_type: int = DEFAULT_CURSOR_PART) -> Cursor:
        z = p.zone
        middle = ((z.min_cell[0] + z.max_cell[0] - 1) // 2, (z.min_cell[1] + z.max_cell[1] - 1) // 2)
        return Cursor(part_type, (*middle, self.config.size[2] - 1))

    # --- commands ------------------------------------------------------------------

    def _command(self, c: Command) -> Outcome:
        now = _check_now(c.now)
        p = self._players.get(c.player) if integer(c.player) else None
        events: list[str] = []
        try:
            if p is None:
                raise _Rejected(ResultCode.UNKNOWN_PLAYER, f"no player with id {c.player!r}")
            if not integer(c.seq) or not 0 <= c.seq <= MAX_SEQ:
                raise _Rejected(ResultCode.MALFORMED, f"seq must be an integer in 0..2^64-1, got {c.seq!r}")
            if p.last_seq is not None and c.seq <= p.last_seq:
                raise _Rejected(ResultCode.STALE_SEQ, f"seq {c.seq} is not above the last accepted {p.last_seq}")
            if self._phase is Phase.OVER:
                raise _Rejected(ResultCode.GAME_OVER, f"the game is over: {self._result}")
            try:
                kind = CommandKind(c.kind)
            except ValueError:
                raise _Rejected(ResultCode.MALFORMED, f"unknown command kind {c.kind!r}") from None
            if unstorable := _unstorable(c):
                raise _Rejected(*unstorable)
            if kind is CommandKind.HEARTBEAT:  # the game node's presence signal: it never reaches the rules
                raise _Rejected(ResultCode.MALFORMED, "a heartbeat tells the game node who is there; it is no move")
            self._need_seated(p, kind)
            tokens = self._tokens(p, now)
            if tokens < 1:
                raise _Rejected(ResultCode.RATE_LIMITED, "too many commands; slow down")
            part_id = self._HANDLERS[kind](self, p, c, now, events)
        except _Rejected as rejected:
            return self._unchanged(rejected.code, rejected.reason)
        if c.player in self._players:
            self._players[c.player] = replace(
                self._players[c.player], last_seq=c.seq, tokens=tokens - 1, token_time=now
            )
        return self._outcome(events, part_id)

    def _tokens(self, p: Player, now: float) -> float:
        if p.token_time is None:
            return float(self.config.command_burst)
        refill = max(0.0, now - p.token_time) * self.config.command_rate_per_s
        return min(float(self.config.command_burst), p.tokens + refill)

    def _need_seated(self, p: Player, kind: CommandKind) -> None:
        if not p.active:
            raise _Rejected(ResultCode.NOT_SEATED, f"{p.name} has left the game")
        if p.seat is None and kind is not CommandKind.LEAVE:
            raise _Rejected(ResultCode.NOT_SEATED, f"{p.name} is a spectator and has no seat")

    def _need_building(self) -> None:
        if self._phase not in (Phase.BUILDING, Phase.RAINING):
            raise _Rejected(ResultCode.WRONG_PHASE, f"not allowed in the {self._phase.name.lower()} phase")

    def _need_turn(self, p: Player, now: float | None) -> None:
        current = self.current_player
        if current != p.id:
            name = self._players[current].name if current else "nobody"
            raise _Rejected(ResultCode.NOT_YOUR_TURN, f"it is {name}'s turn")
        deadline = self.turn_deadline
        if now is not None and deadline is not None and now >= deadline:
            raise _Rejected(ResultCode.NOT_YOUR_TURN, "your turn has timed out")

    def _set_cursor(self, p: Player, **changes) -> None:
        self._players[p.id] = replace(p, cursor=replace(p.cursor, **changes))

    def _select_part(self, p: Player, c: Command, now: float, events: list[str]) -> int:
        self._need_building()
        code = _part_code(c.part_type)
        self._set_cursor(p, part_type=code)
        return 0

    def _move(self, p: Player, c: Command, now: float, events: list[str]) -> int:
        delta = as_cell(c.delta)
        if delta is None or sorted(abs(d) for d in delta) != [0, 0, 1]:
            raise _Rejected(ResultCode.MALFORMED, f"MOVE needs a delta of one cell along one axis, got {c.delta!r}")
        self._need_building()
        cell = tuple(a + d for a, d in zip(p.cursor.cell, delta, strict=True))
        if not self.world.in_bounds(cell):
            raise _Rejected(ResultCode.OUT_OF_BOUNDS, f"cell {cell} is outside the {self.world.size} world")
        self._set_cursor(p, cell=cell)
        return 0

    def _rotate(self, p: Player, c: Command, now: float, events: list[str]) -> int:
        if not integer(c.axis) or c.axis not in (0, 1, 2):
            raise _Rejected(ResultCode.MALFORMED, f"ROTATE axis must be 0, 1 or 2, got {c.axis!r}")
        if not integer(c.turns) or c.turns not in (-1, 1):
            raise _Rejected(ResultCode.MALFORMED, f"ROTATE turns must be -1 or +1, got {c.turns!r}")
        self._need_building()
        self._set_cursor(p, orientation=orientation.turn(p.cursor.orientation, c.axis, c.turns))
        return 0

    def _toggle_mode(self, p: Player, c: Command, now: float, events: list[str]) -> int:
        self._need_building()
        flipped = CursorMode.ROTATE if p.cursor.mode is CursorMode.MOVE else CursorMode.MOVE
        self._set_cursor(p, mode=flipped)
        return 0

    def _cancel(self, p: Player, c: Command, now: float, events: list[str]) -> int:
        self._need_building()
        self._players[p.id] = replace(p, cursor=self._home(p, p.cursor.part_type))
        return 0

    def _commit(self, p: Player, c: Command, now: float, events: list[str]) -> int:
        self._need_building()
        self._need_turn(p, now)
        g = p.cursor
        return self._put(p, g.part_type, g.cell, g.orientation, now, events)

    def _place(self, p: Player, c: Command, now: float, events: list[str]) -> int:
        cell = as_cell(c.cell)
        if cell is None:
            raise _Rejected(ResultCode.MALFORMED, f"PLACE needs a cell of three integers, got {c.cell!r}")
        self._need_building()
        self._need_turn(p, now)
        code = _part_code(c.part_type)
        try:
            orient = _resolve_orientation(c.orientation)
        except orientation.InvalidOrientation as exc:
            raise _Rejected(ResultCode.INVALID_ORIENTATION, str(exc)) from None
        return self._put(p, code, cell, orient, now, events)

    def _put(self, p: Player, code: int, cell: Cell, orient: int, now: float, events: list[str]) -> int:
        try:
            part = self.world.place(code, cell, orient, owner=p.id)
        except PlacementError as exc:
            raise _Rejected(exc.code, exc.reason) from None
        events.append(f"{p.name} placed {part.type.name} #{part.id} at {part.cell}")
        self._end_turn(now, events, placed=True)
        return part.id

    def _undo(self, p: Player, c: Command, now: float, events: list[str]) -> int:
        self._need_building()
        self._need_turn(p, now)
        own = self.world.owned_by(p.id)
        if not own:
            raise _Rejected(ResultCode.NOTHING_TO_UNDO, f"{p.name} has no part standing to undo")
        part = self.world.remove(own[-1].id)
        self._players[p.id] = replace(p, undos=p.undos + 1)
        events.append(f"{p.name} undid {part.type.name} #{part.id} (−{self.config.undo_penalty_m3 * 1e3:g} L)")
        return part.id

    def _pass(self, p: Player, c: Command, now: float, events: list[str]) -> int:
        self._need_building()
        self._need_turn(p, now)
        events.append(f"{p.name} passed")
        self._end_turn(now, events)
        return 0

    def _request_rain(self, p: Player, c: Command, now: float, events: list[str]) -> int:
        if self._phase is Phase.RAINING:
            raise _Rejected(ResultCode.RAIN_ALREADY, "it is already raining")
        self._need_building()
        if self.config.rain_rule is RainRule.ANY:
            self._start_rain(now, f"{p.name} called the rain", events)
            return 0
        if p.ready:
            raise _Rejected(ResultCode.RAIN_ALREADY, f"{p.name} has already asked for rain")
        self._players[p.id] = replace(p, ready=True)
        events.append(f"{p.name} is ready for rain")
        self._maybe_rain_all_ready(now, events)
        return 0

    def _maybe_rain_all_ready(self, now: float, events: list[str]) -> None:
        active = [self._players[pid] for pid in self.seat_order if self._players[pid].active]
        if self._phase is Phase.BUILDING and active and all(q.ready for q in active):
            self._start_rain(now, "every player is ready", events)

    def _start_rain(self, now: float, why: str, events: list[str]) -> None:
        self._phase = Phase.RAINING
        self._rain_started_at = now
        events.append(f"rain starts ({why}) for {self.config.rain_duration_s:g} s")

    def _leave(self, p: Player, c: Command, now: float, events: list[str]) -> int:
        if p.seat is None:
            self._players[p.id] = replace(p, active=False)
            events.append(f"{p.name} stops watching")
        elif self._phase is Phase.LOBBY:
            del self._players[p.id]
            self._rezone()
            events.append(f"{p.name} left the lobby")
            self._maybe_start(now, events)
        else:
            was_current = self.current_player == p.id
            self._players[p.id] = replace(p, active=False, cursor=None)
            events.append(f"{p.name} left the game")
            if was_current:
                self._end_turn(now, events)
            if self._phase is not Phase.OVER:
                self._maybe_rain_all_ready(now, events)
        return 0

    _HANDLERS = {
        CommandKind.SELECT_PART: _select_part,
        CommandKind.MOVE: _move,
        CommandKind.ROTATE: _rotate,
        CommandKind.TOGGLE_MODE: _toggle_mode,
        CommandKind.COMMIT: _commit,
        CommandKind.CANCEL: _cancel,
        CommandKind.PLACE: _place,
        CommandKind.UNDO: _undo,
        CommandKind.REQUEST_RAIN: _request_rain,
        CommandKind.LEAVE: _leave,
        CommandKind.PASS: _pass,
        CommandKind.READY: _ready,
    }

    def _end_turn(self, now: float, events: list[str], placed: bool = False) -> None:
        self._turn += 1
        self._idle_turns = 0 if placed else self._idle_turns + 1
        order = self.seat_order
        for step in range(1, len(order) + 1):
            seat = (self._turn_seat + step) % len(order)
            if self._players[order[seat]].active:
                self._turn_seat = seat
                self._turn_started_at = now
                events.append(f"{self._players[order[seat]].name}'s turn")
                self._maybe_end_building(now, events)
                return
        self._finish(0, "draw: every player left", events)

    def _maybe_end_building(self, now: float, events: list[str]) -> None:
        """The rain starts by itself once every active seated player let a whole round pass without placing,
        or after ``max_build_turns`` turns (docs/rules.md: every game ends)."""
        if self._phase is not Phase.BUILDING:
            return
        active = sum(self._players[pid].active for pid in self.seat_order)
        limit = self.config.max_build_turns
        if active and self._idle_turns >= active:
            self._start_rain(now, "a whole round passed without a part placed", events)
        elif limit and self._turn >= limit:
            self._start_rain(now, f"{limit} building turns were played", events)

    def _finish(self, winner: int, result: str, events: list[str]) -> None:
        self._phase = Phase.OVER
        self._winner = winner
        self._draw = winner == 0
        self._result = result
        self._turn_seat = None
        self._turn_started_at = None
        events.append(f"game over: {result}")

    # --- time and scores -----------------------------------------------------------

    def _tick(self, now: float, away=(), sim_reporting: bool = False, dismissed=()) -> Outcome:
        events: list[str] = []
        self._dismiss(dismissed, events)
        lobby_deadline = None if self._min_reached_at is None else self._min_reached_at + self.config.start_delay_s
        if self._phase is Phase.LOBBY and lobby_deadline is not None and now >= lobby_deadline:
            self._start(now, events)
        ends = self.rain_ends_at
        if self._phase is Phase.RAINING and now >= ends + self.config.score_wait_s and not sim_reporting:
            why = f"no scores from the simulation for {self.config.score_wait_s:g} s after the rain"
            self._finish(0, f"draw: {why}", events)
        deadline = self.turn_deadline
        if deadline is not None and now >= deadline:
            events.append(f"{self._players[self.current_player].name}'s turn timed out")
            self._end_turn(now, events)
        elif self._passes_away(away):
            events.append(f"{self._players[self.current_player].name} is away: turn passed")
            self._end_turn(now, events)
        self._note_presence(away, events)
        return self._outcome(events) if events else self._unchanged()

    def _dismiss(self, dismissed, events: list[str]) -> None:
        """Forget the spectators a Tick names (no seat, zone or score is lost; the name is free again)."""
        if not isinstance(dismissed, (tuple, list)):
            return
        for pid in dismissed:
            p = self._players.get(pid) if isinstance(pid, int) else None
            if p is not None and p.seat is None:
                del self._players[pid]
                events.append(f"{p.name} stops watching")

    def _note_presence(self, away, events: list[str]) -> None:
        """Tell who went away and who came back since the last Tick (the game's story shows it)."""
        if not isinstance(away, (tuple, list, frozenset, set)):
            return
        now_away = {pid for pid in self.seat_order if pid in away and self._players[pid].active}
        for pid in sorted(now_away - self._away):
            events.append(f"{self._players[pid].name} is away")
        for pid in sorted(self._away - now_away):
            events.append(f"{self._players[pid].name} is back")
        self._away = now_away

    def _passes_away(self, away) -> bool:
        """Whether the current player is away while some other active seated player is not (module docstring)."""
        if self.current_player == 0 or not isinstance(away, (tuple, list, frozenset, set)):
            return False
        present = [pid for pid in self.seat_order if self._players[pid].active and pid not in away]
        return self.current_player in away and bool(present)

    def _scores(self, r: ScoreReport) -> Outcome:
        now = _check_now(r.now)
        volumes = r.volumes
        if not isinstance(volumes, Mapping) or not finite_number(r.delivered) or r.delivered < 0:
            return self._unchanged(ResultCode.MALFORMED, "scores need a mapping of volumes and a finite delivered >= 0")
        if not finite_number(r.sim_time) or r.sim_time < 0 or r.rain_over not in (None, True, False):
            return self._unchanged(ResultCode.MALFORMED, f"scores need a finite sim_time >= 0, got {r.sim_time!r}")
        for pid, v in volumes.items():
            seated = pid in self._players and self._players[pid].seat is not None
            if not seated or not finite_number(v) or not 0 <= v <= r.delivered:
                return self._unchanged(ResultCode.MALFORMED, f"bad volume {v!r} m³ for player {pid!r}")
        if self._phase is not Phase.RAINING:
            return self._unchanged(ResultCode.WRONG_PHASE, "scores only count while it rains")
        rain_over = (now >= self.rain_ends_at) if r.rain_over is None else bool(r.rain_over)
        if not rain_over:
            return self._unchanged()  # docs/rules.md: the verdict waits for the tally, however the game stands
        events: list[str] = []
        self._finish(*self.verdict(volumes, r.delivered), events)
        self._decided_sim_time = float(r.sim_time)
        return self._outcome(events)

    def verdict(self, volumes: Mapping[int, float], delivered: float) -> tuple[int, str]:
        """The winner (0: a draw) and the result line for the final tally of the rain (docs/rules.md)."""
        if delivered < self.config.min_delivered_m3:
            why = f"only {delivered:.3f} of the {self.config.min_delivered_m3:g} m³ needed reached the ground"
            return 0, f"draw: {why}"
        best = self._unique_leader(self.standings(volumes, delivered))
        if best is None or best.score <= best.fair_share * (1 + self.config.margin):
            return 0, f"draw: nobody beat their fair share by {self.config.margin:.0%}"
        name = self._players[best.player].name
        return (
            best.player,
            f"{name} wins with {best.score:.3f} m³, {best.ratio:.0%} of a fair share of {best.fair_share:.3f} m³",
        )

    @staticmethod
    def _unique_leader(standings: list[Standing]) -> Standing | None:
        if not standings:
            return None
        top = max(s.ratio for s in standings)
        leaders = [s for s in standings if s.ratio == top]
        return leaders[0] if len(leaders) == 1 else None

    # --- value semantics -------------------------------------------------------------

    def to_dict(self) -> dict:
        """JSON-able snapshot of the whole state."""
        return {
            "format": STATE_FORMAT,
            "config": self.config.to_dict(),
            "world": self.world.to_dict(),
            "players": [_player_to_dict(p) for p in self.players],
            "next_player_id": self._next_player_id,
            "phase": int(self._phase),
            "turn": self._turn,
            "turn_seat": self._turn_seat,
            "idle_turns": self._idle_turns,
            "turn_started_at": self._turn_started_at,
            "min_reached_at": self._min_reached_at,
            "rain_started_at": self._rain_started_at,
            "winner": self._winner,
            "draw": self._draw,
            "result": self._result,
            "decided_sim_time": self._decided_sim_time,
            "told": self._told,
            "away": sorted(self._away),
            "story": [[t.index, t.player, t.part, t.text] for t in self._story],
        }

    @classmethod
    def from_dict(cls, data: Mapping) -> Game:
        """Inverse of :meth:`to_dict`; raises ValueError on data it did not write."""
        try:
            if data["format"] != STATE_FORMAT:
                raise ValueError(f"unknown state format {data['format']!r}")
            game = cls(GameConfig.from_dict(data["config"]))
            game.world = World.from_dict(data["world"])
            if game.world.size != game.config.size:
                raise ValueError(f"world size {game.world.size} differs from the config's {game.config.size}")
            players = [_player_from_dict(d) for d in data["players"]]
            game._players = {p.id: p for p in players}
            game._next_player_id = int(data["next_player_id"])
            game._phase = Phase(data["phase"])
            game._turn = int(data["turn"])
            game._turn_seat = data["turn_seat"]
            game._idle_turns = int(data.get("idle_turns", 0))
            game._turn_started_at = data["turn_started_at"]
            game._min_reached_at = data["min_reached_at"]
            game._rain_started_at = data["rain_started_at"]
            game._winner = int(data["winner"])
            game._draw = bool(data["draw"])
            game._result = str(data["result"])
            game._decided_sim_time = float(data.get("decided_sim_time", 0.0))
            game._told = int(data.get("told", 0))
            game._away = {int(pid) for pid in data.get("away", ())}
            game._story = [Told(int(i), int(who), int(part), str(text)) for i, who, part, text in data.get("story", ())]
        except (KeyError, TypeError) as exc:
            raise ValueError(f"not a serialised game: {exc!r}") from None
        return game

    def clone(self) -> Game:
        return Game.from_dict(self.to_dict())

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Game) and self.to_dict() == other.to_dict()

    __hash__ = None  # mutable value


def _unstorable(c: Command) -> tuple[ResultCode, str] | None:
    """Why a command could not be journalled exactly — a float that is not finite in any field, whatever
    the kind (JSON holds no NaN, and every field is stored) — or None: what the rules accept can be written.
    A non-finite quaternion is INVALID_ORIENTATION, anything else MALFORMED."""
    for name in ("part_type", "axis", "turns", "delta", "cell", "orientation"):
        value = getattr(c, name)
        values = value if isinstance(value, (tuple, list)) else (value,)
        if any(isinstance(v, float) and not math.isfinite(v) for v in values):
            code = ResultCode.INVALID_ORIENTATION if name == "orientation" else ResultCode.MALFORMED
            return code, f"{name} holds a number that is not finite: {value!r}"
    return None


def _part_code(value) -> int:
    if integer(value) and value in BY_CODE:
        return value
    raise _Rejected(ResultCode.UNKNOWN_PART, f"unknown part type code {value!r}; known: {sorted(BY_CODE)}")


def _resolve_orientation(value) -> int:
    """An orientation index, or a quaternion (x, y, z, w) that is exactly one of the 24; raises InvalidOrientation."""
    if integer(value):
        return orientation.check_index(value)
    if isinstance(value, Sequence) and not isinstance(value, (str, bytes)) and len(value) == 4:
        return orientation.from_quaternion(value)
    raise orientation.InvalidOrientation(f"an orientation is an index 0..23 or a quaternion, got {value!r}")


def _player_to_dict(p: Player) -> dict:
    d = {
        "id": p.id,
        "name": p.name,
        "seat": p.seat,
        "zone": None if p.zone is None else [p.zone.owner, list(p.zone.min_cell), list(p.zone.max_cell)],
        "active": p.active,
        "undos": p.undos,
        "ready": p.ready,
        "last_seq": p.last_seq,
        "tokens": p.tokens,
        "token_time": p.token_time,
        "cursor": None,
    }
    if p.cursor is not None:
        c = p.cursor
        d["cursor"] = {
            "part_type": c.part_type,
            "cell": list(c.cell),
            "orientation": c.orientation,
            "mode": int(c.mode),
        }
    return d


def _player_from_dict(d: Mapping) -> Player:
    zone = None if d["zone"] is None else Zone(d["zone"][0], tuple(d["zone"][1]), tuple(d["zone"][2]))
    cursor = None
    if d["cursor"] is not None:
        c = d["cursor"]
        cursor = Cursor(c["part_type"], tuple(c["cell"]), c["orientation"], CursorMode(c["mode"]))
    fields_ = {k: d[k] for k in ("id", "name", "seat", "active", "undos", "ready", "last_seq", "tokens", "token_time")}
    return Player(**fields_, zone=zone, cursor=cursor)
