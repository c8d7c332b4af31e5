"""The keyboard player: a curses status screen over the shared GameClient.

The terminal holds no 3D view: the Rerun viewer is the view (the viz bridge
draws this player's ghost there, its mouse camera is the game's default viewpoint
control), and the screen says so. The terminal shows whose turn it is and
the time left (highlighted, with the terminal bell, at 10 s and at 3 s; a
turn that timed out is reported), the selected part, its cell and legality
(from Cursors), the ghost's open connectors in the view's words
(:data:`catchwater_game.keymap.VIEW_WORDS`) and which would link, the cell
its lowest connector leads to, a top-down map of the ghost's layer, one's
last part and its links, a refusal for a few seconds, and the scores; the
key help for the current mode is always on the bottom row (two rows on a
narrow terminal).

Keys are interpreted by :mod:`catchwater_game.keymap` in the mode this
client is in: Tab flips it at once (so a fast Tab-F turns rather than moves)
and sends TOGGLE_MODE, and a refused toggle flips it back. Selecting a part
also turns the ghost to that part's orientation (:mod:`catchwater_game.ghost`:
the default, or the player's own for a type turned before), and after an
accepted commit the ghost moves to the nearest free cell that would link to
the part just placed.
"""

from __future__ import annotations

import curses
import textwrap
import time
from dataclasses import dataclass

from catchwater_game import ghost, keymap
from catchwater_game.client import GameClient, describe_result, world_from_msg
from catchwater_model import orientation
from catchwater_model.parts import BY_CODE, by_name, name_of
from catchwater_model.world import World, Zone
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import NO_SEAT, CommandKind, CursorMode, Phase
from catchwater_msgs_py.lobby import lobby_line
from catchwater_sim.flow import FlowParams
from catchwater_sim.flow.destinations import GROUND, SPILL, ways_out
from catchwater_sim.flow.topology import Topology

#: Screen refresh period while no key is pressed, milliseconds.
REFRESH_MS = 100
#: How long curses waits after Esc for the rest of an escape sequence, milliseconds.
ESCAPE_DELAY_MS = 25
LITRES_PER_M3 = 1000.0
VIEW_NOTE = "3D view: the Rerun viewer (the viz bridge draws your ghost there; drag the mouse to look around)."
#: Seconds a refusal stays on screen.
REFUSAL_SHOW_S = 4.0
#: Seconds a notice (a timed-out turn) stays on screen.
NOTICE_SHOW_S = 8.0
#: Seconds left in one's turn at which the screen warns (highlight and bell), once each per turn.
WARN_AT_S = (10.0, 3.0)
#: Seconds the client waits for its commands' answers and a fresh cursor before it turns a selected part.
SETTLE_S = 1.0
#: Rows from which the screen also shows the parts' key legend and the note on the 3D view (the key help
#: names the part keys too, so a 24-row screen gives those rows to the game's log).
TALL_ROWS = 32
#: Seconds Q waits for the server to take one's LEAVE (after the game, Q leaves at once).
LEAVE_WAIT_S = 1.0


@dataclass(frozen=True)
class Screen:
    """Everything one frame shows, gathered from the client (plain data, so rendering is testable).

    ``rejection`` is the refusal to show (None once it has been shown long enough), ``world`` the pure
    World (None before the first), ``notice`` a line such as a timed-out turn."""

    name: str
    seat: object
    state: object
    cursor: object
    scores: object
    rejection: object
    mode: CursorMode
    note: str = ""
    world: World | None = None
    notice: str = ""
    #: Layers above (+) or below (−) the ghost's that the map shows ([ and ]).
    look: int = 0


def seconds_left(deadline, now_s: float) -> float | None:
    """Seconds until a GameState ``turn_deadline`` (wall clock), None when the turn has no timeout."""
    if deadline is None or (deadline.sec == 0 and deadline.nanosec == 0):
        return None
    return max(0.0, deadline.sec + deadline.nanosec * 1e-9 - now_s)


def _my_id(screen: Screen) -> int | None:
    return screen.seat.player_id if screen.seat is not None else None


