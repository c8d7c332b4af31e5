"""What the simulation needs from the geometry: wall triangles, transducers and open mouths, in world metres.

Placed parts are given as ``(part_id, type_name, cell, orientation)`` — a
:class:`PlacedPart`, any 4-tuple in that order, or any object with those
attributes (``type_name`` may also be the message type code). The part in
cell (i, j, k) has its centre at ((i + ½)c, (j + ½)c, (k + ½)c), c the cell
size in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .mesh import GeometryError, Mesh
from .part_mesh import DEFAULT_SECTIONS, PartMesh, check_cell_size, placed_mesh

#: Sections used for collision surfaces when none is given: the simulation bins every triangle.
COLLISION_SECTIONS = 16


class PlacedPart(NamedTuple):
    part_id: int
    type_name: str | int
    cell: tuple[int, int, int]
    orientation: int


@dataclass(frozen=True, eq=False)
class Surfaces:
    """Triangles (M, 3, 3) float64 m, unit ``normals`` (M, 3) towards the side water may be on, ``part_ids`` (M,) int64."""

    triangles: np.ndarray
    normals: np.ndarray
    part_ids: np.ndarray

    def __len__(self) -> int:
        return len(self.triangles)


@dataclass(frozen=True, eq=False)
class Mouths:
    """Open connector mouths: ``part_ids`` (K,), ``connectors`` (K,) link-table indices, ``centres`` (K, 3) m on the
    cell faces, outward unit ``directions`` (K, 3), bore ``radii`` (K,) m."""

    part_ids: np.ndarray
    connectors: np.ndarray
    centres: np.ndarray
    directions: np.ndarray
    radii: np.ndarray

    def __len__(self) -> int:
        return len(self.part_ids)


def as_placed(part) -> PlacedPart:
    """Read one placed part from a tuple or an object with the four attributes."""
    try:
        if isinstance(part, tuple):
            part_id, type_name, cell, orient = part
        else:
            part_id, type_name, cell, orient = part.part_id, part.type_name, part.cell, part.orientation
    except (AttributeError, TypeError, ValueError):
        raise GeometryError(
            f"a placed part is (part_id, type_name, cell, orientation) or has those attributes, got {part!r}"
        ) from None
    if isinstance(part_id, bool) or not isinstance(part_id, (int, np.integer)) or part_id < 0:
        raise GeometryError(f"part id must be a non-negative integer, got {part_id!r}")
    return PlacedPart(int(part_id), type_name, cell, orient)


def _placed(placed_parts, cell_size: float, n: int):
    size = check_cell_size(cell_size)
    for part in placed_parts:
        p = as_placed(part)
        yield p, placed_mesh(p.type_name, p.cell, p.orientation, size, n)


def _surfaces(pieces: list[tuple[int, Mesh]]) -> Surfaces:
    pieces = [(pid, m) for pid, m in pieces if len(m)]
    if not pieces:
        return Surfaces(np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64))
    return Surfaces(
        np.concatenate([m.corners() for _, m in pieces]),
        np.concatenate([m.normals() for _, m in pieces]),
        np.concatenate([np.full(len(m), pid, dtype=np.int64) for pid, m in pieces]),
    )


def collision_surfaces(placed_parts, cell_size: float = 1.0, n: int = COLLISION_SECTIONS) -> Surfaces:
    """Every water-stopping triangle of every part: both skins, the mouth rings and the catcher rims.

    Normals point out of the wall material: into the bore on the inner skin,
    into the air on the outer skin, into the funnel on a catcher's inside.
    """
    return _surfaces([(p.part_id, pm.solid) for p, pm in _placed(placed_parts, cell_size, n)])


def transducers(placed_parts, cell_size: float = 1.0, n: int = COLLISION_SECTIONS) -> Surfaces:
    """The drain disk at the base of every catcher, normals pointing down the drain; other parts give none."""
    return _surfaces([(p.part_id, pm.transducer) for p, pm in _placed(placed_parts, cell_size, n)])


def open_mouths(placed_parts, linked=frozenset(), cell_size: float = 1.0) -> Mouths:
    """The connector mouths not in ``linked``, a set of (part_id, connector_index) pairs that have a neighbour."""
    linked = {(int(a), int(b)) for a, b in linked}
    rows = []
    for p, pm in _placed(placed_parts, cell_size, COLLISION_SECTIONS):
        rows += [(p.part_id, m) for m in pm.mouths if (p.part_id, m.connector) not in linked]
    return Mouths(
        np.array([pid for pid, _ in rows], dtype=np.int64),
        np.array([m.connector for _, m in rows], dtype=np.int64),
        np.array([m.centre for _, m in rows], dtype=np.float64).reshape(-1, 3),
        np.array([m.direction for _, m in rows], dtype=np.float64).reshape(-1, 3),
        np.array([m.radius for _, m in rows], dtype=np.float64),
    )


def part_meshes(placed_parts, cell_size: float = 1.0, n: int = DEFAULT_SECTIONS) -> list[tuple[PlacedPart, PartMesh]]:
    """Each placed part with its meshes in world coordinates (what a viewer draws)."""
    return list(_placed(placed_parts, cell_size, n))
