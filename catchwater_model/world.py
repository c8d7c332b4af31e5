"""The pipe world: parts on a grid and the doubly linked graph of their connectors.

The 2006 paper §3.4: when a part is committed, each connector of its canonical link
table is rotated into the world; ``cell + direction`` is the neighbour cell;
where the part there has a connector facing back (direction ``-d``), the two
link. Each *link entry* records the neighbour's part id and the index of the
neighbour's back-facing connector, so the structure is a doubly linked graph
with one node per part. A connector without a link is *open*.

The link set is a function of the set of parts alone (a connector faces one
cell, and no part has two connectors with the same direction), so placing
parts in any order, or rebuilding from a list of parts, gives the same graph.

Public API::

    world = World(size=(8, 8, 6))
    verdict = world.can_place("elbow", (2, 2, 2), orientation=0)   # changes nothing
    verdict.ok, verdict.code, verdict.reason, verdict.links        # links: ghost is part 0
    part = world.place("elbow", (2, 2, 2), 0, owner=1)             # raises PlacementError
    world.remove(part.id)                                          # unlinks both sides
    world.parts, world.part_at(cell), world.link_of(part_id, connector)
    world.links(), world.open_connectors(), world.revision, world.next_part_id
    world.to_dict(), World.from_dict(d), world.clone()
    ground_zones(size, owners) -> list[Zone]                       # one strip per owner

Part ids start at 1 and are never reused (``0`` is the ghost of a cursor).
``revision`` rises by exactly one per accepted structural change.

Zones: the ground (``nx × ny`` cells at ``k = 0``) is cut into strips along
x, one per owner in the order given: owner ``s`` of ``N`` gets the ground
cells with ``i`` in ``[s·nx // N, (s+1)·nx // N)`` and every ``j``. The strips
are equal when ``N`` divides ``nx`` (2 players on 8 × 8: two 4 × 8 halves),
and otherwise differ by at most one column of cells.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from catchwater_model import orientation
from catchwater_model.parts import PartType, UnknownPart, Vec, by_code, by_name
from catchwater_msgs_py.codes import ResultCode

Cell = tuple[int, int, int]

#: Default grid size in cells (nx, ny, nz).
DEFAULT_SIZE: Cell = (8, 8, 6)
#: Cell edge, metres (the parts catalogue assumes 1 m cells).
CELL_SIZE = 1.0
#: Part id shown for a cursor's ghost in would-be links.
GHOST_ID = 0
#: First id a placed part gets.
FIRST_PART_ID = 1


class LinkEnd(NamedTuple):
    """One side of a link, as stored at the other side: the neighbour and its back-facing connector."""

    part: int
    connector: int


class Link(NamedTuple):
    """A link, listed once with ``part_a < part_b`` (``Link.msg``)."""

    part_a: int
    connector_a: int
    part_b: int
    connector_b: int


class OpenConnector(NamedTuple):
    """A connector with no link: where flow leaves the structure (``cell + direction`` is where it goes)."""

    part: int
    connector: int
    cell: Cell
    direction: Vec


class Zone(NamedTuple):
    """A player's patch of ground: cells ``i`` in ``[min_cell[0], max_cell[0])``, ``j`` in ``[min_cell[1], max_cell[1])``."""

    owner: int
    min_cell: tuple[int, int]
    max_cell: tuple[int, int]

    @property
    def area_cells(self) -> int:
        return (self.max_cell[0] - self.min_cell[0]) * (self.max_cell[1] - self.min_cell[1])


@dataclass(frozen=True)
class PlacedPart:
    """A part in the world; ``directions[c]`` is connector ``c`` rotated into the world frame."""

    id: int
    type: PartType
    cell: Cell
    orientation: int
    owner: int
    directions: tuple[Vec, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "directions", _world_directions(self.type, self.orientation))

    def connector_facing(self, direction: Vec) -> int | None:
        """Index of the connector whose world direction is ``direction``, if any."""
        for index, d in enumerate(self.directions):
            if d == direction:
                return index
        return None


@dataclass(frozen=True)
class Verdict:
    """What :meth:`World.can_place` found: OK or a specific reason, and the links a placement would make."""

    code: ResultCode
    reason: str = ""
    links: tuple[Link, ...] = ()

    @property
    def ok(self) -> bool:
        return self.code is ResultCode.OK


class PlacementError(ValueError):
    """A placement was refused; ``code`` is the :class:`ResultCode` and ``reason`` the human text."""

    def __init__(self, code: ResultCode, reason: str) -> None:
        super().__init__(reason)
        self.code = code
        self.reason = reason


class UnknownPartId(KeyError):
    """No placed part has that id."""


def _world_directions(part: PartType, orient: int) -> tuple[Vec, ...]:
    return tuple(orientation.rotate(orient, c) for c in part.connectors)


