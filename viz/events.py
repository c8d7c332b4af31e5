"""Game events as text lines, derived from what changed between two messages.

The event log shows what a spectator would narrate: who joined or left, who
placed or removed which part, rejected commands and why, rain starting and
stopping, whose turn it is, and the result. Latched state (GameState, World)
is re-sent whole, so events come from the *difference* to the last state seen;
a repeat of the same state (a restarted game server) yields none.

Pure: takes messages (or anything with the same attributes), imports neither
rclpy nor rerun.
"""

from __future__ import annotations

from dataclasses import dataclass

from catchwater_model import parts
from catchwater_msgs_py.codes import NO_SEAT, CommandKind, Phase, ResultCode

INFO = "INFO"
WARN = "WARN"
DEBUG = "DEBUG"


@dataclass(frozen=True)
class Event:
    level: str
    text: str


@dataclass(frozen=True)
class _PlayerView:
    name: str
    seat: int
    active: bool


def _enum_name(enum, value: int) -> str:
    try:
        return enum(value).name
    except ValueError:
        return f"code {value}"


class EventTracker:
    """Remembers the last game state and parts, and turns each new message into events."""

    def __init__(self):
        self._players: dict[int, _PlayerView] = {}
        self._phase: int | None = None
        self._raining = False
        self._current = 0
        self._result_announced = False
        self._parts: dict[int, tuple[int, tuple[int, int, int], int]] = {}

    def name(self, player: int) -> str:
        view = self._players.get(int(player))
        return view.name if view else f"player {player}"

    @property
    def names(self) -> dict[int, str]:
        return {pid: view.name for pid, view in self._players.items()}

    def game_state(self, msg) -> list[Event]:
        events: list[Event] = []
        for p in msg.players:
            view = _PlayerView(p.name, int(p.seat), bool(p.active))
            before = self._players.get(int(p.id))
            if before is None:
                where = "as a spectator" if view.seat == NO_SEAT else f"at seat {view.seat}"
                events.append(Event(INFO, f"{view.name} joined {where}"))
            elif before.active and not view.active:
                events.append(Event(INFO, f"{view.name} left"))
            self._players[int(p.id)] = view
        phase = int(msg.phase)
        if phase != self._phase and phase == Phase.BUILDING:
            events.append(Event(INFO, "building started"))
        self._phase = phase
        if bool(msg.raining) != self._raining:
            self._raining = bool(msg.raining)
            events.append(Event(INFO, "rain started" if self._raining else "rain stopped"))
        current = int(msg.current_player)
        if current and current != self._current:
            events.append(Event(DEBUG, f"turn {msg.turn}: {self.name(current)} to play"))
        self._current = current
        over = phase == Phase.OVER and (msg.winner or msg.draw)
        if over and not self._result_announced:
            self._result_announced = True
            # The headline only: the event table does not wrap (a result line ran past its edge at 1280 px), and
            # the game panel above it shows the whole result line.
            events.append(Event(INFO, f"{self.name(msg.winner)} wins" if msg.winner else "the game is a draw"))
        return events

    def world(self, msg) -> list[Event]:
        events: list[Event] = []
        now = {int(p.id): (int(p.type), tuple(int(c) for c in p.cell), int(p.owner)) for p in msg.parts}
        for pid, (code, cell, owner) in now.items():
            if pid not in self._parts:
                events.append(Event(INFO, f"{self.name(owner)} placed {parts.name_of(code)} #{pid} at {cell}"))
        for pid, (code, cell, owner) in self._parts.items():
            if pid not in now:
                events.append(Event(INFO, f"{parts.name_of(code)} #{pid} at {cell} removed (was {self.name(owner)}'s)"))
        self._parts = now
        return events

    def command_result(self, msg) -> list[Event]:
        """A rejection, with the server's reason; accepted commands show up as state changes instead."""
        if msg.accepted:
            return []
        kind = _enum_name(CommandKind, int(msg.kind))
        code = _enum_name(ResultCode, int(msg.code))
        reason = msg.reason or "no reason given"
        return [Event(WARN, f"{self.name(msg.player)}'s {kind} rejected ({code}): {reason}")]
