"""Small test and benchmark scenes: tank walls, thin sheets, pipe walls, a dam-break column.

The game's own geometry comes from the geometry module; these shapes exist so
that the validation tests and the benchmark build the same scenes.
"""

from __future__ import annotations

import math

import numpy as np

from .fluid import Fluid
from .params import SPHParams


def quad(corner, edge_u, edge_v, normal, cells_u: int = 1, cells_v: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The parallelogram corner + [0, 1]·edge_u + [0, 1]·edge_v (m) as 2·cells_u·cells_v triangles with
    the given water-side normal: (triangles (M, 3, 3), normals (M, 3))."""
    corner, edge_u, edge_v = (np.asarray(a, dtype=np.float64) for a in (corner, edge_u, edge_v))
    u = np.arange(cells_u + 1) / cells_u
    v = np.arange(cells_v + 1) / cells_v
    grid = corner + u[:, None, None] * edge_u + v[None, :, None] * edge_v
    a, b, c, d = grid[:-1, :-1], grid[1:, :-1], grid[1:, 1:], grid[:-1, 1:]
    triangles = np.concatenate([np.stack([a, b, c], axis=-2), np.stack([a, c, d], axis=-2)]).reshape(-1, 3, 3)
    return triangles, np.broadcast_to(np.asarray(normal, dtype=np.float64), (len(triangles), 3)).copy()


def tank_walls(low, high) -> tuple[np.ndarray, np.ndarray]:
    """The four side walls of the box [low, high] (m), normals inward; the ground is the floor, the top open."""
    lo, hi = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    size = hi - lo
    ex, ey, ez = np.array([size[0], 0, 0]), np.array([0, size[1], 0]), np.array([0, 0, size[2]])
    parts = [
        quad(lo, ey, ez, (1, 0, 0)),
        quad(lo + ex, ey, ez, (-1, 0, 0)),
        quad(lo, ex, ez, (0, 1, 0)),
        quad(lo + ey, ex, ez, (0, -1, 0)),
    ]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def cylinder(centre, radius: float, length: float, segments: int, rings: int, inward: bool):
    """A closed tube of triangles along +y from ``centre`` (m): ``segments`` facets around, ``rings`` along;
    normals point to the axis (``inward``, water inside) or away from it."""
    centre = np.asarray(centre, dtype=np.float64)
    theta = 2.0 * math.pi * np.arange(segments + 1) / segments
    ys = length * np.arange(rings + 1) / rings
    ring = np.stack([radius * np.cos(theta), np.zeros_like(theta), radius * np.sin(theta)], axis=1)
    grid = centre + ring[:, None, :] + np.stack([np.zeros_like(ys), ys, np.zeros_like(ys)], axis=1)[None]
    a, b, c, d = grid[:-1, :-1], grid[1:, :-1], grid[1:, 1:], grid[:-1, 1:]
    triangles = np.concatenate([np.stack([a, b, c], axis=-2), np.stack([a, c, d], axis=-2)]).reshape(-1, 3, 3)
    mid = triangles.mean(axis=1) - centre
    mid[:, 1] = 0.0
    outward = mid / np.linalg.norm(mid, axis=1)[:, None]
    return triangles, -outward if inward else outward


def dam_break(column: float, params: SPHParams | None = None, width: float | None = None,
              tank_length: float = 4.0, seed: int = 0) -> Fluid:  # fmt: skip
    """A square column of water, ``column`` m high and long, ``width`` m wide (default = column), at the
    back of a tank ``tank_length`` columns long with walls on four sides and the ground as floor.

    Particles start on a cubic lattice half a spacing off every wall, at rest.
    """
    p = SPHParams() if params is None else params
    s = p.spacing
    width = column if width is None else width
    high = (tank_length * column, width, 2.0 * column)
    fluid_count = round(column / s) ** 2 * round(width / s)
    fluid = Fluid(p, (0.0, 0.0, 0.0), high, capacity=fluid_count, seed=seed)
    fluid.set_surfaces(*tank_walls((0.0, 0.0, 0.0), high))
    xs = (np.arange(round(column / s)) + 0.5) * s
    ys = (np.arange(round(width / s)) + 0.5) * s
    gx, gy, gz = np.meshgrid(xs, ys, xs, indexing="ij")
    positions = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    fluid.add_particles(positions, np.zeros_like(positions))
    return fluid
