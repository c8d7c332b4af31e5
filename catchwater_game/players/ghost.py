"""The keyboard client's pure ghost logic: what the ghost's connectors face, in the player's words, and
where the ghost goes next.

No ROS and no I/O, so it is tested on plain values (``tests/test_keyboard.py``):

- :func:`connector_report` — each open connector of a ghost as a view word
  (:data:`catchwater_game.players.keymap.VIEW_WORDS`) and the part it would link to;
  :func:`lowest_connector` — the connector water leaves by, and the cell it faces.
- :class:`OrientationMemory` — each part type starts in a useful orientation
  (:data:`DEFAULT_ORIENTATIONS`) unless the player turned that type before,
  and :func:`rotation_path` — the quarter turns the client sends to get there.
- :func:`next_cell` — after a commit, the nearest free cell that would link to
  the part just placed; :func:`move_path` — the unit moves that reach it.
- :func:`layer_map` — a small top-down map of one layer.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from functools import cache

from catchwater_game.players import keymap
from catchwater_model import orientation
from catchwater_model.parts import CATALOGUE, PartType
from catchwater_model.world import Cell, PlacedPart, Vec, World

DOWN: Vec = (0, 0, -1)
#: The six unit steps, down first: water looks for a way down before it goes sideways (the flow rule).
STEPS: tuple[Vec, ...] = (DOWN, (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1))

#: Orientation each part type starts in, by name. Catchers upright (mouth to the sky); a straight vertical;
#: an elbow that takes water from above and turns it to the screen's right (−y), where the viewer sees it;
#: the tee and the five-way also open upward; the cross lies flat.
DEFAULT_ORIENTATIONS: dict[str, int] = {
    "straight": orientation.IDENTITY,
    "elbow": orientation.quarter_turn(2, -1),
    "tee": orientation.IDENTITY,
    "cross": orientation.IDENTITY,
    "five_way": orientation.IDENTITY,
    "vertical_catcher": orientation.IDENTITY,
    "horizontal_catcher": orientation.IDENTITY,
}
assert set(DEFAULT_ORIENTATIONS) == set(CATALOGUE)


def _add(a: Cell, b: Vec) -> Cell:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def directions(part: PartType, orient: int) -> tuple[Vec, ...]:
    """The part's connectors rotated into the world, in connector order."""
    return tuple(orientation.rotate(orient, c) for c in part.connectors)


@dataclass(frozen=True)
class ConnectorView:
    """One connector of the ghost: its world direction, the word for it, and the part it would link to (0: none)."""

    direction: Vec
    word: str
    links_to: int = 0


def connector_report(world: World, part: PartType, cell: Cell, orient: int) -> list[ConnectorView]:
    """Every connector of ``part`` at ``cell`` in ``orient``, with the placed part it would link to there."""
    out = []
    for d in directions(part, orient):
        neighbour = world.part_at(_add(cell, d))
        back = None if neighbour is None else neighbour.connector_facing((-d[0], -d[1], -d[2]))
        out.append(ConnectorView(d, keymap.VIEW_WORDS[d], neighbour.id if back is not None else 0))
    return out


def describe_connectors(views: list[ConnectorView]) -> str:
    """'open: down (links #3), right' — what a ghost's connectors face, in the view's words."""
    words = [f"{v.word} (links #{v.links_to})" if v.links_to else v.word for v in views]
    return "open: " + (", ".join(words) if words else "none")


def lowest_connector(part: PartType, cell: Cell, orient: int) -> tuple[Vec, Cell] | None:
    """The connector pointing lowest (the first of equals) and the cell it faces; None for a part without any."""
    dirs = directions(part, orient)
    if not dirs:
        return None
    d = min(dirs, key=lambda v: v[2])
    return d, _add(cell, d)


class OrientationMemory:
    """The orientation each part type is selected in: the player's own for a type turned before, else
    the default. ``rotated()`` marks the selected type as turned; ``select`` remembers where it was left."""

    def __init__(self, defaults: dict[str, int] | None = None):
        self._defaults = {CATALOGUE[n].code: o for n, o in (defaults or DEFAULT_ORIENTATIONS).items()}
        self._chosen: dict[int, int] = {}
        self._turned = False

    def rotated(self) -> None:
        """The player turned the selected part."""
        self._turned = True

    def select(self, current_part: int, current_orientation: int, new_part: int) -> int:
        """The orientation ``new_part`` should take when selected while ``current_part`` is held in
        ``current_orientation`` (remembered for ``current_part`` if the player turned it)."""
        if self._turned:
            self._chosen[current_part] = current_orientation
        self._turned = False
        return self._chosen.get(new_part, self._defaults.get(new_part, orientation.IDENTITY))

    def reset(self, part: int) -> int:
        """Esc: ``part`` goes back to its default orientation (the one returned), forgetting the player's own."""
        self._chosen.pop(part, None)
        self._turned = False
        return self._defaults.get(part, orientation.IDENTITY)


