"""The sliced cylinder: the one building block of every pipe arm.

Every arm is modelled in one frame: its clean end (the connector mouth) in the
plane y = −0.5, its cut end at y = cut(x, z) near the part centre, "down" at
+Z, the wall at radius r around the Y axis sampled at ``n`` angles
θᵢ = −π + 2πi/n with x = r cos θ, z = r sin θ.

A cut is the lower envelope of a few planes, y = min_k(a_k·x + b_k·z + c_k).
The paper names three: ``x`` (one plane y = x), ``min(x, −x)`` and
``min(x, z)``. We derive every arm's cut from where its neighbours are: the
arm keeps the points that lie nearer its own connector than any neighbour's,
so the plane between two arms is their bisector and the two walls end on the
same curve — no gap and no overlap (see :func:`cut_between`).

Angles are taken from a table that is exactly symmetric under the eight
symmetries of the square (n a multiple of 8), so a seam vertex computed by two
arms under two grid rotations is the same float, bit for bit, and every kink
of a cut (all at multiples of 45°) falls on a sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .mesh import GeometryError, Mesh

#: y of every arm's clean end (the connector mouth on the cell face), cell units.
CLEAN_END_Y = -0.5
#: The angle count must be a multiple of this so that the 45° kinks are samples.
SECTION_MULTIPLE = 8
#: The arm axis in the arm frame points from the centre towards the mouth.
ARM_DIRECTION = (0, -1, 0)
#: Floating-point slack when comparing plane heights on the unit circle.
ROUNDING = 1e-12


def check_sections(n) -> int:
    """Return ``n`` if it is a usable section count (a positive multiple of 8), else raise."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < SECTION_MULTIPLE or n % SECTION_MULTIPLE:
        raise GeometryError(f"section count n must be a multiple of {SECTION_MULTIPLE} and at least that, got {n!r}")
    return int(n)


def circle_table(n: int) -> np.ndarray:
    """(n, 2) (cos θᵢ, sin θᵢ) for θᵢ = −π + 2πi/n, built from one octant so the set is exactly square-symmetric."""
    n = check_sections(n)
    eighth, quarter = n // 8, n // 4
    octant = [(math.cos(2 * math.pi * j / n), math.sin(2 * math.pi * j / n)) for j in range(eighth)]
    diagonal = math.sqrt(0.5)
    first_quadrant = octant + [(diagonal, diagonal)] + [(s, c) for c, s in reversed(octant[1:])]
    assert len(first_quadrant) == quarter
    table = np.empty((n, 2))
    for q in range(4):
        for j, (c, s) in enumerate(first_quadrant):
            for _ in range(q):
                c, s = -s, c
            # Angle index m = i − n/2, so angle 0 sits at i = n/2.
            table[(q * quarter + j + n // 2) % n] = (c, s)
    return table


@dataclass(frozen=True)
class Cut:
    """The cut end of an arm: y = min over ``planes`` of (a·x + b·z + c), arm frame, cell units."""

    planes: tuple[tuple[float, float, float], ...]

    def __post_init__(self) -> None:
        if not self.planes:
            raise GeometryError("a cut needs at least one plane")
        # The envelope does not depend on the order of its planes; a canonical order makes equal cuts compare equal.
        object.__setattr__(self, "planes", tuple(sorted(dict.fromkeys(tuple(map(float, p)) for p in self.planes))))

    def __call__(self, x, z) -> np.ndarray:
        p = np.asarray(self.planes, dtype=np.float64)
        x = np.asarray(x, dtype=np.float64)[..., None]
        z = np.asarray(z, dtype=np.float64)[..., None]
        return np.min(p[:, 0] * x + p[:, 1] * z + p[:, 2], axis=-1)


#: The paper's cuts: y = x; y = x and y = −x; y = x and y = z.
CUT_X = Cut(((1.0, 0.0, 0.0),))
CUT_X_MINUS_X = Cut(((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)))
CUT_X_Z = Cut(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)))
#: A straight pipe's half: cut square across at the centre.
CUT_FLAT = Cut(((0.0, 0.0, 0.0),))


