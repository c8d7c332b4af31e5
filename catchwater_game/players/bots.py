"""Scripted players: strategies as pure functions, and the loop that plays one through the client.

A strategy is ``strategy(world, mine, rivals, rng) -> Placement | None`` (None: pass): the
pure :class:`~catchwater_model.world.World`, this bot's ground zone (its
``owner`` is the bot's player id), the rivals' zones, and an injected
``random.Random`` (open_spiel's bots take their randomness the same way). It
returns one absolute placement, or None when no free cell is left. It reads
nothing else, so it is tested without ROS; :class:`BotPlayer` plays it
through the same :class:`~catchwater_game.players.client.GameClient` people use, so
bots obey the same rules and keys.

``greedy`` tries to win. Scoring counts water that reaches one's own ground
(docs/rules.md), so it, in order:

1. extends its unfinished catcher networks by one pipe toward a cell of its
   own zone on the ground, ending in a connector pointing down at z = 0;
2. puts a horizontal catcher right above a rival's catcher (stealing its
   rain), the side connector toward a free cell with a path to its zone;
3. otherwise starts a horizontal catcher over a rival's zone, where the
   column above is open to the rain, with the shortest path home;
4. and passes when none of these is left (a whole round of passes starts the rain).

Pipes only run sideways or down, so the game's flow rule (all flow goes down
if a part can, else sideways) carries the water along them.
"""

from __future__ import annotations

import random
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import cache

from catchwater_game.players.client import ClientError, world_from_msg
from catchwater_model import orientation
from catchwater_model.parts import CATALOGUE, UP
from catchwater_model.world import Cell, Vec, World, Zone
from catchwater_msgs_py.codes import CommandKind, Phase

DOWN: Vec = (0, 0, -1)
HORIZONTAL: tuple[Vec, ...] = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0))
#: Directions a pipe may run in: water never has to climb.
PIPE_STEPS: tuple[Vec, ...] = (*HORIZONTAL, DOWN)


@dataclass(frozen=True)
class Placement:
    """One absolute PLACE: a catalogue part name, a cell and an orientation index."""

    part: str
    cell: Cell
    orientation: int


Strategy = Callable[[World, Zone, Sequence[Zone], random.Random], Placement | None]


def _add(a: Cell, b: Vec) -> Cell:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _neg(v: Vec) -> Vec:
    return (-v[0], -v[1], -v[2])


def in_zone(zone: Zone, cell: Cell) -> bool:
    """Whether the ground column of ``cell`` lies in ``zone``."""
    return zone.min_cell[0] <= cell[0] < zone.max_cell[0] and zone.min_cell[1] <= cell[1] < zone.max_cell[1]


@cache
def _orientation_table(part: str) -> dict[frozenset[Vec], int]:
    """Connector direction set → the first orientation giving it (catchers: only those with the mouth up)."""
    kind = CATALOGUE[part]
    table: dict[frozenset[Vec], int] = {}
    for index in range(orientation.COUNT):
        if kind.mouth is not None and orientation.rotate(index, kind.mouth) != UP:
            continue
        dirs = frozenset(orientation.rotate(index, c) for c in kind.connectors)
        table.setdefault(dirs, index)
    return table


def pipe_between(a: Vec, b: Vec) -> Placement | None:
    """The part and orientation (cell left at the origin) whose two connectors face ``a`` and ``b``."""
    part = "straight" if a == _neg(b) else "elbow"
    index = _orientation_table(part).get(frozenset((a, b)))
    return None if index is None else Placement(part, (0, 0, 0), index)


def catcher_facing(direction: Vec) -> int:
    """Orientation of a horizontal catcher, mouth up, whose connector points along ``direction``."""
    return _orientation_table("horizontal_catcher")[frozenset((direction,))]


def free_cells(world: World) -> list[Cell]:
    nx, ny, nz = world.size
    return [(i, j, k) for i in range(nx) for j in range(ny) for k in range(nz) if world.part_at((i, j, k)) is None]


def _free(world: World, cell: Cell) -> bool:
    return world.in_bounds(cell) and world.part_at(cell) is None


