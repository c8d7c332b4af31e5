"""The parts catalogue: every placeable part and its canonical link table.

The 2006 paper §3.4: each class of part stores a canonical *link table*, one unit vector
per connector in the part's own frame (REP-103 axes: x forward, y left, z up;
the part sits centred in its 1 m cell). Placing the part rotates those vectors
by its orientation (:mod:`catchwater_model.orientation`); ``cell + direction``
is the neighbour cell that connector faces.

Catchers also have a *mouth*: the square top that collects rain. It is not a
connector (nothing links to it); ``mouth`` is the direction it faces in the
part frame. ``transducer`` is the index of the connector at the catcher's base
whose surface counts the water that drains into the pipe network.

Adding a part is adding one entry to :data:`CATALOGUE`; the ``code`` values
are the ``Part.TYPE_*`` constants of ``catchwater_msgs/msg/Part.msg``.
"""

from __future__ import annotations

from dataclasses import dataclass

Vec = tuple[int, int, int]

#: Inner radius of every pipe, metres (cell edge is 1 m). Wide enough that
#: several SPH particles fit across, narrow enough that pipes read as pipes.
PIPE_RADIUS = 0.2
#: Wall thickness, metres, between the inner (water) and outer surfaces.
WALL_THICKNESS = 0.02

UP: Vec = (0, 0, 1)
DOWN: Vec = (0, 0, -1)


@dataclass(frozen=True)
class PartType:
    name: str
    code: int
    connectors: tuple[Vec, ...]
    mouth: Vec | None = None
    transducer: int | None = None
    radius: float = PIPE_RADIUS

    @property
    def is_catcher(self) -> bool:
        return self.mouth is not None


_PARTS = (
    PartType("straight", 1, ((0, 0, 1), (0, 0, -1))),
    PartType("elbow", 2, ((0, 0, 1), (1, 0, 0))),
    PartType("tee", 3, ((0, 0, 1), (1, 0, 0), (-1, 0, 0))),
    PartType("cross", 4, ((1, 0, 0), (0, 1, 0), (-1, 0, 0), (0, -1, 0))),
    PartType("five_way", 5, ((1, 0, 0), (0, 1, 0), (-1, 0, 0), (0, -1, 0), (0, 0, 1))),
    PartType("vertical_catcher", 6, ((0, 0, -1),), mouth=UP, transducer=0),
    PartType("horizontal_catcher", 7, ((1, 0, 0),), mouth=UP, transducer=0),
)

#: name → part type, in catalogue (and keyboard number-key) order.
CATALOGUE: dict[str, PartType] = {p.name: p for p in _PARTS}
#: message code → part type.
BY_CODE: dict[int, PartType] = {p.code: p for p in _PARTS}


class UnknownPart(ValueError):
    """No part with that name or code exists."""


def by_code(code: int) -> PartType:
    try:
        return BY_CODE[int(code)]
    except (KeyError, TypeError, ValueError):
        raise UnknownPart(f"unknown part type code {code!r}; known: {sorted(BY_CODE)}") from None


def name_of(code) -> str:
    """The catalogue name of a ``Part.TYPE_*`` code, or a placeholder naming an unknown one (for display)."""
    try:
        return by_code(code).name
    except UnknownPart:
        return f"unknown part {code}"


def by_name(name: str) -> PartType:
    try:
        return CATALOGUE[name]
    except KeyError:
        raise UnknownPart(f"unknown part {name!r}; known: {', '.join(CATALOGUE)}") from None
