"""The keyboard client's screen as text: what one frame shows, built from plain data so it is testable.

:class:`Screen` gathers what the client knows (the signed GameState and World, its cursor, the scores, a
refusal or notice); :func:`render` lays it out for a terminal of any size: the header with the player's one
number (seat + 1), the turn line and the zones, the ghost (cell and legality, connectors in the view's words,
where its lowest connector leads, where its water drains by the flow network's own routing, in rotate mode
what each rotate key would make of it), one's last part, a refusal, the scores, the layer map (a letter per
part type and the owner's number) with the game's log beside it (GameState.story, newest first), and the
key help. Long lines wrap at spaces; the log takes the rows the rest leaves. :class:`Marked` lines carry the
player whose colour the curses loop draws them in (:mod:`catchwater_game.players.keyboard`).
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

from catchwater_game.players import ghost, keymap
from catchwater_game.players.client import describe_result
from catchwater_model import orientation
from catchwater_model.parts import BY_CODE, name_of
from catchwater_model.world import World, Zone
from catchwater_msgs_py.codes import NO_SEAT, CursorMode, Phase
from catchwater_msgs_py.lobby import lobby_line
from catchwater_sim.flow import FlowParams
from catchwater_sim.flow.destinations import GROUND, SPILL, ways_out
from catchwater_sim.flow.topology import Topology

LITRES_PER_M3 = 1000.0
VIEW_NOTE = "3D view: the Rerun viewer (the viz bridge draws your ghost there; drag the mouse to look around)."
#: Seconds left in one's turn at which the screen warns (highlight and bell), once each per turn.
WARN_AT_S = (10.0, 3.0)
#: Rows from which the screen also shows the parts' key legend and the note on the 3D view (the key help
#: names the part keys too, so a 24-row screen gives those rows to the game's log).
TALL_ROWS = 32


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
    """(way, onward ways) per way out; a spill onto a catcher goes on through that catcher's network (the
    water falls into its bowl), one level deep."""
    if not world.can_place(part, cell, orient).ok:
        return None
    trial = world.clone()
    placed = trial.place(part, cell, orient, owner=me)
    topology = Topology(trial.parts.values(), trial.links(), trial.size, zones, FlowParams())
    out = []
    for way in ways_out(topology, placed.id):
        below = topology.nodes.get(way.onto) if way.kind == SPILL and way.onto else None
        catches = below is not None and below.part_type.is_catcher and way.onto != placed.id
        out.append((way, ways_out(topology, way.onto) if catches else []))
    return out


def _way_text(way, me: int | None, names: dict[int, str], world: World) -> str:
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
    return f"{text}{share}" + (f" ({way.parts} parts)" if way.parts > 1 else "")


def _drain_line(screen: Screen, names: dict[int, str]) -> str:
    """Where the water the ghost would catch or carry ends up, by the flow network's own rule; water spilled
    into a catcher below is followed on through that catcher's pipes ("then bob's ground")."""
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
    for way, onward in ways:
        text = _way_text(way, me, names, world)
        if onward:
            text += ", then " + ", ".join(_way_text(w, me, names, world) for w in onward)
        told.append(text)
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
    linked = [
        f"{keymap.VIEW_WORDS[d]} to #{end.part} ({world.parts[end.part].type.name})"
        for index, d in enumerate(part.directions)
        if (end := world.link_of(part.id, index)) is not None
    ]
    return (
        f"Your last part: {part.type.name} #{part.id} at {part.cell} -- linked: {', '.join(linked) or 'nothing'};"
        f" open: {_open_words(world, part)}"
    )


def _open_words(world: World, part) -> str:
    """Where a placed part's unlinked connectors face, in the view's words ('none' when all are linked)."""
    ends = [keymap.VIEW_WORDS[d] for i, d in enumerate(part.directions) if world.link_of(part.id, i) is None]
    return ", ".join(ends) or "none"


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
        if part is not None:  # only a placed part still stands (an undone one is gone)
            text += f", open: {_open_words(world, part)}"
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