def my_turn_left(screen: Screen, now_s: float) -> float | None:
    """Seconds left in this player's turn, None when it is not their turn (or the turn has no timeout)."""
    state = screen.state
    if state is None or Phase(state.phase) not in (Phase.BUILDING, Phase.RAINING):
        return None
    if state.current_player != _my_id(screen):
        return None
    return seconds_left(state.turn_deadline, now_s)


def hurry(screen: Screen, now_s: float) -> bool:
    """Whether the turn line is highlighted: one's own turn with WARN_AT_S[0] seconds or less left."""
    left = my_turn_left(screen, now_s)
    return left is not None and left <= WARN_AT_S[0]


def _zones_line(state) -> list[str]:
    """Every seated player's ground, once building has divided it: ``Zones: 1 alice x0-1 | 2 bob x2-3``."""
    if state is None or Phase(state.phase) is Phase.LOBBY:
        return []
    seated = sorted((p for p in state.players if p.seat != NO_SEAT), key=lambda p: p.seat)
    spans = [f"{p.seat + 1} {p.name} x{p.zone.min_cell[0]}-{p.zone.max_cell[0] - 1}" for p in seated]
    return ["Zones: " + " | ".join(spans)] if spans else []


def _turn_line(screen: Screen, names: dict[int, str], now_s: float) -> str:
    state = screen.state
    if state is None:
        return "Waiting for the game server's state..."
    phase = Phase(state.phase)
    if phase is Phase.OVER:
        winner = names.get(state.winner, f"player {state.winner}") if state.winner else None
        verdict = f"{winner} wins" if winner else ("a draw" if state.draw else "over")
        return f"GAME OVER: {verdict}. {state.result}".rstrip()
    if phase is Phase.LOBBY:
        return lobby_line(state, now_s)
    mine = state.current_player == _my_id(screen)
    whose = "YOUR TURN" if mine else f"{names.get(state.current_player, '-')}'s turn"
    left = seconds_left(state.turn_deadline, now_s)
    timer = f" ({left:.0f} s left)" if left is not None else ""
    if mine and left is not None and left <= WARN_AT_S[0]:
        timer += "  HURRY: commit with Enter or the turn passes"
    rain = "raining" if state.raining else "dry"
    return f"{phase.name.lower()}  turn {state.turn}  {whose}{timer}  [{rain}]"


def _cursor_line(screen: Screen) -> str:
    cursor = screen.cursor
    if cursor is None:
        return f"Cursor: none yet (mode {screen.mode.name.lower()})"
    part = name_of(cursor.part_type)
    cell = tuple(int(v) for v in cursor.cell)
    legality = f"legal, {len(cursor.links)} link(s)" if cursor.legal else f"ILLEGAL: {cursor.reason}"
    return f"Part {part}  cell {cell}  -- {legality}"


def _ground_of(world: World, cell, state) -> str:
    """Whose ground zone the column of ``cell`` stands on."""
    for p in state.players if state is not None else ():
        if p.seat == NO_SEAT:
            continue
        z = p.zone
        if z.min_cell[0] <= cell[0] < z.max_cell[0] and z.min_cell[1] <= cell[1] < z.max_cell[1]:
            return f"above {p.name}'s ground"
    return "above no one's ground"


def _whose(owner: int | None, me: int | None, names: dict[int, str]) -> str:
    if owner is None:
        return "no one's"
    return "your" if owner == me else f"{names.get(owner, f'player {owner}')}'s"


#: (the world's parts, the ghost, the zones, the player) → ways out: the screen redraws ten times a second.
_WAYS_CACHE: dict[tuple, object] = {}


def _ways_out(world: World, part: int, cell, orient: int, zones: tuple, me: int):
    """The flow network's ways out for the ghost placed as it stands (None where it cannot be placed)."""
    standing = tuple((q.id, q.type.code, q.cell, q.orientation, q.owner) for q in world.parts.values())
    key = (world.size, standing, part, cell, orient, zones, me)
    if key not in _WAYS_CACHE:
        if len(_WAYS_CACHE) > 256:
            _WAYS_CACHE.clear()
        _WAYS_CACHE[key] = _ways_out_now(world, part, cell, orient, zones, me)
    return _WAYS_CACHE[key]