def path_home(world: World, start: Cell, zone: Zone) -> list[Cell] | None:
    """Shortest chain of free cells from ``start`` to a ground cell of ``zone``, stepping sideways or down."""
    if not _free(world, start):
        return None
    previous: dict[Cell, Cell | None] = {start: None}
    queue = deque([start])
    while queue:
        cell = queue.popleft()
        if cell[2] == 0 and in_zone(zone, cell):
            path = [cell]
            while previous[path[-1]] is not None:
                path.append(previous[path[-1]])
            return path[::-1]
        for step in PIPE_STEPS:
            nxt = _add(cell, step)
            if nxt not in previous and _free(world, nxt):
                previous[nxt] = cell
                queue.append(nxt)
    return None


def _first_pipe(entry: Vec, path: list[Cell]) -> Placement | None:
    """The part for ``path[0]``: water comes in through ``entry`` and leaves toward path[1], or down into the ground."""
    cell = path[0]
    leave = DOWN if len(path) == 1 else tuple(b - a for a, b in zip(cell, path[1], strict=True))
    shape = pipe_between(entry, leave)
    return None if shape is None else Placement(shape.part, cell, shape.orientation)


def component_of(world: World, part_id: int) -> set[int]:
    """Every part linked, directly or through others, to ``part_id``."""
    seen = {part_id}
    stack = [part_id]
    while stack:
        current = stack.pop()
        for connector in range(len(world.parts[current].directions)):
            end = world.link_of(current, connector)
            if end is not None and end.part not in seen:
                seen.add(end.part)
                stack.append(end.part)
    return seen


def delivers_home(world: World, component: Iterable[int], zone: Zone) -> bool:
    """Whether some part of the network drains straight down into ``zone``'s ground."""
    for part_id in component:
        part = world.parts[part_id]
        for connector, direction in enumerate(part.directions):
            at_ground = direction == DOWN and part.cell[2] == 0
            if at_ground and world.link_of(part_id, connector) is None and in_zone(zone, part.cell):
                return True
    return False


def _extend(world: World, component: set[int], mine: Zone) -> Placement | None:
    """The next pipe from an open sideways or downward connector of the bot's own parts toward home."""
    best: tuple[int, Placement] | None = None
    for part_id in sorted(component):
        part = world.parts[part_id]
        if part.owner != mine.owner:
            continue
        for connector, direction in enumerate(part.directions):
            if direction == UP or world.link_of(part_id, connector) is not None:
                continue
            path = path_home(world, _add(part.cell, direction), mine)
            pipe = None if path is None else _first_pipe(_neg(direction), path)
            if pipe is not None and (best is None or len(path) < best[0]):
                best = (len(path), pipe)
    return None if best is None else best[1]


def _open_sky(world: World, cell: Cell) -> bool:
    """Nothing above ``cell``: rain falls into a catcher placed there."""
    return all(world.part_at((cell[0], cell[1], k)) is None for k in range(cell[2] + 1, world.size[2]))


def _catcher_at(world: World, cell: Cell, mine: Zone, rng: random.Random) -> tuple[int, Placement] | None:
    """A horizontal catcher at ``cell`` whose connector leads to the shortest free path home, and that length."""
    options = []
    for direction in HORIZONTAL:
        path = path_home(world, _add(cell, direction), mine)
        if path is not None:
            options.append((len(path), rng.random(), Placement("horizontal_catcher", cell, catcher_facing(direction))))
    if not options:
        return None
    length, _, placement = min(options, key=lambda o: (o[0], o[1]))
    return length, placement


def random_strategy(world: World, mine: Zone, rivals: Sequence[Zone], rng: random.Random) -> Placement | None:
    """Any legal placement, uniformly: a random free cell, part and orientation."""
    cells = free_cells(world)
    if not cells:
        return None
    cell = rng.choice(cells)
    part = rng.choice(list(CATALOGUE))
    return Placement(part, cell, rng.randrange(orientation.COUNT))


