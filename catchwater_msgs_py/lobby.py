"""The lobby in words, from a GameState: who is seated (and ready) and what the start waits for.

One text for every screen that shows the lobby: the keyboard client, the viewer's panel and
``catchwater doctor`` (docs/rules.md, "Turns": the table full, everyone ready, or the start delay).
"""

from __future__ import annotations

from catchwater_msgs_py.codes import NO_SEAT


def lobby_line(state, now_s: float) -> str:
    """``Lobby 2/4: alice (ready), bob | starts: table full, all ready (Enter) or in 17 s``."""
    seated = sorted((p for p in state.players if p.seat != NO_SEAT), key=lambda p: p.seat)
    who = ", ".join(f"{p.name}{' (ready)' if p.ready else ''}" for p in seated) or "nobody yet"
    deadline = state.turn_deadline
    delay = ""
    if deadline.sec or deadline.nanosec:
        delay = f" or in {max(0.0, deadline.sec + deadline.nanosec * 1e-9 - now_s):.0f} s"
    return f"Lobby {len(seated)}/{state.max_players}: {who} | starts: table full, all ready (Enter){delay}"