def cut_between(neighbours, setback: float = 0.0) -> Cut:
    """The cut that keeps the points nearer this arm (−Y) than any of ``neighbours`` (grid unit vectors, arm frame).

    The bisector of −Y and a neighbour d is p·(−Y − d) = 0. ``setback`` (cell
    units) moves every plane that far towards this arm's mouth; catchers use it
    on the outer skin so that the wall keeps its thickness where the funnel
    meets the pipe.
    """
    planes = []
    for d in neighbours:
        a, b, c = (int(v) for v in d)
        if abs(a) + abs(b) + abs(c) != 1:
            raise GeometryError(f"neighbour direction {d!r} is not a grid unit vector")
        if b == -1:
            raise GeometryError("a neighbour cannot point the same way as the arm")
        # −(1 + b)·y − a·x − c·z ≥ setback·|−Y − d|  ⇔  y ≤ (−a·x − c·z − setback·|−Y − d|) / (1 + b)
        gap = setback * math.sqrt(a * a + (1 + b) ** 2 + c * c)
        # Adding 0.0 turns −0.0 into 0.0 so equal planes compare equal.
        planes.append((-a / (1 + b) + 0.0, -c / (1 + b) + 0.0, -gap / (1 + b) + 0.0))
    return Cut(tuple(_envelope_planes(planes)))


def _envelope_planes(planes: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
    """Drop the planes that never come lowest (the cross's y = 0 under min(x, −x)), for cuts through the axis.

    The grid planes (coefficients 0 or ±1) only cross each other at multiples
    of 45° round the circle, so between two such directions a plane minus the
    envelope of the others is one sinusoid, which cannot dip below zero inside
    a stretch shorter than π while being non-negative at its ends: checking the
    eight 45° directions is exact.
    """
    if any(c != 0.0 for _, _, c in planes):
        return planes
    angles = np.arange(8) * (math.pi / 4)
    x, z = np.cos(angles), np.sin(angles)
    kept = list(dict.fromkeys(planes))
    for plane in list(kept):
        others = [o for o in kept if o != plane]
        if others and np.all(plane[0] * x + plane[1] * z >= Cut(tuple(others))(x, z) - ROUNDING):
            kept = others
    return kept


def rings(radius: float, cut: Cut, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The paper's vertex pairs: (n, 3) clean-end ring at y = −0.5 and (n, 3) cut-end ring, arm frame."""
    table = circle_table(n) * radius
    x, z = table[:, 0], table[:, 1]
    y_cut = cut(x, z)
    if np.any(y_cut <= CLEAN_END_Y):
        raise GeometryError("the cut reaches past the clean end of the arm")
    clean = np.stack([x, np.full(n, CLEAN_END_Y), z], axis=1)
    cut_end = np.stack([x, y_cut, z], axis=1)
    return clean, cut_end


def strip_triangles(n: int, first: int, second: int) -> np.ndarray:
    """Triangles joining two closed rings of ``n`` vertices at offsets ``first`` and ``second``.

    Each normal is along (second − first) × (next − this): for a wall ring
    pair ordered as θ grows, clean end first, that is away from the axis.
    """
    i = np.arange(n)
    j = (i + 1) % n
    a, b, a1, b1 = first + i, second + i, first + j, second + j
    return np.concatenate([np.stack([a, b, b1], axis=1), np.stack([a, b1, a1], axis=1)])


def wall(radius: float, cut: Cut, n: int) -> Mesh:
    """The sliced cylinder's wall, normals pointing away from the axis (arm frame)."""
    clean, cut_end = rings(radius, cut, n)
    return Mesh(np.concatenate([clean, cut_end]), strip_triangles(n, 0, n))


def annulus(inner_radius: float, outer_radius: float, n: int) -> Mesh:
    """The flat ring of wall at the clean end, normal −Y (out of the mouth)."""
    inner, _ = rings(inner_radius, CUT_FLAT, n)
    outer, _ = rings(outer_radius, CUT_FLAT, n)
    return Mesh(np.concatenate([inner, outer]), strip_triangles(n, 0, n))


def fan(ring: np.ndarray, centre) -> Mesh:
    """Triangles from ``centre`` over a closed ring; the normal follows the ring order by the right-hand rule.

    A clean-end or cut-end ring ordered as θ grows gives normals towards −Y.
    """
    n = len(ring)
    i = np.arange(n)
    tris = np.stack([np.full(n, n), i, (i + 1) % n], axis=1)
    return Mesh(np.concatenate([ring, np.asarray(centre, dtype=np.float64)[None]]), tris)