def _neg(v: Vec) -> Vec:
    return (-v[0], -v[1], -v[2])


def _add(a: Cell, b: Vec) -> Cell:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def as_cell(value) -> Cell | None:
    """``value`` as a cell of three Python ints, or None if it is not three integers."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        return None
    if len(value) != 3 or not all(_is_int(c) for c in value):
        return None
    return (int(value[0]), int(value[1]), int(value[2]))


def resolve_part(part: PartType | str | int) -> PartType:
    """The catalogue entry for a PartType, name or ``Part.TYPE_*`` code; raises UnknownPart."""
    if isinstance(part, PartType):
        return by_name(part.name)
    if isinstance(part, str):
        return by_name(part)
    if _is_int(part):
        return by_code(part)
    raise UnknownPart(f"a part type is a PartType, a catalogue name or a Part.msg code, not {part!r}")


def ground_zones(size: Sequence[int], owners: Sequence[int]) -> list[Zone]:
    """One strip of ground along x per owner, in the order given (see the module docstring)."""
    nx, ny = int(size[0]), int(size[1])
    count = len(owners)
    if count > nx:
        raise ValueError(f"{count} zones do not fit in {nx} columns of ground")
    return [Zone(owner, (s * nx // count, 0), ((s + 1) * nx // count, ny)) for s, owner in enumerate(owners)]


def _check_size(size) -> Cell:
    cell = as_cell(size)
    if cell is None or min(cell) < 1:
        raise ValueError(f"world size must be three positive integers (nx, ny, nz), got {size!r}")
    return cell


class World:
    """The placed parts, indexed by id and by cell, and their link graph (see the module docstring)."""

    def __init__(self, size: Sequence[int] = DEFAULT_SIZE) -> None:
        self.size: Cell = _check_size(size)
        self.revision = 0
        self.next_part_id = FIRST_PART_ID
        self._parts: dict[int, PlacedPart] = {}
        self._by_cell: dict[Cell, int] = {}
        self._links: dict[int, list[LinkEnd | None]] = {}

    # --- queries -----------------------------------------------------------

    @property
    def parts(self) -> Mapping[int, PlacedPart]:
        """Placed parts by id, in placement order (read-only view)."""
        return MappingProxyType(self._parts)

    def in_bounds(self, cell: Cell) -> bool:
        return all(0 <= c < n for c, n in zip(cell, self.size, strict=True))

    def part_at(self, cell: Sequence[int]) -> PlacedPart | None:
        key = as_cell(cell)
        part_id = self._by_cell.get(key) if key is not None else None
        return None if part_id is None else self._parts[part_id]

    def link_of(self, part_id: int, connector: int) -> LinkEnd | None:
        """The link entry of one connector: the neighbour and its back-facing connector, or None when open."""
        if part_id not in self._links:
            raise UnknownPartId(f"no placed part with id {part_id!r}")
        return self._links[part_id][connector]

    def links(self) -> list[Link]:
        """Every link once, ``part_a < part_b``, sorted."""
        out = []
        for part_id, entries in self._links.items():
            for connector, end in enumerate(entries):
                if end is not None and part_id < end.part:
                    out.append(Link(part_id, connector, end.part, end.connector))
        return sorted(out)

    def open_connectors(self) -> list[OpenConnector]:
        """Every connector without a link, by part id then connector index."""
        out = []
        for part_id in sorted(self._parts):
            part = self._parts[part_id]
            for connector, end in enumerate(self._links[part_id]):
                if end is None:
                    out.append(OpenConnector(part_id, connector, part.cell, part.directions[connector]))
        return out

    def owned_by(self, owner: int) -> list[PlacedPart]:
        """The parts an owner placed that still stand, oldest first."""
        return [p for p in self._parts.values() if p.owner == owner]

    def can_place(self, part: PartType | str | int, cell: Sequence[int], orient: int) -> Verdict:
        """Whether ``part`` may go to ``cell`` in orientation index ``orient``, and the links it would make.

        Changes nothing. Checks, in order: the part exists, the orientation is
        one of the 24, the cell is three integers, inside the world, and free.
        """
        try:
            kind = resolve_part(part)
        except UnknownPart as exc:
            return Verdict(ResultCode.UNKNOWN_PART, str(exc))
        try:
            orient = orientation.check_index(orient)
        except orientation.InvalidOrientation as exc:
            return Verdict(ResultCode.INVALID_ORIENTATION, str(exc))
        key = as_cell(cell)
        if key is None:
            return Verdict(ResultCode.MALFORMED, f"a cell is three integers (i, j, k), got {cell!r}")
        if not self.in_bounds(key):
            return Verdict(ResultCode.OUT_OF_BOUNDS, f"cell {key} is outside the {self.size} world")
        if key in self._by_cell:
            return Verdict(ResultCode.OCCUPIED, f"cell {key} already holds part #{self._by_cell[key]}")
        ends = self._would_link(_world_directions(kind, orient), key)
        links = tuple(Link(GHOST_ID, c, end.part, end.connector) for c, end in enumerate(ends) if end is not None)
        return Verdict(ResultCode.OK, "", links)

    def _would_link(self, directions: Sequence[Vec], cell: Cell) -> list[LinkEnd | None]:
        ends: list[LinkEnd | None] = []
        for d in directions:
            neighbour_id = self._by_cell.get(_add(cell, d))
            back = None if neighbour_id is None else self._parts[neighbour_id].connector_facing(_neg(d))
            ends.append(None if back is None else LinkEnd(neighbour_id, back))
        return ends

    # --- changes -----------------------------------------------------------

    def place(self, part: PartType | str | int, cell: Sequence[int], orient: int, owner: int) -> PlacedPart:
        """Commit a part: give it the next id, link it to every neighbour facing back; raises PlacementError."""
        verdict = self.can_place(part, cell, orient)
        if not verdict.ok:
            raise PlacementError(verdict.code, verdict.reason)
        if not _is_int(owner) or owner < 0:
            raise PlacementError(ResultCode.MALFORMED, f"owner must be a player id >= 0, got {owner!r}")
        placed = PlacedPart(self.next_part_id, resolve_part(part), as_cell(cell), int(orient), int(owner))
        self._insert(placed)
        self.next_part_id += 1
        self.revision += 1
        return placed

    def remove(self, part_id: int) -> PlacedPart:
        """Take a part out (undo): both sides of each of its links become open."""
        if part_id not in self._parts:
            raise UnknownPartId(f"no placed part with id {part_id!r}")
        for end in self._links[part_id]:
            if end is not None:
                self._links[end.part][end.connector] = None
        part = self._parts.pop(part_id)
        del self._links[part_id]
        del self._by_cell[part.cell]
        self.revision += 1
        return part

    def _insert(self, part: PlacedPart) -> None:
        ends = self._would_link(part.directions, part.cell)
        self._parts[part.id] = part
        self._by_cell[part.cell] = part.id
        self._links[part.id] = ends
        for connector, end in enumerate(ends):
            if end is not None:
                self._links[end.part][end.connector] = LinkEnd(part.id, connector)

    # --- value semantics ---------------------------------------------------

    def to_dict(self) -> dict:
        """JSON-able snapshot; links are not stored since they follow from the parts."""
        return {
            "size": list(self.size),
            "revision": self.revision,
            "next_part_id": self.next_part_id,
            "parts": [
                {"id": p.id, "type": p.type.name, "cell": list(p.cell), "orientation": p.orientation, "owner": p.owner}
                for p in self._parts.values()
            ],
        }

    @classmethod
    def from_dict(cls, data: Mapping) -> World:
        """Rebuild a world from :meth:`to_dict` output; raises ValueError on inconsistent data."""
        try:
            world = cls(data["size"])
            world.revision = int(data["revision"])
            world.next_part_id = int(data["next_part_id"])
            for entry in data["parts"]:
                world._restore(entry["id"], entry["type"], entry["cell"], entry["orientation"], entry["owner"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"not a serialised world: {exc!r}") from None
        return world

    @classmethod
    def from_parts(cls, size: Sequence[int], parts: Iterable[PlacedPart]) -> World:
        """A world holding exactly these parts (ids kept), its links computed afresh."""
        parts = sorted(parts, key=lambda p: p.id)
        world = cls(size)
        world.next_part_id = max([FIRST_PART_ID - 1, *(p.id for p in parts)]) + 1
        for p in parts:
            world._restore(p.id, p.type.name, p.cell, p.orientation, p.owner)
        return world

    def _restore(self, part_id, type_name, cell, orient, owner) -> None:
        if not _is_int(part_id) or not FIRST_PART_ID <= part_id < self.next_part_id or part_id in self._parts:
            raise ValueError(f"part id {part_id!r} is repeated or not below next_part_id {self.next_part_id}")
        verdict = self.can_place(type_name, cell, orient)
        if not verdict.ok:
            raise ValueError(f"part #{part_id}: {verdict.reason}")
        if not _is_int(owner) or owner < 0:
            raise ValueError(f"part #{part_id}: owner must be >= 0, got {owner!r}")
        self._insert(PlacedPart(int(part_id), resolve_part(type_name), as_cell(cell), int(orient), int(owner)))

    def clone(self) -> World:
        return World.from_dict(self.to_dict())

    def __eq__(self, other: object) -> bool:
        return isinstance(other, World) and self.to_dict() == other.to_dict()

    __hash__ = None  # mutable value