def greedy_strategy(world: World, mine: Zone, rivals: Sequence[Zone], rng: random.Random) -> Placement | None:
    """Finish own networks, then cover rivals' catchers, then catch the rain over rivals' ground (module docstring)."""
    for part in world.owned_by(mine.owner):
        if not part.type.is_catcher:
            continue
        network = component_of(world, part.id)
        if not delivers_home(world, network, mine):
            step = _extend(world, network, mine)
            if step is not None:
                return step

    rival_owners = {z.owner for z in rivals}
    covers = []
    for part in world.parts.values():
        above = _add(part.cell, UP)
        if part.owner in rival_owners and part.type.is_catcher and _free(world, above) and _open_sky(world, above):
            option = _catcher_at(world, above, mine, rng)
            if option is not None:
                covers.append(option)
    if covers:
        return min(covers, key=lambda o: o[0])[1]

    starts = []
    for cell in free_cells(world):
        if any(in_zone(z, cell) for z in rivals) and _open_sky(world, cell):
            option = _catcher_at(world, cell, mine, rng)
            if option is not None:
                starts.append((option[0], -cell[2], rng.random(), option[1]))
    if starts:
        return min(starts, key=lambda o: o[:3])[3]
    return None


STRATEGIES: dict[str, Strategy] = {"random": random_strategy, "greedy": greedy_strategy}


#: Seconds between re-checks while waiting for a turn (the wait also wakes on every message).
POLL_S = 0.5
#: A placement is not sent with less than this many seconds of the turn left (it would arrive too late).
DEADLINE_MARGIN_S = 0.5
#: Refusals in a row after which the bot plays a random placement instead (e.g. the strategy keeps hitting a rule).
MAX_REFUSALS = 3
#: Seconds to wait for a restarted game server before the next try, and how many tries an answer is waited for.
RECONNECT_TIMEOUT_S = 30.0
MAX_ANSWER_WAITS = 5