def _ways_out_now(world: World, part: int, cell, orient: int, zones: tuple, me: int):
    if not world.can_place(part, cell, orient).ok:
        return None
    trial = world.clone()
    placed = trial.place(part, cell, orient, owner=me)
    topology = Topology(trial.parts.values(), trial.links(), trial.size, zones, FlowParams())
    return ways_out(topology, placed.id)


def _drain_line(screen: Screen, names: dict[int, str]) -> str:
    """Where the water the ghost would catch or carry ends up, by the flow network's own rule."""
    cursor, world, state, me = screen.cursor, screen.world, screen.state, _my_id(screen)
    if cursor is None or world is None or state is None or me is None or cursor.part_type not in BY_CODE:
        return "Drains to: -"
    zones = tuple(
        Zone(int(p.id), tuple(p.zone.min_cell), tuple(p.zone.max_cell))
        for p in state.players
        if p.seat != NO_SEAT and p.zone.max_cell[0] > p.zone.min_cell[0]
    )
    cell = tuple(int(v) for v in cursor.cell)
    ways = _ways_out(world, int(cursor.part_type), cell, int(cursor.orientation), zones, me)
    if ways is None:
        return "Drains to: - (it cannot stand there)"
    told = []
    for way in ways:
        if way.kind == GROUND:
            text = f"{_whose(way.owner, me, names)} ground"
        elif way.kind == SPILL and way.onto:
            below = world.parts[way.onto]
            text = f"spills at {way.cell} onto {_whose(below.owner, me, names)} {below.type.name} #{below.id}"
        elif way.kind == SPILL:
            text = f"spills at {way.cell} onto {_whose(way.owner, me, names)} ground"
        else:
            text = "nowhere: it fills (no way out)"
        share = f" {way.share:.0%}" if way.share < 0.995 else ""
        told.append(f"{text}{share}" + (f" ({way.parts} parts)" if way.parts > 1 else ""))
    return "Drains to: " + "; ".join(told)


def _turn_preview(screen: Screen) -> list[str]:
    """In rotate mode, what each rotate key would make of the ghost's connectors, before it is pressed."""
    cursor = screen.cursor
    if screen.mode is not CursorMode.ROTATE or cursor is None or cursor.part_type not in BY_CODE:
        return []
    part, now = BY_CODE[cursor.part_type], int(cursor.orientation)
    told = []
    for key, (axis, turns) in keymap.ROTATIONS.items():
        after = ghost.directions(part, orientation.turn(now, axis, turns))
        told.append(f"{key.upper()}: {', '.join(keymap.VIEW_WORDS[d] for d in after)}")
    return ["Next turn gives: " + " | ".join(told)]


def _ghost_lines(screen: Screen, names: dict[int, str]) -> list[str]:
    """The ghost's connectors in view words (and what each would link to), and where its lowest one leads."""
    cursor, world = screen.cursor, screen.world
    if cursor is None or world is None or cursor.part_type not in BY_CODE:
        return ["Connectors: -", "Lowest end: -", "Drains to: -"]
    part, cell, orient = BY_CODE[cursor.part_type], tuple(int(v) for v in cursor.cell), int(cursor.orientation)
    views = ghost.connector_report(world, part, cell, orient)
    linking = [f"{v.word} to #{v.links_to}" for v in views if v.links_to]
    lines = ["Connectors: " + ghost.describe_connectors(views) + "  | would link: " + (", ".join(linking) or "none")]
    lowest = ghost.lowest_connector(part, cell, orient)
    if lowest is None:
        return [*lines, "Lowest end: none", _drain_line(screen, names)]
    d, target = lowest
    if not world.in_bounds(target):
        what = "outside the world" + (" (onto the ground)" if target[2] < 0 else "")
    else:
        there = world.part_at(target)
        held = "free" if there is None else f"holds {there.type.name} #{there.id}"
        what = f"{held}, {_ground_of(world, target, screen.state)}, height {target[2]}"
    return [*lines, f"Lowest end: {keymap.VIEW_WORDS[d]} -> cell {target}: {what}", _drain_line(screen, names)]


