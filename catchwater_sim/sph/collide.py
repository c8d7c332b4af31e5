"""Continuous collisions of particle steps with triangles, sinks, the ground and the world bounds.

Each particle's step is the segment from its old to its new position. The
nearest surface the segment crosses is found (solid triangles: only from
their water side; sink triangles: either way; the ground plane z = 0: from
above). A solid hit reflects the velocity about the normal, keeping
``restitution`` of the normal and ``1 − friction`` of the tangential
speed. A hit faster than ``splash_speed`` along the normal is a drop impact,
not contact: a raindrop striking a wet wall spreads into a thin lamella and
merges with the film on it, losing most of its kinetic energy (Rein 1993;
Josserand & Thoroddsen 2016), tangential as well as normal, where a
5 cm particle free to slip would keep its tangential speed and be thrown off
a curved pipe top like a billiard ball. It gets Coulomb friction on the
impulse beyond the threshold: the tangential speed falls by
``impact_friction`` · (1 + restitution) · (v_n − splash_speed), not below
zero. Water resting or flowing on a wall presses on it at g·dt ≈ 0.04 m/s a
step, far below the threshold, and keeps sliding freely. The particle then travels the rest of the step from the hit point
along the new velocity, plus ``offset`` along the normal, and that new
segment is tested again, up to ``max_bounces`` times. A sink or delivering
ground zone absorbs the particle where it crosses. Because every step is a
tested segment, a particle cannot pass a wall at any speed.

A step crosses a solid triangle when it starts on its water side, d = (p − a)·n
≥ −PLANE_TOLERANCE, and ends behind it, d < 0. The tolerance absorbs the
rounding of a hit point computed on the plane, so a particle that was stopped
on a wall still counts as on its water side at the next step; no step may end
behind a wall, not even by a rounding error.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .triangle_bins import SOLID

#: Distance (m) behind a plane that still counts as on it: ~10⁵ times the rounding of coordinates
#: of a few metres, ~10⁵ times below any collision offset.
PLANE_TOLERANCE = 1.0e-10
#: Barycentric slack (1), so that a segment through the shared edge of two triangles hits at least one.
BARYCENTRIC_TOLERANCE = 1.0e-9
#: ``status`` of a particle still in flight.
ALIVE = 0
#: No crossing found.
_NO_HIT = 2.0
_GROUND = -1


class GroundZones(NamedTuple):
    """The ground z = 0 by zone: cell (i, j) of ``cells`` covers [origin + (i, j) / inverse_cell_size, + 1 /
    inverse_cell_size) in x and y (m) and holds a dense zone index in [0, count), or −1 where the ground
    is solid (as is all ground off the grid)."""

    cells: np.ndarray  # (gx, gy) int32
    origin: np.ndarray  # (2,) m
    inverse_cell_size: float  # 1/m
    count: int


@njit(cache=True)
def segment_triangle_crossing(row, is_sink, px, py, pz, qx, qy, qz):
    """Fraction α ∈ [0, 1] of the segment p → q (m) at which it crosses a packed triangle, else 2.0.

    row: (TRIANGLE_WIDTH,) packed triangle; a solid one is crossed only from its water side
    (d(p) ≥ −tol, d(q) < 0); a sink either way.
    """
    nx, ny, nz = row[9], row[10], row[11]
    d0 = (px - row[0]) * nx + (py - row[1]) * ny + (pz - row[2]) * nz
    d1 = (qx - row[0]) * nx + (qy - row[1]) * ny + (qz - row[2]) * nz
    if is_sink:
        if (d0 >= 0.0) == (d1 >= 0.0):
            return _NO_HIT
    elif not (d0 >= -PLANE_TOLERANCE and d1 < 0.0):
        return _NO_HIT
    alpha = d0 / (d0 - d1)
    alpha = min(max(alpha, 0.0), 1.0)
    wx = px + alpha * (qx - px) - row[0]
    wy = py + alpha * (qy - py) - row[1]
    wz = pz + alpha * (qz - pz) - row[2]
    d20 = wx * row[3] + wy * row[4] + wz * row[5]
    d21 = wx * row[6] + wy * row[7] + wz * row[8]
    u = (row[14] * d20 - row[13] * d21) * row[15]
    v = (row[12] * d21 - row[13] * d20) * row[15]
    if u < -BARYCENTRIC_TOLERANCE or v < -BARYCENTRIC_TOLERANCE or u + v > 1.0 + BARYCENTRIC_TOLERANCE:
        return _NO_HIT
    return alpha


@njit(cache=True)
def ground_zone(x, y, ground):
    """Dense zone index of the ground under (x, y) (m), or −1 where the ground is solid (or off the grid)."""
    cells = ground.cells
    if cells.shape[0] == 0 or cells.shape[1] == 0:
        return -1
    ix = math.floor((x - ground.origin[0]) * ground.inverse_cell_size)
    iy = math.floor((y - ground.origin[1]) * ground.inverse_cell_size)
    if ix < 0 or iy < 0 or ix >= cells.shape[0] or iy >= cells.shape[1]:
        return -1
    return cells[ix, iy]


@njit(cache=True)
def nearest_crossing(px, py, pz, qx, qy, qz, surfaces):
    """(α, t) of the first crossing along p → q: t = −1 the ground (from above), t ≥ 0 a triangle of
    ``surfaces`` (:class:`triangle_bins.SurfaceSet`), t = −2 and α = 2.0 none. Ties go to the lowest t, so the
    answer does not depend on bin order."""
    triangles, kinds, bin_start, bin_items = surfaces.triangles, surfaces.kinds, surfaces.bin_start, surfaces.bin_items
    bin_origin, inverse_bin_size, bin_dims = surfaces.bin_origin, surfaces.inverse_bin_size, surfaces.bin_dims
    best_alpha = _NO_HIT
    best = -2
    if pz >= -PLANE_TOLERANCE and qz < 0.0:
        best_alpha = min(max(pz / (pz - qz), 0.0), 1.0)
        best = _GROUND
    if triangles.shape[0] == 0:
        return best_alpha, best
    nbx, nby, nbz = bin_dims[0], bin_dims[1], bin_dims[2]
    lo = (
        min(max(int(math.floor((min(px, qx) - bin_origin[0]) * inverse_bin_size)), 0), nbx - 1),
        min(max(int(math.floor((min(py, qy) - bin_origin[1]) * inverse_bin_size)), 0), nby - 1),
        min(max(int(math.floor((min(pz, qz) - bin_origin[2]) * inverse_bin_size)), 0), nbz - 1),
    )
    hi = (
        min(max(int(math.floor((max(px, qx) - bin_origin[0]) * inverse_bin_size)), 0), nbx - 1),
        min(max(int(math.floor((max(py, qy) - bin_origin[1]) * inverse_bin_size)), 0), nby - 1),
        min(max(int(math.floor((max(pz, qz) - bin_origin[2]) * inverse_bin_size)), 0), nbz - 1),
    )
    for bz in range(lo[2], hi[2] + 1):
        for by in range(lo[1], hi[1] + 1):
            for bx in range(lo[0], hi[0] + 1):
                b = bx + nbx * (by + nby * bz)
                for k in range(bin_start[b], bin_start[b + 1]):
                    t = bin_items[k]
                    alpha = segment_triangle_crossing(triangles[t], kinds[t] != SOLID, px, py, pz, qx, qy, qz)
                    if alpha < best_alpha or (alpha == best_alpha and alpha <= 1.0 and t < best):
                        best_alpha = alpha
                        best = t
    return best_alpha, best


@njit(cache=True, parallel=True)
def collide(
    start,
    end,
    velocities,
    n,
    dt,
    surfaces,
    n_sinks,
    ground,
    bounds_lo,
    bounds_hi,
    restitution,
    friction,
    splash_speed,
    impact_friction,
    offset,
    max_bounces,
    status,
):
    """Resolve each particle's step start → end against every surface; end and velocities are updated in place.

    start: (3, ≥n) positions before the step (m); end: after it, unconstrained (m), replaced by the
    resolved positions; velocities (3, ≥n) m/s, replaced by the bounced ones; dt (s). surfaces: a
    :class:`triangle_bins.SurfaceSet` of n_sinks sinks; ground: :class:`GroundZones`. bounds_lo/hi (3,) m: the
    world box. status (≥n,) int32 output: 0 alive, 1 + s absorbed by sink s, 1 + n_sinks + z delivered
    to zone z, 1 + n_sinks + ground.count out of the world bounds.
    """
    x0, y0, z0 = start[0], start[1], start[2]
    x1, y1, z1 = end[0], end[1], end[2]
    vx, vy, vz = velocities[0], velocities[1], velocities[2]
    triangles, kinds = surfaces.triangles, surfaces.kinds
    out_of_bounds = 1 + n_sinks + ground.count
    for i in prange(n):
        px, py, pz = x0[i], y0[i], z0[i]
        qx, qy, qz = x1[i], y1[i], z1[i]
        ux, uy, uz = vx[i], vy[i], vz[i]
        time_left = dt
        result = ALIVE
        for bounce in range(max_bounces + 1):
            alpha, hit = nearest_crossing(px, py, pz, qx, qy, qz, surfaces)
            if hit == -2:
                break
            hx = px + alpha * (qx - px)
            hy = py + alpha * (qy - py)
            hz = pz + alpha * (qz - pz)
            if hit >= 0 and kinds[hit] != SOLID:
                result = 1 + kinds[hit]
                qx, qy, qz = hx, hy, hz
                break
            if hit == _GROUND:
                zone = ground_zone(hx, hy, ground)
                if zone >= 0:
                    result = 1 + n_sinks + zone
                    qx, qy, qz = hx, hy, 0.0
                    break
                nx, ny, nz = 0.0, 0.0, 1.0
                hz = 0.0
            else:
                nx, ny, nz = triangles[hit, 9], triangles[hit, 10], triangles[hit, 11]
            normal_speed = ux * nx + uy * ny + uz * nz
            if normal_speed < 0.0:
                tx = ux - normal_speed * nx
                ty = uy - normal_speed * ny
                tz = uz - normal_speed * nz
                keep = 1.0 - friction
                excess = -normal_speed - splash_speed
                if excess > 0.0:
                    # An impact: Coulomb friction on the normal impulse beyond the splash threshold.
                    slide = math.sqrt(tx * tx + ty * ty + tz * tz)
                    taken = impact_friction * (1.0 + restitution) * excess
                    keep *= 0.0 if taken >= slide else 1.0 - taken / slide
                ux = keep * tx - restitution * normal_speed * nx
                uy = keep * ty - restitution * normal_speed * ny
                uz = keep * tz - restitution * normal_speed * nz
            if bounce == max_bounces:
                # Out of bounces: stop just off the surface, moving away from it.
                qx, qy, qz = hx + offset * nx, hy + offset * ny, hz + offset * nz
                break
            time_left *= 1.0 - alpha
            px, py, pz = hx, hy, hz
            qx = hx + ux * time_left + offset * nx
            qy = hy + uy * time_left + offset * ny
            qz = hz + uz * time_left + offset * nz
        if result == ALIVE and (
            qx < bounds_lo[0] or qy < bounds_lo[1] or qz < bounds_lo[2]
            or qx > bounds_hi[0] or qy > bounds_hi[1] or qz > bounds_hi[2]
        ):  # fmt: skip
            result = out_of_bounds
        x1[i], y1[i], z1[i] = qx, qy, qz
        vx[i], vy[i], vz[i] = ux, uy, uz
        status[i] = result
