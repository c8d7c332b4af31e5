"""What the simulation needs from the geometry: wall triangles and transducers, in world metres.

A placed part is a :class:`catchwater_model.world.PlacedPart` (the world's and
the simulation's world revision's); only its ``id``, ``type``, ``cell`` and
``orientation`` are read, and ``type`` may also be a catalogue name or a
``Part.msg`` type code. The part in
cell (i, j, k) has its centre at ((i + ½)c, (j + ½)c, (k + ½)c), c the cell
size in metres. (Which mouths are open is the flow network's business:
:mod:`catchwater_sim.flow.topology`.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import GeometryError, Mesh
from .part_mesh import check_cell_size, placed_mesh

#: Sections used for collision surfaces when none is given: the simulation bins every triangle.
COLLISION_SECTIONS = 16


@dataclass(frozen=True, eq=False)
class Surfaces:
    """Triangles (M, 3, 3) float64 m, unit ``normals`` (M, 3) towards the side water may be on, ``part_ids`` (M,) int64."""

    triangles: np.ndarray
    normals: np.ndarray
    part_ids: np.ndarray

    def __len__(self) -> int:
        return len(self.triangles)


def _as_placed(part) -> tuple[int, object, object, object]:
    """(id, type, cell, orientation) of one placed part."""
    try:
        part_id, kind, cell, orient = part.id, part.type, part.cell, part.orientation
    except AttributeError:
        raise GeometryError(f"a placed part has an id, type, cell and orientation, got {part!r}") from None
    if isinstance(part_id, bool) or not isinstance(part_id, (int, np.integer)) or part_id < 0:
        raise GeometryError(f"part id must be a non-negative integer, got {part_id!r}")
    return int(part_id), kind, cell, orient


def _placed(placed_parts, cell_size: float, n: int):
    size = check_cell_size(cell_size)
    for part in placed_parts:
        part_id, kind, cell, orient = _as_placed(part)
        yield part_id, placed_mesh(kind, cell, orient, size, n)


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
    return _surfaces([(pid, pm.solid) for pid, pm in _placed(placed_parts, cell_size, n)])


def transducers(placed_parts, cell_size: float = 1.0, n: int = COLLISION_SECTIONS) -> Surfaces:
    """The transducer disc across every catcher's outlet, normals pointing down the outlet; other parts give none."""
    return _surfaces([(pid, pm.transducer) for pid, pm in _placed(placed_parts, cell_size, n)])
