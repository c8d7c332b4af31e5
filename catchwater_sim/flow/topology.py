"""The static side of the network: every part's connectors in the world, what each one opens onto.

Built once per world revision from plain data and validated, so that the per-step code can trust it:
each connector is *linked* (to a neighbour's facing connector), *open* (re-emits as particles) or
*ground* (open, pointing down on the bottom layer: delivers to the zone under it). Its *slope* says
whether it points down (−z), level (z = 0) or up (+z).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from enum import Enum
from functools import cached_property

import numpy as np

from catchwater_model import orientation as orient
from catchwater_model.parts import PartType, UnknownPart
from catchwater_model.world import Link, PlacedPart, Zone, resolve_part

from .hydraulics import fall_time, fill_for_flow
from .model import ARM_LENGTH_CELLS, FlowParams, InvalidNetwork, Vec3, Vec3i

#: Owner-grid value of a ground cell no zone covers.
_NO_OWNER = -1
#: Longest transit through one part, s: a level part carrying under about 1e-6 of its capacity (a film
#: of a few hundredths of a millimetre at the end of a drain-down) moves at this pace instead of slower.
MAX_TRANSIT_S = 60.0


class Slope(Enum):
    DOWN = -1
    LEVEL = 0
    UP = 1


class PortKind(Enum):
    LINKED = "linked"
    OPEN = "open"
    GROUND = "ground"


@dataclass(frozen=True)
class Port:
    """One connector of a placed part. ``position``: centre of its mouth on the cell face, m."""

    connector: int
    direction: Vec3i
    slope: Slope
    kind: PortKind
    position: Vec3
    neighbour: int | None = None
    neighbour_connector: int | None = None
    #: Zone owner of the ground cell under a GROUND port (None where no zone covers it).
    owner: int | None = None


@dataclass(frozen=True)
class Node:
    """A placed part with its ports, its water volume (m³) and capacity (m³/s).

    ``volume`` is the bore's cross-section times the length of all its arms. A part whose outlet is
    its downward connector is a *drop* (the water falls through it, in ``fall_s``); any other runs
    level, as partly full pipe flow up to ``capacity``, its full-bore flow (see :mod:`.hydraulics`).
    A drop passes at most the same capacity.
    """

    part: PlacedPart
    part_type: PartType
    ports: tuple[Port, ...]
    volume: float
    capacity: float
    centre: Vec3
    #: Rim centre and outward direction of a catcher's mouth, else None.
    rim: Vec3 | None
    rim_direction: Vec3i | None
    #: Seconds the water takes to fall through a drop (None: the part runs level).
    fall_s: float | None = None

    @cached_property
    def outlet_candidates(self) -> tuple[Port, ...]:
        """The 2006 paper §3.5: down if there is a down connector, else the level ones; water never flows uphill."""
        down = tuple(p for p in self.ports if p.slope is Slope.DOWN)
        return down or tuple(p for p in self.ports if p.slope is Slope.LEVEL)

    def transit_time(self, rate: float) -> float:
        """Seconds water entering at ``rate`` m³/s takes to reach the outlet: the fall of a drop (unless
        that would fill it); in a level part the volume its normal depth fills over the rate (length /
        mean velocity), at most :data:`MAX_TRANSIT_S` for a trickle too thin to run."""
        if self.fall_s is not None:
            # More than fills the bore while falling runs full instead, at the flow's velocity.
            return min(self.fall_s, self.volume / rate) if rate > 0.0 else self.fall_s
        q = rate / self.capacity
        if q >= 1.0:
            return self.volume / self.capacity
        if q <= 0.0:
            return MAX_TRANSIT_S
        return min(MAX_TRANSIT_S, self.volume * fill_for_flow(q) / rate)


def _slope(direction: Vec3i) -> Slope:
    return Slope(int(np.sign(direction[2])))


def _face_point(cell: Vec3i, direction: Vec3i, cell_size: float) -> Vec3:
    return tuple((c + 0.5 + ARM_LENGTH_CELLS * d) * cell_size for c, d in zip(cell, direction, strict=True))  # type: ignore[return-value]


def _check_int(value, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidNetwork(f"{what} must be an integer, got {value!r}")
    return int(value)


def _check_world_size(world_size) -> Vec3i:
    try:
        size = tuple(_check_int(n, "world size") for n in world_size)
    except TypeError:
        raise InvalidNetwork(f"world size must be three cell counts (nx, ny, nz), got {world_size!r}") from None
    if len(size) != 3 or min(size) < 1:
        raise InvalidNetwork(f"world size must be three positive cell counts (nx, ny, nz), got {world_size!r}")
    return size  # type: ignore[return-value]


def _owner_grid(zones: Iterable[Zone], size: Vec3i) -> np.ndarray:
    grid = np.full(size[:2], _NO_OWNER, dtype=np.int64)
    for zone in zones:
        owner = _check_int(zone.owner, "zone owner")
        lo = tuple(_check_int(c, "zone min_cell") for c in zone.min_cell)
        hi = tuple(_check_int(c, "zone max_cell") for c in zone.max_cell)
        if owner < 0:
            raise InvalidNetwork(f"zone owner must be a player id >= 0, got {owner}")
        if len(lo) != 2 or len(hi) != 2 or not all(0 <= a < b <= n for a, b, n in zip(lo, hi, size[:2], strict=True)):
            raise InvalidNetwork(
                f"zone of owner {owner} is not a non-empty ground rectangle inside {size[:2]}: {lo}..{hi}"
            )
        patch = grid[lo[0] : hi[0], lo[1] : hi[1]]
        if np.any(patch != _NO_OWNER):
            raise InvalidNetwork(f"zone of owner {owner} ({lo}..{hi}) overlaps another zone")
        patch[...] = owner
    return grid


class Topology:
    """Validated parts, links and zones of one world revision, with each connector resolved to a port.

    ``parts`` are :class:`catchwater_model.world.PlacedPart`; as any input they are checked, so anything with
    their ``id``, ``type`` (a ``PartType``, catalogue name or ``Part.msg`` code), ``cell``, ``orientation``
    and ``owner`` is read the same way.
    """

    def __init__(
        self,
        parts: Iterable[PlacedPart],
        links: Iterable[Link],
        world_size,
        zones: Iterable[Zone],
        params: FlowParams,
    ) -> None:
        self.world_size = _check_world_size(world_size)
        self.zones = tuple(zones)
        self.params = params
        self._owners = _owner_grid(self.zones, self.world_size)
        placed = self._check_parts(parts)
        partners = self._check_links(links, placed)
        self.nodes: dict[int, Node] = {pid: self._node(placed[pid], partners) for pid in sorted(placed)}
        self.links = frozenset(partners)

    def _check_parts(self, parts: Iterable[PlacedPart]) -> dict[int, PlacedPart]:
        placed: dict[int, PlacedPart] = {}
        cells: dict[Vec3i, int] = {}
        for part in parts:
            pid = _check_int(part.id, "part id")
            if pid < 0 or pid in placed:
                raise InvalidNetwork(f"part id {pid} is negative or used twice")
            try:
                part_type = resolve_part(part.type)
                orientation = orient.check_index(part.orientation)
            except (UnknownPart, orient.InvalidOrientation) as exc:
                raise InvalidNetwork(f"part {pid}: {exc}") from None
            cell = tuple(_check_int(c, f"part {pid} cell") for c in part.cell)
            if len(cell) != 3 or not all(0 <= c < n for c, n in zip(cell, self.world_size, strict=True)):
                raise InvalidNetwork(f"part {pid}: cell {part.cell!r} is outside the world {self.world_size}")
            if cell in cells:
                raise InvalidNetwork(f"parts {cells[cell]} and {pid} are both in cell {cell}")
            cells[cell] = pid
            placed[pid] = PlacedPart(pid, part_type, cell, orientation, _check_int(part.owner, f"part {pid} owner"))
        return placed

    @staticmethod
    def _check_links(links: Iterable[Link], placed: dict[int, PlacedPart]) -> dict[tuple[int, int], tuple[int, int]]:
        partners: dict[tuple[int, int], tuple[int, int]] = {}
        for link in links:
            ends = ((link.part_a, link.connector_a), (link.part_b, link.connector_b))
            for pid, con in ends:
                if pid not in placed:
                    raise InvalidNetwork(f"link {link} names part {pid}, which is not in the world")
                if not 0 <= con < len(placed[pid].directions):
                    raise InvalidNetwork(f"link {link}: part {pid} has no connector {con}")
                if (pid, con) in partners:
                    raise InvalidNetwork(f"link {link}: connector {con} of part {pid} is linked twice")
            (a, ca), (b, cb) = ends
            part_a, part_b = placed[a], placed[b]
            dir_a = part_a.directions[ca]
            facing = tuple(x + d for x, d in zip(part_a.cell, dir_a, strict=True)) == part_b.cell
            if a == b or not facing or tuple(-d for d in dir_a) != part_b.directions[cb]:
                raise InvalidNetwork(f"link {link}: the two connectors do not face each other across a cell face")
            partners[(a, ca)] = (b, cb)
            partners[(b, cb)] = (a, ca)
        return partners

    def _node(self, part: PlacedPart, partners) -> Node:
        part_type = part.type
        size = self.params.cell_size
        ports = []
        for con, direction in enumerate(part.directions):
            slope = _slope(direction)
            position = _face_point(part.cell, direction, size)
            if (part.id, con) in partners:
                nb, nb_con = partners[(part.id, con)]
                ports.append(Port(con, direction, slope, PortKind.LINKED, position, nb, nb_con))
            elif slope is Slope.DOWN and part.cell[2] == 0:
                owner = int(self._owners[part.cell[0], part.cell[1]])
                ports.append(Port(con, direction, slope, PortKind.GROUND, position, owner=None if owner < 0 else owner))
            else:
                ports.append(Port(con, direction, slope, PortKind.OPEN, position))
        bore = self.params.bore_for(part_type.radius)
        volume = math.pi * bore * bore / 4.0 * ARM_LENGTH_CELLS * size * len(part.directions)
        capacity = self.params.capacity_for(bore)
        fall_s = None
        if any(port.slope is Slope.DOWN for port in ports):
            # A catcher's water falls through its one arm below the transducer, a pipe's through its cell.
            fall_s = fall_time(ARM_LENGTH_CELLS * size * (1 if part_type.is_catcher else 2))
        rim_dir = orient.rotate(part.orientation, part_type.mouth) if part_type.is_catcher else None
        return Node(
            part=part,
            part_type=part_type,
            ports=tuple(ports),
            volume=volume,
            capacity=capacity,
            centre=_face_point(part.cell, (0, 0, 0), size),
            rim=None if rim_dir is None else _face_point(part.cell, rim_dir, size),
            rim_direction=rim_dir,
            fall_s=fall_s,
        )

    def ground_owner(self, i: int, j: int) -> int | None:
        """The zone owner of ground column (i, j), None where no zone covers it or it is off the ground."""
        if not (0 <= i < self.world_size[0] and 0 <= j < self.world_size[1]):
            return None
        owner = int(self._owners[i, j])
        return None if owner < 0 else owner

    def open_mouths(self) -> tuple[tuple[int, int, Vec3], ...]:
        """(part id, connector, mouth centre) of every open upward connector: these catch rain."""
        return tuple(
            (pid, port.connector, port.position)
            for pid, node in self.nodes.items()
            for port in node.ports
            if port.kind is PortKind.OPEN and port.slope is Slope.UP
        )
