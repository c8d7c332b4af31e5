"""The keyboard player: a curses status screen over the shared GameClient.

The terminal holds no 3D view: the Rerun viewer is the view (the viz bridge
draws this player's ghost there, its mouse camera is the game's default viewpoint
control), and the screen says so. The terminal shows whose turn it is, the
selected part, its cell, orientation and legality (from Cursors), the last
refusal's reason and the scores; the key help for the current mode is
always on the bottom row (two rows on a narrow terminal).

Keys are interpreted by :mod:`catchwater_game.keymap` in the mode this
client is in: Tab flips it at once (so a fast Tab-F turns rather than moves)
and sends TOGGLE_MODE, and a refused toggle flips it back.
"""

from __future__ import annotations

import curses
import time
from dataclasses import dataclass

from catchwater_game import keymap
from catchwater_game.client import GameClient, describe_result
from catchwater_game.codes import CommandKind, CursorMode, Phase
from catchwater_game.parts import BY_CODE, by_name

#: Screen refresh period while no key is pressed, milliseconds.
REFRESH_MS = 100
#: How long curses waits after Esc for the rest of an escape sequence, milliseconds.
ESCAPE_DELAY_MS = 25
LITRES_PER_M3 = 1000.0
VIEW_NOTE = "3D view: the Rerun viewer (the viz bridge draws your ghost there; drag the mouse to look around)."


@dataclass(frozen=True)
class Screen:
    """Everything one frame shows, gathered from the client (plain data, so rendering is testable)."""

    name: str
    seat: object
    state: object
    cursor: object
    scores: object
    rejection: object
    mode: CursorMode
    note: str = ""


def _seconds_left(deadline, now_s: float) -> float | None:
    if deadline is None or (deadline.sec == 0 and deadline.nanosec == 0):
        return None
    return max(0.0, deadline.sec + deadline.nanosec * 1e-9 - now_s)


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
        return f"Lobby: {len(state.seat_order)} seated, waiting for players."
    me = screen.seat.player_id if screen.seat is not None else None
    whose = "YOUR TURN" if state.current_player == me else f"{names.get(state.current_player, '-')}'s turn"
    left = _seconds_left(state.turn_deadline, now_s)
    timer = f" ({left:.0f} s left)" if left is not None else ""
    rain = "raining" if state.raining else "dry"
    return f"{phase.name.lower()}  turn {state.turn}  {whose}{timer}  [{rain}]"


def _cursor_line(screen: Screen) -> str:
    cursor = screen.cursor
    if cursor is None:
        return f"Cursor: none yet (mode {screen.mode.name.lower()})"
    part = BY_CODE[cursor.part_type].name if cursor.part_type in BY_CODE else f"type {cursor.part_type}"
    cell = tuple(int(v) for v in cursor.cell)
    legality = f"legal, {len(cursor.links)} link(s)" if cursor.legal else f"ILLEGAL: {cursor.reason}"
    return f"Part {part}  cell {cell}  orientation {cursor.orientation}  mode {screen.mode.name.lower()}  -- {legality}"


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
    body = [
        f"Catchwater -- {who}",
        _turn_line(screen, names, now_s),
        _cursor_line(screen),
        "Last refusal: " + (describe_result(screen.rejection) if screen.rejection is not None else "none"),
        *_score_lines(screen, names),
        "",
        "Parts: " + keymap.part_legend(),
        VIEW_NOTE,
    ]
    if screen.note:
        body.append(screen.note)
    return [line[:width] for line in body], keymap.help_lines(screen.mode, width)


class KeyboardPlayer:
    """Turns key presses into the client's commands and tracks the key mode."""

    def __init__(self, client: GameClient):
        self.client = client
        self.mode = CursorMode.MOVE
        self._mode_synced = False
        self._toggles: list[int] = []
        self.note = ""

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

    def _flip(self) -> None:
        self.mode = CursorMode.ROTATE if self.mode is CursorMode.MOVE else CursorMode.MOVE

    def press(self, key: str) -> bool:
        """Act on one key; False when the player quits."""
        action = keymap.action_for(key, self.mode)
        if action is None:
            return True
        kind = action.kind
        if kind is CommandKind.MOVE:
            self.client.move(action.delta)
        elif kind is CommandKind.ROTATE:
            self.client.rotate(action.axis, action.turns)
        elif kind is CommandKind.SELECT_PART:
            self.client.send(kind, part_type=by_name(action.part).code)
        elif kind is CommandKind.TOGGLE_MODE:
            self._flip()
            self._mode_synced = True
            self._toggles.append(self.client.simple(kind))
        else:
            seq = self.client.simple(kind)
            if action.quit:
                self.client.wait_result(seq)
                return False
        return True

    def screen(self) -> Screen:
        c = self.client
        return Screen(c.name, c.seat, c.game_state, c.my_cursor(), c.scores, c.last_rejection, self.mode, self.note)


def _key_name(key) -> str:
    """curses' get_wch result as a keymap key: the character, or the curses name of a special key."""
    if isinstance(key, str):
        return key
    return curses.keyname(key).decode(errors="replace")


def _draw(stdscr, player: KeyboardPlayer) -> None:
    height, width = stdscr.getmaxyx()
    body, help_lines = render(player.screen(), time.time(), max(1, width - 1))
    help_lines = help_lines[-height:]
    stdscr.erase()
    for row, line in enumerate(body[: max(0, height - len(help_lines))]):
        stdscr.addstr(row, 0, line)
    for row, line in enumerate(help_lines, start=height - len(help_lines)):
        stdscr.addstr(row, 0, line, curses.A_REVERSE)
    stdscr.refresh()


def run_curses(stdscr, player: KeyboardPlayer) -> None:
    """The UI loop: redraw every REFRESH_MS or on a key, until Q (or a signal stops the client)."""
    curses.curs_set(0)
    stdscr.timeout(REFRESH_MS)
    while not player.client.stopped:
        player.sync_mode()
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
