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
import time
from dataclasses import dataclass

from catchwater_game import ghost, keymap
from catchwater_game.client import GameClient, describe_result, world_from_msg
from catchwater_model.parts import BY_CODE, by_name, name_of
from catchwater_model.world import World
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import NO_SEAT, CommandKind, CursorMode, Phase
from catchwater_msgs_py.lobby import lobby_line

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
    """Every seated player's ground, once building has divided it: ``Zones: alice x0-1 | bob x2-3``."""
    if state is None or Phase(state.phase) is Phase.LOBBY:
        return []
    seated = sorted((p for p in state.players if p.seat != NO_SEAT), key=lambda p: p.seat)
    spans = [f"{p.name} x{p.zone.min_cell[0]}-{p.zone.max_cell[0] - 1}" for p in seated]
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
    return f"Part {part}  cell {cell}  orientation {cursor.orientation}  mode {screen.mode.name.lower()}  -- {legality}"


def _ground_of(world: World, cell, state) -> str:
    """Whose ground zone the column of ``cell`` stands on."""
    for p in state.players if state is not None else ():
        if p.seat == NO_SEAT:
            continue
        z = p.zone
        if z.min_cell[0] <= cell[0] < z.max_cell[0] and z.min_cell[1] <= cell[1] < z.max_cell[1]:
            return f"above {p.name}'s ground"
    return "above no one's ground"


def _ghost_lines(screen: Screen, names: dict[int, str]) -> list[str]:
    """The ghost's connectors in view words (and what each would link to), and where its lowest one leads."""
    cursor, world = screen.cursor, screen.world
    if cursor is None or world is None or cursor.part_type not in BY_CODE:
        return ["Connectors: -", "Lowest connector: -"]
    part, cell, orient = BY_CODE[cursor.part_type], tuple(int(v) for v in cursor.cell), int(cursor.orientation)
    views = ghost.connector_report(world, part, cell, orient)
    linking = [f"{v.word} to #{v.links_to}" for v in views if v.links_to]
    lines = ["Connectors: " + ghost.describe_connectors(views) + "  | would link: " + (", ".join(linking) or "none")]
    lowest = ghost.lowest_connector(part, cell, orient)
    if lowest is None:
        return [*lines, "Lowest connector: none"]
    d, target = lowest
    if not world.in_bounds(target):
        what = "outside the world" + (" (onto the ground)" if target[2] < 0 else "")
    else:
        there = world.part_at(target)
        held = "free" if there is None else f"holds {there.type.name} #{there.id}"
        what = f"{held}, {_ground_of(world, target, screen.state)}, {target[2]} cell(s) above the ground"
    return [*lines, f"Lowest connector: {keymap.VIEW_WORDS[d]} -> cell {target}: {what}"]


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


def _map_lines(screen: Screen) -> list[str]:
    cursor, world, state = screen.cursor, screen.world, screen.state
    if cursor is None or world is None:
        return []
    cell = tuple(int(v) for v in cursor.cell)
    seats = {int(p.id): int(p.seat) + 1 for p in state.players if p.seat != NO_SEAT} if state else {}
    legend = "  ".join(f"{mark}={p.name}" for p in (state.players if state else ()) if (mark := seats.get(p.id)))
    layer = ghost.layer_map(world, cell[2], seats, cell)
    nx = world.size[0]
    ny = world.size[1]
    head = (
        f"Layer k={layer.k} from above (away is up; columns y {ny - 1}..0 left to right):"
        f" @ ghost  X ghost on a part  . free  {legend}"
    )
    return [head, *(f"  x{nx - 1 - row:<2} {line}" for row, line in enumerate(layer.rows))]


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


def render(screen: Screen, now_s: float, width: int) -> tuple[list[str], list[str]]:
    """The body lines and the help lines of one frame, each cut to ``width`` characters."""
    names = {} if screen.state is None else {int(p.id): p.name for p in screen.state.players}
    seat = screen.seat
    who = screen.name
    if seat is not None:
        who += f" (player {seat.player_id}, seat {seat.seat})"
        me = next((p for p in screen.state.players if p.id == seat.player_id), None) if screen.state else None
        if me is not None and not seat.spectator:
            zone = me.zone
            who += f"  zone x {zone.min_cell[0]}-{zone.max_cell[0] - 1}, y {zone.min_cell[1]}-{zone.max_cell[1] - 1}"
    refusal = "Refused: " + describe_result(screen.rejection) if screen.rejection is not None else ""
    # One row for a refusal and a notice when there is at most one (the rows below do not jump), two for both.
    messages = [m for m in (refusal, screen.notice) if m] or [""]
    body = [
        f"Catchwater -- {who}",
        _turn_line(screen, names, now_s),
        *_zones_line(screen.state),
        _cursor_line(screen),
        *_ghost_lines(screen, names),
        _last_part_line(screen, names),
        *messages,
        *_score_lines(screen, names),
        *_map_lines(screen),
        "Parts: " + keymap.part_legend(),
        VIEW_NOTE,
    ]
    if screen.note:
        body.append(screen.note)
    return [line[:width] for line in body], keymap.help_lines(screen.mode, width)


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

    # --- keys ------------------------------------------------------------------

    def _flip(self) -> None:
        self.mode = CursorMode.ROTATE if self.mode is CursorMode.MOVE else CursorMode.MOVE

    def _in_lobby(self) -> bool:
        state = self.client.game_state
        return state is not None and Phase(state.phase) is Phase.LOBBY

    def press(self, key: str) -> bool:
        """Act on one key; False when the player quits."""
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
        elif kind is CommandKind.COMMIT and self._in_lobby():
            self._send(CommandKind.READY)
        elif kind is CommandKind.COMMIT:
            state = self.client.game_state
            self._commit = (self._send(kind), int(state.turn) if state is not None else -1)
        else:
            seq = self._send(kind)
            if action.quit:
                self.client.wait_result(seq)
                return False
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
        )


def _key_name(key) -> str:
    """curses' get_wch result as a keymap key: the character, or the curses name of a special key."""
    if isinstance(key, str):
        return key
    return curses.keyname(key).decode(errors="replace")


def _draw(stdscr, player: KeyboardPlayer) -> None:
    height, width = stdscr.getmaxyx()
    screen = player.screen()
    now = time.time()
    body, help_lines = render(screen, now, max(1, width - 1))
    help_lines = help_lines[-height:]
    urgent = hurry(screen, now)
    stdscr.erase()
    for row, line in enumerate(body[: max(0, height - len(help_lines))]):
        attr = curses.A_REVERSE | curses.A_BOLD if (row == 1 and urgent) or line.startswith("Refused:") else 0
        stdscr.addstr(row, 0, line, attr)
    for row, line in enumerate(help_lines, start=height - len(help_lines)):
        stdscr.addstr(row, 0, line, curses.A_REVERSE)
    stdscr.refresh()


def run_curses(stdscr, player: KeyboardPlayer) -> None:
    """The UI loop: redraw every REFRESH_MS or on a key, until Q (or a signal stops the client)."""
    curses.curs_set(0)
    stdscr.timeout(REFRESH_MS)
    while not player.client.stopped:
        if player.sync():
            curses.beep()
        _draw(stdscr, player)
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
