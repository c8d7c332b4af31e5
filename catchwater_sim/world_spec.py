"""One world revision as plain data: what the simulation needs from the game's World message.

The node converts each ``World`` message into a :class:`WorldSpec`; tests and benchmarks build one
from a :class:`catchwater_model.world.World`. Its parts, links and zones are the world's own
(:class:`~catchwater_model.world.PlacedPart`, ``Link``, ``Zone``), read alike by the flow network and the geometry.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from catchwater_model.world import Link, PlacedPart, World, Zone


class InvalidWorld(ValueError):
    """A world revision the simulation cannot use; the message says which field is wrong."""


@dataclass(frozen=True)
class WorldSpec:
    """Grid ``size`` (cells), ``cell_size`` (m), the parts, their links and the ground zones of one revision."""

    revision: int
    size: tuple[int, int, int]
    cell_size: float
    parts: tuple[PlacedPart, ...] = ()
    links: tuple[Link, ...] = ()
    zones: tuple[Zone, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.revision, bool) or not isinstance(self.revision, int) or self.revision < 0:
            raise InvalidWorld(f"revision must be an integer >= 0, got {self.revision!r}")
        size = tuple(self.size)
        if len(size) != 3 or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in size):
            raise InvalidWorld(f"size must be three positive cell counts (nx, ny, nz), got {self.size!r}")
        if not (isinstance(self.cell_size, (int, float)) and math.isfinite(self.cell_size) and self.cell_size > 0):
            raise InvalidWorld(f"cell_size must be a positive length in m, got {self.cell_size!r}")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "cell_size", float(self.cell_size))
        object.__setattr__(self, "parts", tuple(self.parts))
        object.__setattr__(self, "links", tuple(self.links))
        object.__setattr__(self, "zones", tuple(self.zones))

    @property
    def extent_m(self) -> tuple[float, float, float]:
        """The world box's edges (m): size × cell size."""
        return tuple(n * self.cell_size for n in self.size)  # type: ignore[return-value]

    @property
    def ground_cells(self) -> int:
        return self.size[0] * self.size[1]

    def zone_areas(self) -> dict[int, int]:
        """Owner → ground cells of their zone(s)."""
        areas: dict[int, int] = {}
        for z in self.zones:
            cells = (z.max_cell[0] - z.min_cell[0]) * (z.max_cell[1] - z.min_cell[1])
            areas[z.owner] = areas.get(z.owner, 0) + cells
        return areas

    def same_grid(self, other: WorldSpec) -> bool:
        """Whether both revisions have the same grid (size and cell size): the fluid's box is the same."""
        return self.size == other.size and self.cell_size == other.cell_size


def from_world(world: World, zones: Iterable[Zone] = (), cell_size: float = 1.0) -> WorldSpec:
    """The spec of a game :class:`World` (its current revision) with the given ground zones."""
    return WorldSpec(
        revision=world.revision,
        size=tuple(world.size),
        cell_size=cell_size,
        parts=tuple(sorted(world.parts.values(), key=lambda p: p.id)),
        links=tuple(world.links()),
        zones=tuple(Zone(z.owner, tuple(z.min_cell), tuple(z.max_cell)) for z in zones),
    )
