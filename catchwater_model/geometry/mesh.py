"""Indexed triangle meshes and the checks that make a mesh trustworthy.

A :class:`Mesh` is a value: read-only ``vertices`` (N, 3) float64 in metres and
``triangles`` (M, 3) int32 whose corners run counter-clockwise seen from the
side the normal points to. The topology checks here (edge use, Euler
characteristic, signed volume) are what the tests use to call a mesh closed
and outward-facing, so they are kept small enough to verify by hand.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

#: Vertices closer than this (metres) are the same vertex when welding.
WELD_TOLERANCE = 1e-9


class GeometryError(ValueError):
    """A geometry request with arguments that cannot describe a real part or water body."""


@dataclass(frozen=True, eq=False)
class Mesh:
    """Triangle mesh: ``vertices`` (N, 3) float64 m, ``triangles`` (M, 3) int32 vertex indices."""

    vertices: np.ndarray
    triangles: np.ndarray

    def __post_init__(self) -> None:
        v = np.array(self.vertices, dtype=np.float64).reshape(-1, 3)
        t = np.array(self.triangles, dtype=np.int32).reshape(-1, 3)
        if t.size and (t.min() < 0 or t.max() >= len(v)):
            raise GeometryError(f"triangle index out of range for {len(v)} vertices")
        v.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "triangles", t)

    @staticmethod
    def empty() -> Mesh:
        return Mesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32))

    def __len__(self) -> int:
        return len(self.triangles)

    def corners(self) -> np.ndarray:
        """(M, 3, 3) corner coordinates of every triangle."""
        return self.vertices[self.triangles]

    def normals(self) -> np.ndarray:
        """(M, 3) unit normals (right-hand rule over the corner order), read-only; zero for a degenerate
        triangle. Worked out once per mesh: the placed parts' meshes are asked at every world revision."""
        cached = self.__dict__.get("_normals")
        if cached is None:
            c = self.corners()
            n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
            length = np.linalg.norm(n, axis=1, keepdims=True)
            cached = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
            cached.setflags(write=False)
            object.__setattr__(self, "_normals", cached)
        return cached

    def volume(self) -> float:
        """Signed volume, m³ (divergence theorem); positive for a closed mesh whose normals point out."""
        c = self.corners()
        return float(np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2])).sum() / 6.0)

    def area(self) -> float:
        c = self.corners()
        return float(np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1).sum() / 2.0)

    def flipped(self) -> Mesh:
        """The same surface with every normal reversed."""
        return Mesh(self.vertices, self.triangles[:, ::-1])

    def transformed(self, rotation, translation=(0.0, 0.0, 0.0), scale: float = 1.0) -> Mesh:
        """``scale · R · v + translation`` for every vertex (R a proper rotation keeps the orientation)."""
        r = np.asarray(rotation, dtype=np.float64)
        v = scale * (self.vertices @ r.T) + np.asarray(translation, dtype=np.float64)
        return Mesh(v, self.triangles)


def concat(meshes) -> Mesh:
    """One mesh holding all the given meshes' triangles (no vertices merged)."""
    meshes = [m for m in meshes if len(m.vertices)]
    if not meshes:
        return Mesh.empty()
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return Mesh(
        np.concatenate([m.vertices for m in meshes]),
        np.concatenate([m.triangles + o for m, o in zip(meshes, offsets, strict=True)]),
    )


def weld(mesh: Mesh, tolerance: float = WELD_TOLERANCE) -> Mesh:
    """Merge vertices that coincide within ``tolerance``, drop triangles that collapse and unused vertices.

    Pieces generated separately (the arms of a tee, a funnel and its pipe) share
    their seam vertices only after welding; that is what makes the whole closed.
    """
    if not len(mesh.triangles):
        return Mesh.empty()
    keys = np.round(mesh.vertices / tolerance).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    tris = inverse.reshape(-1)[mesh.triangles]
    keep = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
    return compact(Mesh(mesh.vertices[first], tris[keep]))


def compact(mesh: Mesh) -> Mesh:
    """Drop the vertices no triangle uses."""
    used, tris = np.unique(mesh.triangles, return_inverse=True)
    return Mesh(mesh.vertices[used], tris.reshape(-1, 3))


def directed_edge_counts(mesh: Mesh) -> Counter:
    t = mesh.triangles
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    return Counter(map(tuple, edges.tolist()))


def is_closed_and_oriented(mesh: Mesh) -> bool:
    """Every edge is used by exactly two triangles, once in each direction (a closed, consistently oriented surface)."""
    counts = directed_edge_counts(mesh)
    return bool(counts) and all(n == 1 and counts.get((b, a)) == 1 for (a, b), n in counts.items())


def boundary_edges(mesh: Mesh) -> list[tuple[int, int]]:
    """Directed edges whose reverse is not in the mesh: the rims of an open surface."""
    counts = directed_edge_counts(mesh)
    return [e for e in counts if (e[1], e[0]) not in counts]


def euler_characteristic(mesh: Mesh) -> int:
    """V − E + F over the vertices the triangles use; 2 − 2·genus per closed component."""
    used = np.unique(mesh.triangles)
    edges = {tuple(sorted(e)) for e in directed_edge_counts(mesh)}
    return len(used) - len(edges) + len(mesh.triangles)


def component_count(mesh: Mesh) -> int:
    """Number of edge-connected pieces of the surface."""
    parent = list(range(len(mesh.vertices)))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b, c in mesh.triangles.tolist():
        for u, v in ((a, b), (b, c)):
            ru, rv = find(u), find(v)
            if ru != rv:
                parent[ru] = rv
    return len({find(int(v)) for v in np.unique(mesh.triangles)})