def _last_part_line(screen: Screen, names: dict[int, str]) -> str:
    """One's most recent standing part and its links, in view words."""
    me, world = _my_id(screen), screen.world
    own = world.owned_by(me) if world is not None and me is not None else []
    if not own:
        return "Your last part: none yet"
    part = own[-1]
    linked, open_ = [], []
    for index, d in enumerate(part.directions):
        end = world.link_of(part.id, index)
        if end is None:
            open_.append(keymap.VIEW_WORDS[d])
        else:
            linked.append(f"{keymap.VIEW_WORDS[d]} to #{end.part} ({world.parts[end.part].type.name})")
    return (
        f"Your last part: {part.type.name} #{part.id} at {part.cell} -- linked: {', '.join(linked) or 'nothing'};"
        f" open: {', '.join(open_) or 'none'}"
    )


def _map_lines(screen: Screen, look: int = 0) -> list[str]:
    """The layer map (``look`` layers above the ghost's; [ and ] change it): a head line, then each row after
    its x and the mark of the player whose ground strip it is, then the key to the glyphs."""
    cursor, world, state = screen.cursor, screen.world, screen.state
    if cursor is None or world is None:
        return []
    cell = tuple(int(v) for v in cursor.cell)
    nx, ny, nz = world.size
    k = min(max(cell[2] + look, 0), nz - 1)
    marks = _marks(state)
    layer = ghost.layer_map(world, k, marks, cell if k == cell[2] else None)
    where = "the ghost's" if k == cell[2] else f"looking; ghost at k={cell[2]}"
    head = f"Layer k={k} ({where}) from above, away up, y {ny - 1}..0 left to right; [ ] layers"
    zones = {}
    for p in state.players if state else ():
        if p.seat != NO_SEAT:
            zones.update({i: marks.get(int(p.id), 0) for i in range(p.zone.min_cell[0], p.zone.max_cell[0])})
    rows = [f"  x{i:<2}{zones.get(i, ' ')}| {line}" for i, line in zip(reversed(range(nx)), layer.rows, strict=True)]
    return [head, *rows]


def _map_key() -> str:
    return f"Key: {ghost.glyph_legend()}; then the owner's number; @ ghost; zone's number before |"


def _beside(left: list[str], right: list[str], width: int) -> tuple[list[str], list[str]]:
    """``left`` with the first lines of ``right`` (each wrapped whole to the columns left over) set to its
    right while they fit beside it; the lines of ``right`` that did not fit are returned."""
    column = max((len(line) for line in left), default=0) + 2
    if width - column < 30:
        return left, right
    pieces: list[str] = []
    placed = 0
    for line in right:
        wrapped = _fit(line, width - column)
        if len(pieces) + len(wrapped) > len(left):
            break
        pieces += wrapped
        placed += 1
    out = [
        Marked(line.ljust(column) + piece, getattr(piece, "mark", 0), column) if piece else line
        for line, piece in zip(left, [*pieces, *[""] * (len(left) - len(pieces))], strict=True)
    ]
    return out, right[placed:]


def _whole(lines: list[str], width: int, rows: int) -> list[str]:
    """As many of ``lines`` as fit in ``rows``, each wrapped to ``width`` and shown whole or not at all."""
    out: list[str] = []
    for line in lines:
        wrapped = _fit(line, width)
        if len(out) + len(wrapped) > rows:
            break
        out += wrapped
    return out


def _score_lines(screen: Screen, names: dict[int, str]) -> list[str]:
    scores = screen.scores
    if scores is None or not scores.players:
        return ["Scores: none yet (the rain has not reached the ground)"]
    lines = ["Scores (litres)      volume   fair share   ratio"]
    for p in scores.players:
        name = names.get(p.player, f"player {p.player}")
        lines.append(
            f"  {name:<16} {p.volume * LITRES_PER_M3:9.1f}  {p.fair_share * LITRES_PER_M3:11.1f}  {p.ratio:6.2f}"
        )
    return lines


class Marked(str):
    """A screen line drawn in a player's colour from column ``start`` on: ``mark`` is the player's map mark
    (seat + 1; 0: nobody's)."""

    mark: int
    start: int

    def __new__(cls, text: str, mark: int = 0, start: int = 0):
        line = super().__new__(cls, text)
        line.mark, line.start = mark, start
        return line


