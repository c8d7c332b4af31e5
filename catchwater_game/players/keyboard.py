"""The keyboard player: a curses loop over the shared GameClient, drawing :mod:`catchwater_game.players.screen`.

The terminal holds no 3D view: the Rerun viewer is the view (the viz bridge draws this player's ghost
there), and the screen says so. What a frame shows is :func:`catchwater_game.players.screen.render`'s; here are
the keys, the turn warnings (highlight and terminal bell at 10 s and 3 s, a turn that timed out reported),
what is shown of refusals and notices, and the players' colours.

Keys are interpreted by :mod:`catchwater_game.players.keymap` in the mode this client is in: Tab flips it at once
(so a fast Tab-F turns rather than moves) and sends TOGGLE_MODE, and a refused toggle flips it back.
Selecting a part also turns the ghost to that part's orientation (:mod:`catchwater_game.players.ghost`: the
default, or the player's own for a type turned before); Esc takes it home in its default orientation;
after an accepted commit the ghost moves to the nearest free cell that would link to the part just placed.
[ and ] show another layer on the map without moving the ghost.
"""

from __future__ import annotations

import curses
import os
import time

from catchwater_game.players import ghost, keymap
from catchwater_game.players.client import GameClient, world_from_msg
from catchwater_game.players.screen import WARN_AT_S, Screen, hurry, my_turn_left, render, seconds_left
from catchwater_model import orientation
from catchwater_model.parts import by_name
from catchwater_model.world import World
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import CommandKind, CursorMode, Phase

#: Screen refresh period while no key is pressed, milliseconds.
REFRESH_MS = 100
#: How long curses waits after Esc for the rest of an escape sequence, milliseconds.
ESCAPE_DELAY_MS = 25
#: Seconds a refusal stays on screen.
REFUSAL_SHOW_S = 4.0
#: Seconds a notice (a timed-out turn) stays on screen.
NOTICE_SHOW_S = 8.0
#: Seconds the client waits for its commands' answers and a fresh cursor before it turns a selected part.
SETTLE_S = 1.0
#: Seconds Q waits for the server to take one's LEAVE (after the game, Q leaves at once).
LEAVE_WAIT_S = 1.0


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
    # The terminal's own size (and its resizes), not LINES and COLUMNS from the environment: ncurses takes
    # them over the terminal's, so a shell (or a test runner) that exported them once would pin the screen
    # to a stale size and cut its lower rows.
    for stale in ("LINES", "COLUMNS"):
        os.environ.pop(stale, None)
    curses.wrapper(run_curses, KeyboardPlayer(client))
