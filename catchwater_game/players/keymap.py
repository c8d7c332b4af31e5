"""The keyboard client's key map, defined once (docs/players.md).

The viewer stands at −x looking toward +x with z up, so the screen's right is
−y. ESDF move the ghost in the screen plane (E up +z, D down −z, S left +y,
F right −y), R moves it away (+x) and W toward the player (−x).

The mode key (Tab) switches to rotation, where the same six keys turn the
ghost a quarter turn about a world axis (right-handed, ``orientation.turn``):
F turns a front-facing connector (−x) to the right (−y), S to the left; E
turns it to the top (+z), D to the bottom; R turns a top-facing connector
(+z) to the right (−y), W to the left.

Every other key does the same in both modes. Keys are the strings curses'
``get_wch`` delivers: one character, or a name such as ``KEY_ENTER``.
"""

from __future__ import annotations

from dataclasses import dataclass

from catchwater_model.parts import CATALOGUE
from catchwater_msgs_py.codes import CommandKind, CursorMode

Vec = tuple[int, int, int]

#: The mode key's name (and Tab's character).
MODE_KEY = "\t"
ENTER_KEYS = ("\n", "\r", "KEY_ENTER")
ESCAPE = "\x1b"

#: A world direction in the player's view words (the view looks along +x, z up, screen right is −y):
#: what the screen says a connector faces.
VIEW_WORDS: dict[Vec, str] = {
    (0, 0, 1): "up",
    (0, 0, -1): "down",
    (0, 1, 0): "left",
    (0, -1, 0): "right",
    (1, 0, 0): "away",
    (-1, 0, 0): "toward you",
}

#: Move mode: key → cell displacement (x, y, z).
MOVES: dict[str, Vec] = {
    "e": (0, 0, 1),
    "d": (0, 0, -1),
    "s": (0, 1, 0),
    "f": (0, -1, 0),
    "r": (1, 0, 0),
    "w": (-1, 0, 0),
}

#: Rotate mode: key → (world axis 0=x 1=y 2=z, quarter turns, right-handed).
ROTATIONS: dict[str, tuple[int, int]] = {
    "f": (2, 1),
    "s": (2, -1),
    "e": (1, 1),
    "d": (1, -1),
    "r": (0, 1),
    "w": (0, -1),
}

#: Number key → part name, in catalogue order ("1" is the first part).
PART_KEYS: dict[str, str] = {str(i + 1): name for i, name in enumerate(CATALOGUE)}

RAIN_KEYS = ("p", " ")
UNDO_KEY = "u"
#: Ends one's turn without placing (a whole round of passes starts the rain).
PASS_KEY = "n"
#: Keys that show the layer above or below on the map, without moving the ghost (the client's own view).
LOOK_KEYS = {"]": 1, "[": -1}
QUIT_KEY = "q"


@dataclass(frozen=True)
class Action:
    """What one key press asks for: a command kind and its arguments; ``quit`` ends the client after it."""

    kind: CommandKind
    delta: Vec = (0, 0, 0)
    axis: int = 0
    turns: int = 0
    part: str = ""
    quit: bool = False


def action_for(key: str, mode: CursorMode) -> Action | None:
    """The action of ``key`` in ``mode``, or None for a key that means nothing."""
    if len(key) == 1:
        key = key.lower()
    if key in MOVES:
        if mode is CursorMode.MOVE:
            return Action(CommandKind.MOVE, delta=MOVES[key])
        axis, turns = ROTATIONS[key]
        return Action(CommandKind.ROTATE, axis=axis, turns=turns)
    if key == MODE_KEY:
        return Action(CommandKind.TOGGLE_MODE)
    if key in ENTER_KEYS:
        return Action(CommandKind.COMMIT)
    if key == ESCAPE:
        return Action(CommandKind.CANCEL)
    if key in PART_KEYS:
        return Action(CommandKind.SELECT_PART, part=PART_KEYS[key])
    if key in RAIN_KEYS:
        return Action(CommandKind.REQUEST_RAIN)
    if key == UNDO_KEY:
        return Action(CommandKind.UNDO)
    if key == PASS_KEY:
        return Action(CommandKind.PASS)
    if key == QUIT_KEY:
        return Action(CommandKind.LEAVE, quit=True)
    return None


def help_lines(mode: CursorMode, width: int) -> list[str]:
    """The always-visible key summary for ``mode``: one line if it fits in ``width`` columns, else two."""
    if mode is CursorMode.MOVE:
        keys, other = "E/D up/down  S/F left/right  R/W away/toward", "rotate"
    else:
        keys, other = "F/S turn right/left  E/D up/down  R/W roll", "move"
    mode_keys = f"[{mode.name.lower()}] {keys} | Tab {other}"
    common = f"Enter commit | Esc home | 1-{len(PART_KEYS)} part | P rain | N pass | U undo | [ ] map | Q quit"
    lines: list[str] = []
    for item in f"{mode_keys} | {common}".split(" | "):
        if lines and len(lines[-1]) + 3 + len(item) <= width:
            lines[-1] += " | " + item
        else:
            lines.append(item[:width])
    return lines


def part_legend() -> str:
    """Which number key selects which part."""
    return "  ".join(f"{key}={name}" for key, name in PART_KEYS.items())