def _marks(state) -> dict[int, int]:
    """Player id → the one number a player has on every line of the screen: their seat + 1."""
    return {int(p.id): int(p.seat) + 1 for p in state.players if p.seat != NO_SEAT} if state is not None else {}


def _fit(line: str, width: int) -> list[str]:
    """``line`` wrapped at spaces into lines of at most ``width`` (continued lines indented), keeping its mark;
    a word longer than the width is the only thing ever cut."""
    mark = getattr(line, "mark", 0)
    if len(line) <= width:
        return [line]
    pieces = textwrap.wrap(line, width, subsequent_indent="    ", break_long_words=True, drop_whitespace=True)
    return [Marked(piece, mark) for piece in pieces] or [""]


def _story_lines(screen: Screen, names: dict[int, str]) -> list[Marked]:
    """The game's events (GameState.story), newest first, each after its player's mark (``*``: the game's);
    a placed part still standing also says where its open connectors face, in the view's words."""
    state, world = screen.state, screen.world
    if state is None or not state.story:
        return []
    marks = _marks(state)
    lines = []
    for event in reversed(state.story):
        mark = marks.get(int(event.player), 0)
        text = f"{mark or '*'} {event.text}"
        part = world.parts.get(int(event.part)) if world is not None and event.part else None
        if part is not None and "placed" in event.text:
            ends = [keymap.VIEW_WORDS[d] for i, d in enumerate(part.directions) if world.link_of(part.id, i) is None]
            text += f", open: {', '.join(ends) or 'none'}"
        lines.append(Marked(text, mark))
    return lines


def render(screen: Screen, now_s: float, width: int, height: int = 40) -> tuple[list[str], list[str]]:
    """The body lines and the help lines of one frame for a ``width`` × ``height`` terminal: every line fits
    (long ones wrap at spaces), and the game's log takes the rows the rest leaves (the newest events)."""
    state = screen.state
    names = {} if state is None else {int(p.id): p.name for p in state.players}
    marks = _marks(state)
    seat = screen.seat
    who = screen.name
    if seat is not None and seat.spectator:
        who += " (spectator)"
    elif seat is not None:
        who += f" (player {marks.get(seat.player_id, seat.seat + 1)})"
        me = next((p for p in state.players if p.id == seat.player_id), None) if state else None
        if me is not None:
            zone = me.zone
            who += f"  zone x {zone.min_cell[0]}-{zone.max_cell[0] - 1}, y {zone.min_cell[1]}-{zone.max_cell[1] - 1}"
    refusal = "Refused: " + describe_result(screen.rejection) if screen.rejection is not None else ""
    # One row for a refusal and a notice when there is at most one (the rows below do not jump), two for both.
    messages = [m for m in (refusal, screen.notice) if m] or [""]
    over = state is not None and Phase(state.phase) is Phase.OVER
    if over:
        head = [f"Catchwater -- {who}", _turn_line(screen, names, now_s), *_zones_line(state), *messages]
        tail = _score_lines(screen, names)
        help_lines = ["Q to leave"]
    else:
        head = [
            f"Catchwater -- {who}",
            _turn_line(screen, names, now_s),
            *_zones_line(state),
            _cursor_line(screen),
            *_ghost_lines(screen, names),
            *_turn_preview(screen),
            _last_part_line(screen, names),
            *messages,
        ]
        tail = _score_lines(screen, names)
        help_lines = keymap.help_lines(screen.mode, width)
    story = _story_lines(screen, names)
    story = ["Game log (newest first):", *story] if story else []
    layer = _map_lines(screen, screen.look)
    if layer:
        rows, story = _beside(layer[1:], [_map_key(), *story], width)
        tail += [layer[0], *rows]
    notes = ["Parts: " + keymap.part_legend(), VIEW_NOTE] if height >= TALL_ROWS and not over else []
    if screen.note:
        notes.append(screen.note)
    head, tail, notes, story = (
        [piece for line in part for piece in _fit(line, width)] for part in (head, tail, notes, story)
    )
    room = height - len(help_lines) - len(head) - len(tail) - len(notes)
    return head + tail + story[: max(0, room)] + notes, help_lines


