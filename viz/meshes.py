"""Triangle meshes for parts, ghosts and the water inside parts, in world coordinates (metres).

The geometry itself is ``catchwater_model.geometry`` (the same surfaces the
simulation collides with, so what is drawn is what the water meets); this
module adapts it to what Rerun's Mesh3D takes: float32 vertices, uint32
triangles and per-vertex normals for shading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catchwater_model import geometry, parts


@dataclass(frozen=True)
class TriMesh:
    """Vertices (N, 3) float32 in metres, triangles (M, 3) uint32, per-vertex unit normals (N, 3)."""

    vertices: np.ndarray
    triangles: np.ndarray

    @property
    def normals(self) -> np.ndarray:
        return vertex_normals(self.vertices, self.triangles)


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted average of the faces around each vertex, normalised (zero where degenerate)."""
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.intp)
    face = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    acc = np.zeros_like(v)
    for corner in range(3):
        np.add.at(acc, t[:, corner], face)
    length = np.linalg.norm(acc, axis=1, keepdims=True)
    return (acc / np.where(length > 0, length, 1.0)).astype(np.float32)


def cell_centre(cell, cell_size: float) -> np.ndarray:
    """Centre of grid cell (i, j, k), metres (the cell spans [i, i+1)·cell_size, …)."""
    return (np.asarray(cell, dtype=np.float64) + 0.5) * cell_size


def _tri(mesh: geometry.Mesh) -> TriMesh:
    return TriMesh(mesh.vertices.astype(np.float32), mesh.triangles.astype(np.uint32))


def warm_up() -> None:
    """Build every catalogue part once (the geometry caches it), so the first placement or ghost costs no build."""
    for name in parts.CATALOGUE:
        geometry.part_mesh(name)


def part_meshes(type_name, cell, orientation_index: int, cell_size: float) -> tuple[TriMesh, TriMesh]:
    """(outer, inner) skins of part ``type_name`` placed at ``cell`` with ``orientation_index``, world metres."""
    placed = geometry.placed_mesh(type_name, cell, orientation_index, cell_size)
    return _tri(placed.outer), _tri(placed.inner)


def water_mesh(type_name, orientation_index: int, fill: float, cell, cell_size: float) -> TriMesh | None:
    """The water inside a part ``fill`` (0..1 of its bore) full; None when dry."""
    if not 0.0 <= fill <= 1.0:
        raise ValueError(f"fill must be in [0, 1], got {fill!r}")
    if fill == 0.0:
        return None
    return _tri(geometry.water_mesh(type_name, orientation_index, fill, cell, cell_size))
