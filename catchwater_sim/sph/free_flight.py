"""Drops in free flight: advanced on their own, outside the grid and the pair passes, exactly as the SPH would.

Most of a game's particles are rain falling through empty air. In the full substep such a drop pays for
the grid sort, the 27-cell searches of the density and force passes and a collision query, and every one
of them finds nothing: its density is its own share alone, every pair and wall force is zero, and its step
crosses no surface. What moves it is gravity and air drag, the same few lines of :func:`symplectic_euler`
with zero pair accelerations. So at the start of a frame each particle that will meet nothing during the
frame is taken out of the arrays and advanced by :func:`advance` (those same lines), and it comes back at
the frame's end. The result is the SPH's own, not an approximation of it:

- **Walls, sinks, the ground and the world box** are fixed for the frame, so they are checked ahead along
  the drop's own path (:func:`plan`, the path integrated with the same arithmetic): at the start of every
  substep its cell must have no boundary particle within h (the density pass would skip the wall search
  there too), and every substep's segment must lie in surface bins that hold no triangle, stay above the
  ground and inside the box — the collision query then finds no crossing — or cross the ground where a
  zone delivers it: the drop then lands from free flight (:func:`plan`, :func:`land`).
- **Other free drops**: each drop's path stays within ``deviation`` of a fall at the rain's speed from
  where it started; two drops whose starts are more than h plus both deviations apart are never within h
  of each other at a substep's start (:func:`crowded`).
- **Everything else** moves with the SPH, so it is checked as it moves: at each substep, after the grid is
  built, a free drop with any bound particle (or a newly emitted one) within h of it (:func:`touching`)
  rejoins the SPH at once, with the state the SPH would have given it so far.

A drop that rejoins is merged into its cell after the particles already there (:func:`grid.insert_sorted`),
not where a sort of the full solver would have left it, which changes the order in which some pair sums
are added: the physics is the same to rounding, and a run is still
reproducible bit for bit at any thread count. The kernels here are serial: they cost a few tens of
nanoseconds a drop, the simulation runs on one thread by default, and a parallel kernel takes seconds
longer to compile.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .collide import ground_zone
from .grid import cell_coordinate, cell_key
from .integrate import velocity_step

#: A drop whose path leaves a fall at the rain's speed by more than this many kernel radii stays in the SPH
#: (a splash droplet flying free): the pair test among free drops then needs only the 27 cells around each.
DEVIATION_CAP = 0.25
#: Relative slack on the pair distances (1), far above their rounding: a pair closer than h by any rounding
#: counts as near, which only keeps a drop in the SPH.
DISTANCE_SLACK = 1.0e-9


@njit(cache=True)
def blocked_cells(near, surfaces, cells_per_bin, grid_dims, blocked):
    """blocked[c] = 1 for each cell c of the fluid grid (edge h) where a free drop could meet a wall: a boundary
    particle within h of it (``near``), or a surface bin holding a triangle overlapping it or a neighbour (the
    bins are cubes of ``cells_per_bin`` cells on the same corner; the neighbour's margin covers the rounding
    of either index)."""
    nx, ny, nz = grid_dims[0], grid_dims[1], grid_dims[2]
    blocked[:] = near[:]
    bx_n, by_n, bz_n = surfaces.bin_dims[0], surfaces.bin_dims[1], surfaces.bin_dims[2]
    for b in range(bx_n * by_n * bz_n):
        if surfaces.bin_start[b + 1] == surfaces.bin_start[b]:
            continue
        bx, by, bz = b % bx_n, (b // bx_n) % by_n, b // (bx_n * by_n)
        k = cells_per_bin
        for iz in range(k * bz - 1, k * bz + k + 1):
            if iz < 0 or iz >= nz:
                continue
            for iy in range(k * by - 1, k * by + k + 1):
                if iy < 0 or iy >= ny:
                    continue
                for ix in range(k * bx - 1, k * bx + k + 1):
                    if 0 <= ix < nx:
                        blocked[ix + nx * (iy + ny * iz)] = 1


@njit(cache=True)
def _fly(ux, uy, uz, dt, gravity, drag_coefficient, drag_weight, max_speed):
    """One substep's velocity of a drop with no pair force (the integrator's own step): (ux, uy, uz, |a|)."""
    return velocity_step(0.0, 0.0, 0.0, ux, uy, uz, dt, gravity, drag_coefficient, drag_weight, max_speed)


@njit(cache=True)
def plan(
    positions,
    velocities,
    n,
    substeps,
    dt,
    gravity,
    drag_coefficient,
    drag_weight,
    max_speed,
    fall_speed,
    grid_origin,
    inverse_h,
    grid_dims,
    blocked,
    neighbours,
    bounds_lo,
    bounds_hi,
    deviation_cap,
    ground,
    free,
    deviation,
    landing,
    landing_zone,
):
    """free[i] = 1 where particle i, flying free for ``substeps`` substeps of ``dt``, meets no wall, sink,
    ground or box edge (see the module docstring); deviation[i] (m): how far its path leaves a fall at
    ``fall_speed`` (m/s, straight down) from its start, at most ``deviation_cap`` for a free one.

    The path's box is checked as a whole: every fluid-grid cell it overlaps must be free of ``blocked``
    (:func:`blocked_cells`), every substep's end above the ground and inside the world box (a segment
    between two such ends is too). A particle with ``neighbours`` (the last substep's neighbour count, ≥ n
    entries) is left out at once. positions, velocities (3, ≥n).

    A drop whose step crosses the ground where a zone delivers it (``ground``, a :class:`collide.GroundZones`)
    lands in free flight: the collisions would find that crossing, at the same point, and nothing nearer
    (the path's box holds no wall), so landing[i] is that substep (1-based; 0: it does not land this frame)
    and landing_zone[i] the zone's dense index; its path ends there. Solid ground has boundary particles, so
    a drop near it is blocked and stays in the SPH, which bounces it."""
    nx, ny = grid_dims[0], grid_dims[1]
    for i in range(n):
        x, y, z = positions[0, i], positions[1, i], positions[2, i]
        free[i] = 0
        deviation[i] = 0.0
        landing[i] = 0
        if neighbours[i] > 0 or blocked[cell_key(x, y, z, grid_origin, inverse_h, grid_dims)]:
            continue  # in the water or at a wall now: it stays (the cheap answer for most of a pool)
        ux, uy, uz = velocities[0, i], velocities[1, i], velocities[2, i]
        x0, y0, z0 = x, y, z
        lo_x, lo_y, lo_z, hi_x, hi_y, hi_z = x, y, z, x, y, z
        worst = 0.0
        lands = False
        steady = False
        for k in range(1, substeps + 1):
            if not steady:
                # Most rain is at its terminal speed to the bit, where a step leaves the velocity as it is.
                vx, vy, vz, _ = _fly(ux, uy, uz, dt, gravity, drag_coefficient, drag_weight, max_speed)
                steady = vx == ux and vy == uy and vz == uz
                ux, uy, uz = vx, vy, vz
            px, py, pz = x, y, z
            x, y, z = x + ux * dt, y + uy * dt, z + uz * dt
            lo_x, lo_y, lo_z = min(lo_x, x), min(lo_y, y), min(lo_z, z)
            hi_x, hi_y, hi_z = max(hi_x, x), max(hi_y, y), max(hi_z, z)
            ez = z - (z0 - fall_speed * (k * dt))
            worst = max(worst, (x - x0) * (x - x0) + (y - y0) * (y - y0) + ez * ez)
            if z < 0.0:
                # The ground crossing as collide.nearest_crossing and collide.collide compute it.
                alpha = min(max(pz / (pz - z), 0.0), 1.0)
                zone = ground_zone(px + alpha * (x - px), py + alpha * (y - py), ground)
                if zone >= 0:
                    lands = True
                    landing[i] = k
                    landing_zone[i] = zone
                break
        deviation[i] = math.sqrt(worst)
        ok = deviation[i] <= deviation_cap and (lands or lo_z >= 0.0)
        ok = ok and bounds_lo[0] <= lo_x and bounds_lo[1] <= lo_y and (lands or bounds_lo[2] <= lo_z)
        ok = ok and hi_x <= bounds_hi[0] and hi_y <= bounds_hi[1] and hi_z <= bounds_hi[2]
        if ok:
            first = cell_key(lo_x, lo_y, lo_z, grid_origin, inverse_h, grid_dims)
            last = cell_key(hi_x, hi_y, hi_z, grid_origin, inverse_h, grid_dims)
            ax, ay, az = first % nx, (first // nx) % ny, first // (nx * ny)
            bx, by, bz = last % nx, (last // nx) % ny, last // (nx * ny)
            for cz in range(az, bz + 1):
                for cy in range(ay, by + 1):
                    for cx in range(ax, bx + 1):
                        if blocked[cx + nx * (cy + ny * cz)]:
                            ok = False
        free[i] = 1 if ok else 0


@njit(cache=True)
def crowded(positions, n, free, deviation, h, cell_size, origin, dims, keys, cell_start, order):
    """Clear free[i] where another free particle k starts closer than h + deviation[i] + deviation[k]
    (both then stay in the SPH). ``cell_size`` ≥ h + 2 × the largest deviation, so the 27 cells around
    each particle hold every such k. keys, order (≥n,) int64 and cell_start (n_cells + 1,) int64 are work
    arrays. Serial: a few hundred nanoseconds a free particle, and the result is order-free anyway."""
    n_cells = dims[0] * dims[1] * dims[2]
    inverse = 1.0 / cell_size
    count = 0
    for i in range(n):
        if free[i]:
            keys[count] = cell_key(positions[0, i], positions[1, i], positions[2, i], origin, inverse, dims)
            order[count] = i
            count += 1
    cell_start[:] = 0
    for j in range(count):
        cell_start[keys[j] + 1] += 1
    for c in range(n_cells):
        cell_start[c + 1] += cell_start[c]
    sorted_index = np.empty(count, dtype=np.int64)
    fill = cell_start[:-1].copy()
    for j in range(count):
        sorted_index[fill[keys[j]]] = order[j]
        fill[keys[j]] += 1
    near = np.zeros(count, dtype=np.uint8)
    nx, ny, nz = dims[0], dims[1], dims[2]
    for j in range(count):
        i = order[j]
        c = keys[j]
        cx, cy, cz = c % nx, (c // nx) % ny, c // (nx * ny)
        xi, yi, zi = positions[0, i], positions[1, i], positions[2, i]
        for oz in range(max(cz - 1, 0), min(cz + 2, nz)):
            for oy in range(max(cy - 1, 0), min(cy + 2, ny)):
                for ox in range(max(cx - 1, 0), min(cx + 2, nx)):
                    cell = ox + nx * (oy + ny * oz)
                    for s in range(cell_start[cell], cell_start[cell + 1]):
                        k = sorted_index[s]
                        if k == i:
                            continue
                        reach = (h + deviation[i] + deviation[k]) * (1.0 + DISTANCE_SLACK)
                        dx, dy, dz = positions[0, k] - xi, positions[1, k] - yi, positions[2, k] - zi
                        if dx * dx + dy * dy + dz * dz < reach * reach:
                            near[j] = 1
    for j in range(count):
        if near[j]:
            free[order[j]] = 0


@njit(cache=True)
def touching(free_positions, n_free, positions, grid, reach, touched):
    """touched[f] = 1 where a particle of the substeps lies within ``reach`` (m, at most the grid's cell edge) of
    free drop f, else 0; returns how many are touched. positions (3, ≥n) are sorted into ``grid``
    (:class:`grid.Grid`) as the density pass reads them, so every pair it could find is among the 27 cells
    searched here. Serial, and a drop's search ends at its first hit: most drops see empty rows only."""
    x, y, z = positions[0], positions[1], positions[2]
    cell_start, origin, inverse, dims = grid.cell_start, grid.origin, grid.inverse_cell_size, grid.dims
    nx, ny, nz = dims[0], dims[1], dims[2]
    reach2 = reach * reach
    count = 0
    for f in range(n_free):
        fx, fy, fz = free_positions[0, f], free_positions[1, f], free_positions[2, f]
        ix = cell_coordinate(fx, origin[0], inverse, nx)
        iy = cell_coordinate(fy, origin[1], inverse, ny)
        iz = cell_coordinate(fz, origin[2], inverse, nz)
        x_lo, x_hi = max(ix - 1, 0), min(ix + 1, nx - 1)
        hit = 0
        for cz in range(max(iz - 1, 0), min(iz + 2, nz)):
            for cy in range(max(iy - 1, 0), min(iy + 2, ny)):
                row = nx * (cy + ny * cz)
                for j in range(cell_start[row + x_lo], cell_start[row + x_hi + 1]):
                    dx, dy, dz = x[j] - fx, y[j] - fy, z[j] - fz
                    if dx * dx + dy * dy + dz * dz < reach2:
                        hit = 1
                        break
                if hit:
                    break
            if hit:
                break
        touched[f] = hit
        count += hit
    return count


@njit(cache=True)
def _move(f, to, free_positions, free_velocities, free_ids, free_landing):
    """Move free drop f of the store to slot ``to`` (≤ f), closing up the store."""
    if to != f:
        for d in range(3):
            free_positions[d, to] = free_positions[d, f]
            free_velocities[d, to] = free_velocities[d, f]
        free_ids[to] = free_ids[f]
        free_landing[0, to] = free_landing[0, f]
        free_landing[1, to] = free_landing[1, f]


@njit(cache=True)
def rejoin(
    touched,
    n_free,
    free_positions,
    free_velocities,
    free_ids,
    free_landing,
    n,
    positions,
    velocities,
    ids,
    density,
    lone,
):
    """Move the touched free particles to the end of the substeps' arrays (from index n, density ``lone``), in
    order, and close up the free store (its landing plan (2, ≥n_free) int32 too); returns (new n, new n_free).
    Serial: one pass over the store."""
    kept = 0
    for f in range(n_free):
        if touched[f]:
            for d in range(3):
                positions[d, n] = free_positions[d, f]
                velocities[d, n] = free_velocities[d, f]
            ids[n] = free_ids[f]
            density[n] = lone
            n += 1
        else:
            _move(f, kept, free_positions, free_velocities, free_ids, free_landing)
            kept += 1
    return n, kept


@njit(cache=True)
def land(substep, n_free, free_positions, free_velocities, free_ids, free_landing, delivered):
    """Take the free drops that land in ``substep`` (their plan, :func:`plan`) out of the store, adding one to
    ``delivered`` (zones,) int64 at each one's zone, and close up the store; returns the new n_free."""
    kept = 0
    for f in range(n_free):
        if free_landing[0, f] == substep:
            delivered[free_landing[1, f]] += 1
            continue
        _move(f, kept, free_positions, free_velocities, free_ids, free_landing)
        kept += 1
    return kept


@njit(cache=True)
def advance(positions, velocities, n, dt, gravity, drag_coefficient, drag_weight, max_speed, acceleration):
    """One substep of free flight for particles [0, n): velocities, then positions, in place; |a| (m/s²)
    into ``acceleration`` for the time-step limit."""
    for i in range(n):
        ux, uy, uz, a = _fly(
            velocities[0, i], velocities[1, i], velocities[2, i], dt, gravity, drag_coefficient, drag_weight, max_speed
        )
        velocities[0, i], velocities[1, i], velocities[2, i] = ux, uy, uz
        positions[0, i] = positions[0, i] + ux * dt
        positions[1, i] = positions[1, i] + uy * dt
        positions[2, i] = positions[2, i] + uz * dt
        acceleration[i] = a