class TurnAlarm:
    """Rings once per threshold of WARN_AT_S as one's turn runs out (pure: fed the seconds left)."""

    def __init__(self, thresholds=WARN_AT_S):
        self.thresholds = tuple(thresholds)
        self._turn = None
        self._rung: set[float] = set()

    def update(self, turn: int | None, left: float | None) -> bool:
        """Whether to ring now; ``left`` is None when it is not one's turn or the turn has no timeout."""
        if turn != self._turn:
            self._turn, self._rung = turn, set()
        if left is None:
            return False
        due = {t for t in self.thresholds if left <= t} - self._rung
        self._rung |= due
        return bool(due)


class TurnWatch:
    """Notices when one's own turn ended without one's commit: it timed out (pure: fed GameStates)."""

    def __init__(self):
        self._mine: tuple[int, object] | None = None  # (turn, deadline) of one's running turn
        self.played: set[int] = set()  # turns in which one's commit was accepted

    def update(self, state, me: int | None, now_s: float) -> str | None:
        """A notice when ``state`` shows one's turn gone by, without a commit, at or after its deadline
        (the server refuses a commit from then on, so nothing else can have ended it), else None."""
        if state is None or me is None:
            return None
        running = Phase(state.phase) in (Phase.BUILDING, Phase.RAINING) and state.current_player == me
        notice = None
        if self._mine is not None and (not running or state.turn != self._mine[0]):
            turn, deadline = self._mine
            left = seconds_left(deadline, now_s)
            over = Phase(state.phase) is Phase.OVER
            if state.turn > turn and turn not in self.played and left is not None and left <= 0 and not over:
                notice = f"Your turn {turn} timed out: no part was committed in time."
        self._mine = (int(state.turn), state.turn_deadline) if running else None
        return notice


