"""Triangle surfaces for collisions and sinks, packed and binned in a uniform grid.

Each triangle is packed into one row of :data:`TRIANGLE_WIDTH` floats holding
what the segment test needs (corner, edges, unit normal, the barycentric
Gram terms), so the collision kernel reads one cache-friendly row per
candidate. Triangles are binned by their bounding box into cubic bins over
the world bounds (CSR: ``bin_start``, ``bin_items``); a particle tests only
the triangles of the bins its step's segment touches, so the cost does not
grow with parts far away.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

#: Floats per packed triangle: a (3), e1 = b − a (3), e2 = c − a (3), unit normal (3),
#: e1·e1, e1·e2, e2·e2, 1 / (e1·e1 e2·e2 − (e1·e2)²).
TRIANGLE_WIDTH = 16
#: ``kinds`` value of a solid (bouncing) triangle; sinks hold their dense sink index ≥ 0.
SOLID = -1
#: A triangle whose area is below this fraction of |e1||e2| is a sliver that covers nothing; it is skipped.
DEGENERATE_SINE = 1.0e-12
#: A supplied normal must make at least this cosine with the triangle's plane normal, so that it says
#: which side is which instead of lying in the plane.
MIN_NORMAL_COSINE = 0.1
#: Bounding boxes are grown by this much (m) when binned, so a crossing on a bin face is never missed.
BIN_PADDING = 1.0e-6


class SurfaceSet(NamedTuple):
    """Packed, binned triangles; ``kinds[t]`` is :data:`SOLID` or the sink index of triangle t (a NamedTuple,
    so the collision kernel takes it as one argument)."""

    triangles: np.ndarray  # (M, TRIANGLE_WIDTH) float64
    kinds: np.ndarray  # (M,) int32
    bin_origin: np.ndarray  # (3,) m
    inverse_bin_size: float  # 1/m
    bin_dims: np.ndarray  # (3,) int64
    bin_start: np.ndarray  # (n_bins + 1,) int64
    bin_items: np.ndarray  # (total,) int32 triangle indices


def as_triangles(triangles, name: str) -> np.ndarray:
    """Validate and convert a triangle array to (M, 3, 3) float64, raising ValueError naming ``name``."""
    array = np.asarray(triangles, dtype=np.float64)
    if array.size == 0:
        return np.zeros((0, 3, 3))
    if array.ndim != 3 or array.shape[1:] != (3, 3):
        raise ValueError(f"{name} must have shape (M, 3, 3) (M triangles of 3 corners), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    return array


def pack_triangles(triangles: np.ndarray, normals: np.ndarray | None, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Pack (M, 3, 3) triangles into (M', TRIANGLE_WIDTH) rows; returns the rows and the kept indices.

    The plane normal comes from the corners; ``normals`` (M, 3), when given, only picks which way it
    points (the side water may be on). Without them the winding decides (right-hand rule).
    """
    a = triangles[:, 0]
    e1 = triangles[:, 1] - a
    e2 = triangles[:, 2] - a
    cross = np.cross(e1, e2)
    twice_area = np.linalg.norm(cross, axis=1)
    scale = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    keep = twice_area > DEGENERATE_SINE * scale
    unit = np.zeros_like(cross)
    unit[keep] = cross[keep] / twice_area[keep, None]
    if normals is not None:
        given = np.asarray(normals, dtype=np.float64)
        if given.shape != (len(triangles), 3):
            raise ValueError(f"{name} normals must have shape ({len(triangles)}, 3), got {given.shape}")
        if not np.all(np.isfinite(given)):
            raise ValueError(f"{name} normals must be finite")
        length = np.linalg.norm(given, axis=1)
        if np.any(length == 0.0):
            raise ValueError(f"{name} normals must be non-zero (triangle {int(np.argmin(length))})")
        cosine = np.einsum("ij,ij->i", unit, given) / length
        bad = keep & (np.abs(cosine) < MIN_NORMAL_COSINE)
        if np.any(bad):
            raise ValueError(
                f"{name} normals must point off the triangle's plane (|cos| >= {MIN_NORMAL_COSINE}); "
                f"triangle {int(np.argmax(bad))} has |cos| = {abs(cosine[np.argmax(bad)]):.3g}"
            )
        unit = unit * np.where(cosine < 0.0, -1.0, 1.0)[:, None]
    rows = np.zeros((len(triangles), TRIANGLE_WIDTH))
    rows[:, 0:3] = a
    rows[:, 3:6] = e1
    rows[:, 6:9] = e2
    rows[:, 9:12] = unit
    d00 = np.einsum("ij,ij->i", e1, e1)
    d01 = np.einsum("ij,ij->i", e1, e2)
    d11 = np.einsum("ij,ij->i", e2, e2)
    rows[:, 12] = d00
    rows[:, 13] = d01
    rows[:, 14] = d11
    determinant = d00 * d11 - d01 * d01
    rows[keep, 15] = 1.0 / determinant[keep]
    kept = np.flatnonzero(keep)
    return rows[kept], kept


