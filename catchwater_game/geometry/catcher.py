"""Catcher funnels: a square rim interpolated down to the round end of a pipe arm.

At the top the rim is square so that it catches every drop falling in its
cell column; at the bottom it must be round to join the pipe. Each of the
``n`` points of the square (n/4 per side: the paper's 4 per side and 16 strips
at n = 16) is joined by a straight line to the matching point of the arm's cut
end, and the sloping strips are split into ``TIERS`` tiers. For the vertical
catcher the round end is the arm's square-cut circle; for the horizontal
catcher it is the ellipse where the arm was sliced on the diagonal (the plane
between the arm and the funnel above it).

The outer skin's top is the cell boundary; the inner skin's top is the cell
boundary less the wall, and a little lower, so the rim between them slopes
inward and a drop that lands on it is thrown into the funnel, not out of it.
"""

from __future__ import annotations

import math

import numpy as np

from ..parts import WALL_THICKNESS
from .mesh import GeometryError, Mesh
from .sliced_cylinder import strip_triangles

#: Tiers each sloping strip is split into.
TIERS = 4
#: Half the cell edge: the outer rim lies on the cell boundary, cell units.
RIM_HALF_SIDE = 0.5
#: Height of the outer rim edge above the part centre, cell units (the top face of the cell).
RIM_HEIGHT = 0.5
#: How far the inner rim edge sits below the outer, cell units, so that the rim slopes into the funnel.
RIM_BEVEL = 0.5 * WALL_THICKNESS
#: How far the outer skin's seam with the pipe is set back towards the mouth, cell units, to keep the wall whole.
OUTER_SETBACK = WALL_THICKNESS


def square_ring(half_side: float, height: float, n: int) -> np.ndarray:
    """(n, 3) points around a horizontal square, n/4 per side, from (s, 0) anticlockwise seen from above.

    Point k sits where the ray at angle 2πk/n would meet the square if the
    square's sides were spread evenly over the angles: corners fall at the 45°
    points, so the square and the circle below share their symmetry.
    """
    eighth = n // 8
    points = np.empty((n, 3))
    for k in range(n):
        t = k / eighth
        if t <= 1:
            x, y = 1.0, t
        elif t <= 3:
            x, y = 2.0 - t, 1.0
        elif t <= 5:
            x, y = -1.0, 4.0 - t
        elif t <= 7:
            x, y = t - 6.0, -1.0
        else:
            x, y = 1.0, t - 8.0
        points[k] = (half_side * x, half_side * y, height)
    return points


def by_angle_about_vertical(ring: np.ndarray) -> np.ndarray:
    """The ring reordered so point k lies at angle 2πk/n about its own centre, seen from above.

    The arm's seam ring, seen from above, is always a circle of radius r (for
    the diagonal cut too: the ellipse on x = z projects to a circle), sampled
    at the same n angles; this puts its points against the square's.
    """
    n = len(ring)
    offset = ring[:, :2] - ring[:, :2].mean(axis=0)
    steps = np.round(np.arctan2(offset[:, 1], offset[:, 0]) / (2 * math.pi / n)).astype(int) % n
    if len(set(steps.tolist())) != n:
        raise GeometryError("the funnel's base ring is not sampled at the n angles of its rim")
    out = np.empty_like(ring)
    out[steps] = ring
    return out


def loft(top: np.ndarray, base: np.ndarray, tiers: int = TIERS) -> Mesh:
    """Straight lines from each top point to its base point, cut into ``tiers``; normals away from the axis."""
    n = len(top)
    fractions = np.linspace(0.0, 1.0, tiers + 1)[:, None, None]
    rings = (1.0 - fractions) * top[None] + fractions * base[None]
    tris = np.concatenate([strip_triangles(n, j * n, (j + 1) * n) for j in range(tiers)])
    return Mesh(rings.reshape(-1, 3), tris)


def rim(outer_top: np.ndarray, inner_top: np.ndarray) -> Mesh:
    """The sloping band between the outer and the inner top square; normal up and into the funnel."""
    n = len(outer_top)
    return Mesh(np.concatenate([inner_top, outer_top]), strip_triangles(n, 0, n))