class KeyboardPlayer:
    """Turns key presses into the client's commands and tracks the key mode, the ghost's orientation per
    part type, what to show of refusals and notices, and the turn warnings."""

    def __init__(self, client: GameClient, clock=time.monotonic):
        self.client = client
        self.mode = CursorMode.MOVE
        self._mode_synced = False
        self._toggles: list[int] = []
        self.note = ""
        self.look = 0
        self.clock = clock
        self.orientations = ghost.OrientationMemory()
        self.alarm = TurnAlarm()
        self.turns = TurnWatch()
        self._last_seq = 0
        self._answered: tuple[int, int] | None = None  # (last seq, cursor messages seen when its answer came)
        self._cursor_msgs = 0
        self._shown_rejection = None
        self._rejection_since = 0.0
        self._notice, self._notice_until = "", 0.0
        self._commit: tuple[int, int] | None = None  # (seq, turn) of a commit awaiting its answer
        self._follow: tuple[object, int] | None = None  # (accepted result, seq) whose part the ghost follows
        self._world_cache: tuple[int, World] | None = None
        client.listen(topics.CURSORS, self._count_cursors)

    def _count_cursors(self, _msg) -> None:
        self._cursor_msgs += 1

    # --- what the server said ------------------------------------------------

    def sync_mode(self) -> None:
        """Adopt the server's mode once (a rejoin), then undo any toggle the server refused."""
        cursor = self.client.my_cursor()
        if not self._mode_synced and cursor is not None:
            self.mode = CursorMode(cursor.mode)
            self._mode_synced = True
        for seq in list(self._toggles):
            result = self.client.result(seq)
            if result is not None:
                self._toggles.remove(seq)
                if not result.accepted:
                    self._flip()

    def sync(self) -> bool:
        """Everything the UI loop checks between keys; True when the terminal bell should ring."""
        self.sync_mode()
        if self._answered is None and self._last_seq and self.client.result(self._last_seq) is not None:
            self._answered = (self._last_seq, self._cursor_msgs)
        self._follow_commit()
        ring = False
        notice = self.turns.update(self.client.game_state, self._me(), time.time())
        if notice:
            self._notice, self._notice_until, ring = notice, self.clock() + NOTICE_SHOW_S, True
        screen = self.screen()
        if self.alarm.update(screen.state.turn if screen.state else None, my_turn_left(screen, time.time())):
            ring = True
        return ring

    def _me(self) -> int | None:
        return self.client.seat.player_id if self.client.seat is not None else None

    def world(self) -> World | None:
        """The pure World of the latest World message (converted once per revision)."""
        msg = self.client.world
        if msg is None:
            return None
        if self._world_cache is None or self._world_cache[0] != msg.revision:
            self._world_cache = (int(msg.revision), world_from_msg(msg))
        return self._world_cache[1]

    def _follow_commit(self) -> None:
        """After an accepted commit, move the ghost next to the part just placed (ghost.next_cell)."""
        if self._commit is not None:
            seq, turn = self._commit
            result = self.client.result(seq)
            if result is None:
                return
            self._commit = None
            if result.accepted:
                self.turns.played.add(turn)
                self._follow = (result, seq)
        if self._follow is None:
            return
        result, seq = self._follow
        world = self.world()
        if world is None or world.revision < result.world_revision:
            return  # the World with the new part is on its way
        self._follow = None
        placed = world.parts.get(int(result.part_id))
        if placed is None or self._last_seq != seq:
            return  # undone already, or the player moved on by hand
        target = ghost.next_cell(world, placed, placed.type, placed.orientation)
        if target is not None:
            for delta in ghost.move_path(placed.cell, target):
                self._send(CommandKind.MOVE, delta=delta)

    def _send(self, kind: CommandKind, **fields) -> int:
        self._last_seq = self.client.send(kind, **fields)
        self._answered = None
        return self._last_seq

    def _settled_cursor(self):
        """This player's cursor once the server has answered every command sent and published the cursor
        after (waiting at most SETTLE_S), so that its orientation includes every turn asked for. Between
        keys the UI loop notes the answer (``sync``), so a player who pauses does not wait here."""
        last = self._last_seq
        if last and not (self._answered is not None and self._cursor_msgs > self._answered[1]):
            self.client.wait_for(lambda: self.client.result(last) is not None, SETTLE_S)
            seen = self._cursor_msgs if self._answered is None else self._answered[1]
            self.client.wait_for(lambda: self._cursor_msgs > seen, SETTLE_S)
        return self.client.my_cursor()

    def _select(self, part: str) -> None:
        code = by_name(part).code
        cursor = self._settled_cursor()
        self._send(CommandKind.SELECT_PART, part_type=code)
        if cursor is None:
            return
        target = self.orientations.select(int(cursor.part_type), int(cursor.orientation), code)
        for axis, turns in ghost.rotation_path(int(cursor.orientation), target):
            self._send(CommandKind.ROTATE, axis=axis, turns=turns)

    def _cancel(self) -> None:
        """Esc: the server takes the ghost home (unturned); then it turns to its part's default orientation."""
        cursor = self._settled_cursor()
        self._send(CommandKind.CANCEL)
        if cursor is None:
            return
        for axis, turns in ghost.rotation_path(orientation.IDENTITY, self.orientations.reset(int(cursor.part_type))):
            self._send(CommandKind.ROTATE, axis=axis, turns=turns)

    # --- keys ------------------------------------------------------------------

    def _flip(self) -> None:
        self.mode = CursorMode.ROTATE if self.mode is CursorMode.MOVE else CursorMode.MOVE

    def _in_lobby(self) -> bool:
        state = self.client.game_state
        return state is not None and Phase(state.phase) is Phase.LOBBY

    def press(self, key: str) -> bool:
        """Act on one key; False when the player quits."""
        if key in keymap.LOOK_KEYS:
            self.look += keymap.LOOK_KEYS[key]
            return True
        action = keymap.action_for(key, self.mode)
        if action is None:
            return True
        kind = action.kind
        if kind is CommandKind.MOVE:
            self._send(kind, delta=action.delta)
        elif kind is CommandKind.ROTATE:
            self.orientations.rotated()
            self._send(kind, axis=action.axis, turns=action.turns)
        elif kind is CommandKind.SELECT_PART:
            self._select(action.part)
        elif kind is CommandKind.TOGGLE_MODE:
            self._flip()
            self._mode_synced = True
            self._toggles.append(self._send(kind))
        elif kind is CommandKind.CANCEL:
            self._cancel()
        elif kind is CommandKind.COMMIT and self._in_lobby():
            self._send(CommandKind.READY)
        elif kind is CommandKind.COMMIT:
            state = self.client.game_state
            self._commit = (self._send(kind), int(state.turn) if state is not None else -1)
        elif action.quit:
            state = self.client.game_state
            if state is None or Phase(state.phase) is not Phase.OVER:  # after the game, nothing to leave
                seq = self._send(kind)
                self.client.wait_for(lambda: self.client.result(seq) is not None, LEAVE_WAIT_S)
            return False
        else:
            self._send(kind)
        return True

    def _rejection(self):
        """The latest refusal while it is fresh (REFUSAL_SHOW_S since it first showed), else None."""
        rejection = self.client.last_rejection
        if rejection is None:
            return None
        if rejection is not self._shown_rejection:
            self._shown_rejection, self._rejection_since = rejection, self.clock()
        return rejection if self.clock() - self._rejection_since < REFUSAL_SHOW_S else None

    def screen(self) -> Screen:
        c = self.client
        notice = self._notice if self.clock() < self._notice_until else ""
        return Screen(
            c.name,
            c.seat,
            c.game_state,
            c.my_cursor(),
            c.scores,
            self._rejection(),
            self.mode,
            self.note,
            self.world(),
            notice,
            self.look,
        )