@njit(cache=True)
def _fill_bins(lo_bins, hi_bins, dims, bin_start, bin_items):
    """CSR fill: bin_items lists, per bin, the triangles whose bin range [lo_bins, hi_bins] covers it."""
    nx, ny = dims[0], dims[1]
    m = lo_bins.shape[0]
    bin_start[:] = 0
    for t in range(m):
        for bz in range(lo_bins[t, 2], hi_bins[t, 2] + 1):
            for by in range(lo_bins[t, 1], hi_bins[t, 1] + 1):
                for bx in range(lo_bins[t, 0], hi_bins[t, 0] + 1):
                    bin_start[bx + nx * (by + ny * bz) + 1] += 1
    n_bins = bin_start.shape[0] - 1
    for b in range(n_bins):
        bin_start[b + 1] += bin_start[b]
    cursor = bin_start[:n_bins].copy()
    for t in range(m):
        for bz in range(lo_bins[t, 2], hi_bins[t, 2] + 1):
            for by in range(lo_bins[t, 1], hi_bins[t, 1] + 1):
                for bx in range(lo_bins[t, 0], hi_bins[t, 0] + 1):
                    b = bx + nx * (by + ny * bz)
                    bin_items[cursor[b]] = t
                    cursor[b] += 1


def build_surface_set(rows: np.ndarray, kinds: np.ndarray, lo: np.ndarray, hi: np.ndarray, bin_size: float):
    """Bin packed triangles over the box [lo, hi] (m) in cubic bins of ``bin_size`` (m)."""
    dims = np.maximum(np.ceil((hi - lo) / bin_size).astype(np.int64), 1)
    inverse = 1.0 / bin_size
    a = rows[:, 0:3]
    corners = np.stack([a, a + rows[:, 3:6], a + rows[:, 6:9]], axis=1)
    box_lo = corners.min(axis=1) - BIN_PADDING
    box_hi = corners.max(axis=1) + BIN_PADDING
    lo_bins = np.clip(np.floor((box_lo - lo) * inverse).astype(np.int64), 0, dims - 1)
    hi_bins = np.clip(np.floor((box_hi - lo) * inverse).astype(np.int64), 0, dims - 1)
    per_triangle = np.prod(hi_bins - lo_bins + 1, axis=1) if len(rows) else np.zeros(0, np.int64)
    bin_start = np.zeros(int(np.prod(dims)) + 1, dtype=np.int64)
    bin_items = np.zeros(int(per_triangle.sum()), dtype=np.int32)
    _fill_bins(lo_bins, hi_bins, dims, bin_start, bin_items)
    return SurfaceSet(
        triangles=np.ascontiguousarray(rows),
        kinds=np.ascontiguousarray(kinds, dtype=np.int32),
        bin_origin=np.asarray(lo, dtype=np.float64).copy(),
        inverse_bin_size=inverse,
        bin_dims=dims,
        bin_start=bin_start,
        bin_items=bin_items,
    )
