"""The game panel: what a spectator needs at a glance, beside the 3D view.

A markdown text with the phase, whose turn it is and the time left on it, the
rain's time left and a score table; and bars of each player's delivered
volume against their fair share, in the player's colour. Built from the last
GameState, Scores and rain duration seen, and the wall clock for the turn's
deadline (which the game server sets on its own clock).

Pure: takes messages (or anything with the same attributes), imports neither
rclpy nor rerun.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from catchwater_msgs_py.codes import Phase
from catchwater_msgs_py.lobby import lobby_line

#: Litres per cubic metre (volumes are shown in litres, as the keyboard client does).
LITRES_PER_M3 = 1000.0
#: Bars: width and spacing (one unit per player), and the height of the tallest of volume and fair share.
BAR_WIDTH = 0.6
BAR_HEIGHT = 2.0


@dataclass(frozen=True)
class Bar:
    """One player's bar: centre x, height of the delivered volume and of the fair-share mark (2D view units,
    up is negative y in Rerun's 2D view), and its label (the name; the figures are in the text)."""

    player: int
    x: float
    volume: float
    fair_share: float
    label: str


def _seconds(t) -> float:
    return t.sec + t.nanosec / 1e9


def _clock(seconds: float) -> str:
    seconds = max(0, math.ceil(seconds))
    return f"{seconds // 60}:{seconds % 60:02d}"


def _phase_name(phase: int) -> str:
    try:
        return Phase(phase).name.lower()
    except ValueError:
        return f"phase {phase}"


def status_markdown(state, scores, rain_duration_s: float | None, names: dict[int, str], now_s: float) -> str:
    """The panel's text; ``state`` or ``scores`` may be None before the first message."""

    def name(pid: int) -> str:
        return names.get(int(pid), f"player {pid}")

    if state is None:
        return "**Waiting for the game server**"
    # Bold, not a heading: a heading's larger type wrapped the line in the side column of a small window.
    lines = [f"**{_phase_name(int(state.phase)).capitalize()} · turn {state.turn}**"]
    if int(state.phase) == Phase.OVER:
        # The game's result line names the winner (or says draw) itself: one line less in a narrow panel.
        verdict = f"{name(state.winner)} wins" if state.winner else "A draw"
        lines.append(f"**{state.result or verdict}**")
    elif int(state.phase) == Phase.LOBBY:
        lines.append(lobby_line(state, now_s).replace(" (Enter)", ""))
    elif state.current_player:
        deadline = _seconds(state.turn_deadline)
        left = f" · {_clock(deadline - now_s)} left" if deadline > 0 else ""
        lines.append(f"**{name(state.current_player)}** to play{left}")
    else:
        lines.append("Nobody to play")
    lines.append(_rain_line(state, scores, rain_duration_s))
    if scores is not None and scores.players:
        # Short headers: the panel is a third of the window, and a fifth column must not push out the ratio.
        rows = ["| player | litres | piped | fair | ratio |", "|---|---:|---:|---:|---:|"]
        for p in scores.players:
            ratio = f"{p.volume / p.fair_share:.0%}" if p.fair_share > 0 else "–"
            litres, share, piped = (x * LITRES_PER_M3 for x in (p.volume, p.fair_share, p.by_pipe))
            rows.append(f"| {name(p.player)} | {litres:.1f} | {piped:.1f} | {share:.1f} | {ratio} |")
        lines.append("\n".join(rows))
    if scores is not None:
        lines.append(_lost_line(scores))  # under the table: the score first, where the water went after
    return "\n\n".join(lines)


def _lost_line(scores) -> str:
    """Where the water no zone got went, by cause (litres): what a structure did with the rain it met."""
    causes = (
        ("out of the world", scores.lost_out_of_bounds),
        ("over the particle budget", scores.lost_refused),
        ("on its way at a restart", scores.lost_at_restart),
    )
    told = ", ".join(f"{what} {v * LITRES_PER_M3:.1f}" for what, v in causes if v > 0)
    return f"Lost {scores.lost * LITRES_PER_M3:.1f} L" + (f" ({told})" if told else "")


def _rain_line(state, scores, rain_duration_s: float | None) -> str:
    if scores is not None and scores.rain_over:
        return "Rain: over"
    if not state.raining:
        return "Rain: not yet" if int(state.phase) < Phase.RAINING else "Rain: stopped"
    if rain_duration_s is None or scores is None:
        return "Rain: falling"
    return f"Rain: {_clock(rain_duration_s - scores.rain_time)} left"


def bars(scores, names: dict[int, str]) -> list[Bar]:
    """One bar per scored player, the tallest of every volume and fair share :data:`BAR_HEIGHT` high."""
    if scores is None:
        return []
    tallest = max((max(p.volume, p.fair_share) for p in scores.players), default=0.0)
    scale = BAR_HEIGHT / tallest if tallest > 0 else 0.0
    out = []
    for i, p in enumerate(scores.players):
        who = names.get(int(p.player), f"player {p.player}")
        out.append(Bar(int(p.player), float(i), p.volume * scale, p.fair_share * scale, who))
    return out