def _key_name(key) -> str:
    """curses' get_wch result as a keymap key: the character, or the curses name of a special key."""
    if isinstance(key, str):
        return key
    return curses.keyname(key).decode(errors="replace")


#: curses colours of the players' marks 1, 2, 3, ... (the viewer's player colours, as near as 8 colours go).
MARK_COLOURS = ("BLUE", "RED", "GREEN", "MAGENTA", "YELLOW", "CYAN")


def _start_colours() -> bool:
    """One colour pair per mark where the terminal has colours; False where it has none."""
    if not curses.has_colors():
        return False
    curses.start_color()
    curses.use_default_colors()
    for pair, name in enumerate(MARK_COLOURS, start=1):
        curses.init_pair(pair, getattr(curses, f"COLOR_{name}"), -1)
    return True


def _mark_attr(mark: int, colours: bool) -> int:
    return curses.color_pair(1 + (mark - 1) % len(MARK_COLOURS)) if colours and mark else 0


def _draw(stdscr, player: KeyboardPlayer, colours: bool = False) -> None:
    height, width = stdscr.getmaxyx()
    screen = player.screen()
    now = time.time()
    body, help_lines = render(screen, now, max(1, width - 1), height)
    help_lines = help_lines[-height:]
    urgent = hurry(screen, now)
    stdscr.erase()
    for row, line in enumerate(body[: max(0, height - len(help_lines))]):
        attr = curses.A_REVERSE | curses.A_BOLD if (row == 1 and urgent) or line.startswith("Refused:") else 0
        start = getattr(line, "start", 0)
        stdscr.addstr(row, 0, line[:start], attr)
        stdscr.addstr(row, start, line[start:], attr | _mark_attr(getattr(line, "mark", 0), colours))
    for row, line in enumerate(help_lines, start=height - len(help_lines)):
        stdscr.addstr(row, 0, line, curses.A_REVERSE)
    stdscr.refresh()


def run_curses(stdscr, player: KeyboardPlayer) -> None:
    """The UI loop: redraw every REFRESH_MS or on a key, until Q (or a signal stops the client)."""
    curses.curs_set(0)
    colours = _start_colours()
    stdscr.timeout(REFRESH_MS)
    while not player.client.stopped:
        if player.sync():
            curses.beep()
        _draw(stdscr, player, colours)
        try:
            key = stdscr.get_wch()
        except curses.error:
            continue
        if not player.press(_key_name(key)):
            return


def play(client: GameClient) -> None:
    """Run the keyboard UI on the current terminal for an already joined client."""
    curses.set_escdelay(ESCAPE_DELAY_MS)
    curses.wrapper(run_curses, KeyboardPlayer(client))