class BotPlayer:
    """Plays a strategy through a joined GameClient until the game is over (or ``stop`` is set)."""

    def __init__(
        self,
        client,
        strategy: Strategy,
        rng: random.Random,
        *,
        rain_after: int | None = None,
        think_s: float = 0.0,
        max_parts: int | None = None,
        build_in_rain: bool = True,
        log=print,
    ):
        self.client = client
        self.think_s = think_s
        self.max_parts = max_parts
        #: False: stop building once it rains (a structure fixed during the rain makes a replay's scores exact).
        self.build_in_rain = build_in_rain
        self.strategy = strategy
        self.rng = rng
        self.rain_after = rain_after
        self.log = log
        self.placed = 0
        self._refusals = 0
        self._asked_rain = False
        self._said_ready = False
        self._idle_reason = ""
        #: GameState's ``turn`` when this bot last ended a turn: until a GameState counts past it, the one in
        #: hand is from before the bot's own placement, and its "your turn" is stale.
        self._acted_turn = -1

    def _world_current(self) -> bool:
        state, world = self.client.game_state, self.client.world
        return state is not None and world is not None and world.revision >= state.world_revision

    def _turn_fresh(self) -> bool:
        """The authoritative GameState says it is this bot's turn, and it is a turn the bot has not played."""
        state = self.client.game_state
        return self.client.is_my_turn() and state.turn > self._acted_turn and self._world_current()

    def _time_left(self) -> float | None:
        """Seconds until this turn times out on the server's clock (None: no timeout)."""
        deadline = self.client.game_state.turn_deadline
        if deadline.sec == 0 and deadline.nanosec == 0:
            return None
        return deadline.sec + deadline.nanosec * 1e-9 - time.time()

    def _ready(self) -> bool:
        return self.client.is_over() or self._turn_fresh()

    def play(self, stop=None):
        """Take turns until the game is over; the final GameState, or None when stopped first (``stop``, a signal)."""

        me = self.client.seat.player_id
        while not self.client.stopped and (stop is None or not stop.is_set()):
            self._say_ready(stop)
            if not self.client.wait_for(self._ready, POLL_S):
                continue
            if self.client.is_over():
                return self.client.game_state
            if self.think_s > 0 and self.client.wait_for(self.client.is_over, self.think_s):
                continue
            if not self._turn_fresh():
                continue  # the turn passed while thinking (a timeout): nothing may be sent now
            # Ask on one's own turn after the N-th part, so every rival has had its turn to build as well.
            self._maybe_rain(CommandKind.REQUEST_RAIN)
            if self.max_parts is not None and self.placed >= self.max_parts:
                self._pass(f"placed all {self.max_parts} parts; passing", stop)
                continue
            if not self.build_in_rain and self.client.game_state.raining:
                self._pass("it rains: building no more; passing", stop)
                continue
            world_msg = self.client.world
            zones = self.client.zones()
            mine = next((z for z in zones if z.owner == me), None)
            if mine is None:
                raise RuntimeError(f"the game state has no zone for player {me}")
            rivals = [z for z in zones if z.owner != me]
            strategy = self.strategy if self._refusals < MAX_REFUSALS else random_strategy
            placement = strategy(world_from_msg(world_msg), mine, rivals, self.rng)
            if placement is None:
                self._pass("nothing useful left to place; passing", stop)
                continue
            left = self._time_left()
            if left is not None and left < DEADLINE_MARGIN_S:
                self._idle(f"only {left:.1f} s of the turn left; letting it pass")
                continue
            turn = self.client.game_state.turn
            result = self._answer(self.client.place(placement.part, placement.cell, placement.orientation), stop)
            if result is None:
                continue
            if result.accepted:
                self.placed += 1
                self._refusals = 0
                self._acted_turn = turn
                self.log(f"placed {placement.part} at {placement.cell} orientation {placement.orientation}")
                revision = result.world_revision
                self.client.wait_for(lambda r=revision: self.client.world.revision >= r, POLL_S)
            else:
                self._refusals += 1
                self.log(f"placement {placement} refused: {result.reason}")
                seen = self.client.updates
                self.client.wait_for(lambda s=seen: self.client.updates > s, POLL_S)
        return None

    def _answer(self, seq: int, stop):
        """The server's answer to ``seq``, waiting through a restart of the server or a link that is down (the
        client sends the command again, same seq, once matched); None if the bot is stopped or gives up."""

        for _ in range(MAX_ANSWER_WAITS):
            try:
                return self.client.wait_result(seq)
            except ClientError as exc:
                if self.client.stopped or (stop is not None and stop.is_set()):
                    return None
                self.log(f"{exc}; waiting for the server")
                self.client.wait_connected(RECONNECT_TIMEOUT_S)
        return None

    def _say_ready(self, stop) -> None:
        """In the lobby, say READY once: a table of bots starts as soon as everyone expected sits down."""

        state = self.client.game_state
        if self._said_ready or state is None or state.phase != Phase.LOBBY:
            return
        if not any(p.id == self.client.seat.player_id for p in state.players):
            return  # a GameState from before this bot's join: its join may have filled the table and started it
        if state.turn_deadline.sec == 0 and state.turn_deadline.nanosec == 0:
            return  # no start delay runs yet (too few seated): nothing waits for this bot's word
        result = self._answer(self.client.simple(CommandKind.READY), stop)
        self._said_ready = True
        if result is not None:
            self.log("ready to start" if result.accepted else f"ready refused: {result.reason}")

    def _pass(self, why: str, stop) -> None:
        """End this turn with PASS (a whole round of passes starts the rain); say why once. In the rain a
        pass would only hand the turn round and round, so the turn times out instead."""

        if self.client.game_state.raining:
            self._idle(why.replace("passing", "letting the turns pass"))
            return
        left = self._time_left()
        if left is not None and left < DEADLINE_MARGIN_S:
            self._idle(f"only {left:.1f} s of the turn left; letting it pass")
            return
        turn = self.client.game_state.turn
        result = self._answer(self.client.simple(CommandKind.PASS), stop)
        self._idle(why)
        if result is not None and not result.accepted:
            self.log(f"pass refused: {result.reason}")
        self._acted_turn = turn

    def _idle(self, why: str) -> None:
        """Stay silent on this turn (it times out); say why once. The turn counts as played, so the bot
        waits for the next one instead of thinking again."""
        if why != self._idle_reason:
            self.log(why)
            self._idle_reason = why
        self._acted_turn = self.client.game_state.turn

    def _maybe_rain(self, request_rain) -> None:

        state = self.client.game_state
        due = self.rain_after is not None and self.placed >= self.rain_after
        if not due or self._asked_rain or state.raining:
            return
        try:
            result = self.client.request(request_rain)
        except ClientError as exc:
            self.log(f"rain request unanswered ({exc}); asking again on the next turn")
            return
        self._asked_rain = True
        self.log("asked for rain: " + ("it starts" if result.accepted else result.reason))