@cache
def _paths_from(start: int) -> dict[int, tuple[tuple[int, int], ...]]:
    """The fewest quarter turns (axis, ±1) from ``start`` to each of the 24 orientations (breadth first)."""
    paths: dict[int, tuple[tuple[int, int], ...]] = {start: ()}
    queue = deque([start])
    while queue:
        here = queue.popleft()
        for axis in (0, 1, 2):
            for turns in (1, -1):
                there = orientation.turn(here, axis, turns)
                if there not in paths:
                    paths[there] = (*paths[here], (axis, turns))
                    queue.append(there)
    return paths


def rotation_path(start: int, target: int) -> tuple[tuple[int, int], ...]:
    """ROTATE commands (world axis, ±1 quarter turn) that take orientation ``start`` to ``target``."""
    return _paths_from(orientation.check_index(start))[orientation.check_index(target)]


def next_cell(world: World, placed: PlacedPart, part: PartType, orient: int) -> Cell | None:
    """Where the ghost goes after ``placed`` was committed: a free cell that an open connector of ``placed``
    faces, preferring one where the ghost (``part`` in ``orient``) would link to it, then the lowest
    (water goes down), in :data:`STEPS` order; with no such cell the nearest free one; None when full."""
    candidates = []
    for rank, d in enumerate(STEPS):
        index = placed.connector_facing(d)
        cell = _add(placed.cell, d)
        if index is None or world.link_of(placed.id, index) is not None:
            continue
        if not world.in_bounds(cell) or world.part_at(cell) is not None:
            continue
        links = any(v.links_to == placed.id for v in connector_report(world, part, cell, orient))
        candidates.append((not links, rank, cell))
    if candidates:
        return min(candidates)[2]
    return nearest_free(world, placed.cell)


def nearest_free(world: World, start: Cell) -> Cell | None:
    """The free cell fewest unit steps from ``start`` (breadth first, :data:`STEPS` order), or None."""
    seen, queue = {start}, deque([start])
    while queue:
        here = queue.popleft()
        if here != start and world.part_at(here) is None:
            return here
        for d in STEPS:
            there = _add(here, d)
            if there not in seen and world.in_bounds(there):
                seen.add(there)
                queue.append(there)
    return None


def move_path(start: Cell, target: Cell) -> list[Vec]:
    """Unit MOVE deltas from ``start`` to ``target``, one axis after another (the world is a box, so every
    step stays inside it when both ends do)."""
    out: list[Vec] = []
    for axis in range(3):
        step = 1 if target[axis] > start[axis] else -1
        unit = tuple(step if a == axis else 0 for a in range(3))
        out += [unit] * abs(target[axis] - start[axis])
    return out


@dataclass(frozen=True)
class LayerMap:
    """A top-down map of layer ``k`` as the viewer faces it: rows run away (+x) up the screen, columns left
    (+y) to right (−y). Each cell is two characters: a part is its type's glyph (:data:`GLYPHS`) and its
    owner's mark (seat + 1; ``*`` for anyone else), the ghost ``@`` (``X`` and the owner's mark on a taken
    cell), a free cell ``.``."""

    k: int
    rows: list[str] = field(default_factory=list)


#: One letter per part type on the layer map (catchers in capitals: they are what catches the rain).
GLYPHS = {"straight": "s", "elbow": "e", "tee": "t", "cross": "c", "five_way": "f",
          "vertical_catcher": "V", "horizontal_catcher": "H"}  # fmt: skip
GHOST_MARK = "@"
#: The ghost over a cell that already holds a part.
CLASH_MARK = "X"
FREE_MARK = "."


def glyph_legend() -> str:
    """'s straight, e elbow, ..., V/H catchers'."""
    named = [f"{glyph} {name.replace('_', '-')}" for name, glyph in GLYPHS.items() if not name.endswith("catcher")]
    return ", ".join([*named, "V/H catchers"])


def layer_map(world: World, k: int, seats: dict[int, int], ghost: Cell | None) -> LayerMap:
    """The map of layer ``k``; ``seats`` maps owner id to the 1-based mark shown (a part of anyone else: ``*``)."""
    nx, ny, _ = world.size
    rows = []
    for i in reversed(range(nx)):
        marks = []
        for j in reversed(range(ny)):
            cell = (i, j, k)
            part = world.part_at(cell)
            owner = "" if part is None else str(seats.get(part.owner, "*"))
            if ghost == cell:
                marks.append(GHOST_MARK + " " if part is None else CLASH_MARK + owner)
            elif part is None:
                marks.append(FREE_MARK + " ")
            else:
                marks.append(GLYPHS[part.type.name] + owner)
        rows.append(" ".join(marks).rstrip())
    return LayerMap(k, rows)
