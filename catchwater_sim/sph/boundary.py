"""Boundary particles: solid surfaces as a layer of static particles that carry density and pressure.

Collisions alone keep water on the right side of a wall, but a particle beside it would find half its
kernel empty and read too low a density. After Akinci et al. 2012, each solid triangle (and the solid
ground) is sampled about one spacing apart, :data:`BOUNDARY_DEPTH` behind the surface; boundary particle
b stands for the volume V_b = 1 / Σ_k W_poly6(x_b − x_k) of its neighbours on the wall (so an unevenly
sampled wall still acts as one layer), scaled by γ (:func:`flat_wall_volume_scale`), and fluid i gets

    ρ_i += Σ_b m_b W_poly6(x_i − x_b),  m_b = γ ρ0 V_b            (density)
    a_i −= Σ_b m_b P_i ∇W_spiky(x_i − x_b)                        (pressure: P_i alone, see docs/sph.md)

b acts on i only where i is on the water side of the surface b stands for, (x_i − x_b)·n_b ≥ depth (the
collisions' side: within their plane tolerance), so the two faces of a thin pipe wall do not both act
on the water beside either. A test against b's own position would not do: a part's wall (0.02 m) is
thinner than the layer's depth (0.025 m), so each face's layer lies beyond the other face, and water
touching the outside of a pipe read both layers, 1.26 ρ0 for a lone drop where a flat wall gives it
0.7 ρ0; the pressure of that excess flung every raindrop that landed on a pipe off at 1–2 m/s.

A surface change re-sorts the set and recomputes V_b and the near cells only around the cells that
changed, with the same result as a rebuild.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .grid import Grid, assign_cells, cell_coordinate, counting_sort, gather_float
from .kernels import poly6

#: Depth of the boundary layer behind the surface, in spacings (1). On the surface itself the wall's
#: push would fade to nothing as a particle reached it (the layer's gradient lies in its plane) and
#: pressed water would pile onto the wall; half a spacing behind, the push grows all the way to the
#: surface, where the collisions take over.
BOUNDARY_DEPTH = 0.5


class BoundarySet(NamedTuple):
    """Boundary particles sorted by grid cell: positions and normals (3, B), masses ρ0 V_b (B,) kg (a
    NamedTuple, so the pair kernels take it as one argument)."""

    positions: np.ndarray
    normals: np.ndarray
    masses: np.ndarray
    #: (B,) m³: V_b before the flat-wall scale γ, kept so that the next surface change can reuse it.
    volumes: np.ndarray
    cell_start: np.ndarray  # (n_cells + 1,) int32, same grid as the fluid's
    #: (n_cells,) uint8: 1 where a boundary particle is closer than h to the cell (:func:`mark_near_cells`),
    #: so the density pass can skip the wall search for the many particles nowhere near a wall.
    near: np.ndarray
    #: (origin, dims, h) of the grid it is sorted in: a later set reuses it only on the same grid.
    grid_key: tuple
    #: How far (m) each particle lies behind the surface it stands for, along its normal: the water side
    #: of that surface is (x − x_b)·n_b ≥ depth.
    depth: float = 0.0

    @property
    def count(self) -> int:
        return self.masses.shape[0]


@njit(cache=True)
def _lattice_steps(rows, t, spacing, corners, steps):
    """Corner c opposite the longest edge of triangle t and the two edges that leave it, written to steps
    (3, 3) as c, e1, e2, and their subdivisions n1, n2 (returned), so that the lattice
    c + (i/n1) e1 + (j/n2) e2 is at most ``spacing`` apart. corners (3, 3) is scratch."""
    for d in range(3):
        corners[0, d] = rows[t, d]
        corners[1, d] = rows[t, d] + rows[t, 3 + d]
        corners[2, d] = rows[t, d] + rows[t, 6 + d]
    longest = -1.0
    apex = 0
    for c in range(3):
        a, b = (c + 1) % 3, (c + 2) % 3
        length = math.sqrt(
            (corners[a, 0] - corners[b, 0]) ** 2 + (corners[a, 1] - corners[b, 1]) ** 2
            + (corners[a, 2] - corners[b, 2]) ** 2
        )  # fmt: skip
        if length > longest:
            longest = length
            apex = c
    a, b = (apex + 1) % 3, (apex + 2) % 3
    square1 = 0.0
    square2 = 0.0
    for d in range(3):
        steps[0, d] = corners[apex, d]
        steps[1, d] = corners[a, d] - corners[apex, d]
        steps[2, d] = corners[b, d] - corners[apex, d]
        square1 += steps[1, d] ** 2
        square2 += steps[2, d] ** 2
    n1 = max(1, int(math.ceil(math.sqrt(square1) / spacing)))
    n2 = max(1, int(math.ceil(math.sqrt(square2) / spacing)))
    return n1, n2


@njit(cache=True)
def _sample_triangles(rows, spacing, points, normals, fill):
    """Count (fill=False) or write (fill=True) the lattice points of every triangle; returns the total."""
    corners = np.empty((3, 3))
    steps = np.empty((3, 3))
    k = 0
    for t in range(rows.shape[0]):
        n1, n2 = _lattice_steps(rows, t, spacing, corners, steps)
        for i in range(n1 + 1):
            for j in range(n2 + 1):
                if i * n2 + j * n1 > n1 * n2:
                    continue
                if fill:
                    for d in range(3):
                        points[k, d] = steps[0, d] + (i / n1) * steps[1, d] + (j / n2) * steps[2, d]
                        normals[k, d] = rows[t, 9 + d]
                k += 1
    return k


def sample_triangles(rows: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (B, 3) m and their unit normals (B, 3) on packed triangles, about ``spacing`` m apart.

    Each triangle gets a lattice along the two edges that leave the corner opposite its longest edge,
    so a right triangle (half of a quad) is sampled on the quad's own grid.
    """
    empty = np.zeros((0, 3))
    total = _sample_triangles(rows, spacing, empty, empty, False)
    points = np.zeros((total, 3))
    normals = np.zeros((total, 3))
    _sample_triangles(rows, spacing, points, normals, True)
    return points, normals


def sample_ground(solid_cells: np.ndarray, cell_size: float, origin, low, high, spacing: float):
    """Points (B, 3) on z = 0 at ``spacing`` over the box footprint [low, high] where the ground is solid.

    solid_cells: (gx, gy) bool of the zone grid (cell (i, j) from origin + (i, j) · cell_size), or
    None for solid ground everywhere. Only ground with z = 0 inside [low_z, high_z] is sampled.
    """
    if not low[2] <= 0.0 <= high[2]:
        return np.zeros((0, 3)), np.zeros((0, 3))
    xs = np.arange(low[0], high[0] + 0.5 * spacing, spacing)
    ys = np.arange(low[1], high[1] + 0.5 * spacing, spacing)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    gx, gy = gx.ravel(), gy.ravel()
    if solid_cells is not None:
        ix = np.floor((gx - origin[0]) / cell_size).astype(np.int64)
        iy = np.floor((gy - origin[1]) / cell_size).astype(np.int64)
        on_grid = (ix >= 0) & (iy >= 0) & (ix < solid_cells.shape[0]) & (iy < solid_cells.shape[1])
        solid = np.ones(gx.shape, dtype=bool)
        solid[on_grid] = solid_cells[ix[on_grid], iy[on_grid]]
        gx, gy = gx[solid], gy[solid]
    points = np.stack([gx, gy, np.zeros_like(gx)], axis=1)
    normals = np.zeros_like(points)
    normals[:, 2] = 1.0
    return points, normals


@njit(cache=True, parallel=True)
def boundary_volumes(positions, normals, n, grid, h, todo, previous_volume, previous_start, volume):
    """V_b = 1 / Σ_k W_poly6(|x_b − x_k|, h) over boundary particles k facing the same way (n_b·n_k > 0).

    positions, normals: (3, n) m and unit normals, sorted in ``grid`` (:class:`grid.Grid`, cells of edge h).
    todo (n_cells,) uint8: V_b is computed for the particles of cells marked 1; the others copy it from
    previous_volume at the same place in their cell of the previous set (previous_start), which must
    then hold the same particles in every cell around. Output volume (n,) m³.
    """
    x, y, z = positions[0], positions[1], positions[2]
    nx_, ny_, nz_ = normals[0], normals[1], normals[2]
    cell_start, origin, inverse_cell_size, dims = grid.cell_start, grid.origin, grid.inverse_cell_size, grid.dims
    gx, gy, gz = dims[0], dims[1], dims[2]
    h2 = h * h
    for b in prange(n):
        ix = cell_coordinate(x[b], origin[0], inverse_cell_size, gx)
        iy = cell_coordinate(y[b], origin[1], inverse_cell_size, gy)
        iz = cell_coordinate(z[b], origin[2], inverse_cell_size, gz)
        cell = ix + gx * (iy + gy * iz)
        if todo[cell] == 0:
            volume[b] = previous_volume[previous_start[cell] + b - cell_start[cell]]
            continue
        x_lo, x_hi = max(ix - 1, 0), min(ix + 1, gx - 1)
        total = 0.0
        for cz in range(max(iz - 1, 0), min(iz + 2, gz)):
            for cy in range(max(iy - 1, 0), min(iy + 2, gy)):
                row = gx * (cy + gy * cz)
                for k in range(cell_start[row + x_lo], cell_start[row + x_hi + 1]):
                    if nx_[b] * nx_[k] + ny_[b] * ny_[k] + nz_[b] * nz_[k] <= 0.0:
                        continue
                    dx = x[b] - x[k]
                    dy = y[b] - y[k]
                    dz = z[b] - z[k]
                    r2 = dx * dx + dy * dy + dz * dz
                    if r2 < h2:
                        total += poly6(r2, h)
        volume[b] = 1.0 / total


@njit(cache=True, parallel=True)
def changed_cells(old_positions, old_normals, old_start, positions, normals, cell_start, changed):
    """changed[c] = 1 where cell c does not hold the same boundary particles (positions and normals (3, B),
    in order) as in the previous set (old_*); both sets sorted in one grid. Outputs (n_cells,) uint8."""
    old_x, old_y, old_z = old_positions[0], old_positions[1], old_positions[2]
    old_nx, old_ny, old_nz = old_normals[0], old_normals[1], old_normals[2]
    x, y, z = positions[0], positions[1], positions[2]
    nx_, ny_, nz_ = normals[0], normals[1], normals[2]
    for c in prange(changed.shape[0]):
        a, b = old_start[c], cell_start[c]
        count = cell_start[c + 1] - b
        same = old_start[c + 1] - a == count
        k = 0
        while same and k < count:
            same = (
                old_x[a + k] == x[b + k] and old_y[a + k] == y[b + k] and old_z[a + k] == z[b + k]
                and old_nx[a + k] == nx_[b + k] and old_ny[a + k] == ny_[b + k] and old_nz[a + k] == nz_[b + k]
            )  # fmt: skip
            k += 1
        changed[c] = 0 if same else 1


@njit(cache=True)
def dilate_cells(mask, dims, out):
    """out[c] = 1 where mask is 1 in c or one of the cells around it (27 in all); (n_cells,) uint8."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    for c in range(mask.shape[0]):
        if mask[c] == 0:
            continue
        ix, iy, iz = c % nx, (c // nx) % ny, c // (nx * ny)
        for cz in range(max(iz - 1, 0), min(iz + 2, nz)):
            for cy in range(max(iy - 1, 0), min(iy + 2, ny)):
                for cx in range(max(ix - 1, 0), min(ix + 2, nx)):
                    out[cx + nx * (cy + ny * cz)] = 1


def flat_wall_volume_scale(spacing: float, h: float) -> float:
    """γ for a flat wall sampled at ``spacing`` (its layer BOUNDARY_DEPTH · spacing behind the surface)
    next to a cubic-lattice fluid whose first layer is half a spacing in front of the surface: the
    mirror image of the fluid (the half-space beyond the surface) adds Σ V W to that layer, which the
    wall layer γ Σ_b V_b W must add instead (1).
    """
    reach = int(math.ceil(h / spacing)) + 1
    offsets = np.arange(-reach, reach + 1) * spacing
    wx, wy = np.meshgrid(offsets, offsets, indexing="ij")
    wall = np.stack([wx.ravel(), wy.ravel(), np.full(wx.size, -BOUNDARY_DEPTH * spacing)], axis=1)
    fx, fy, fz = np.meshgrid(offsets, offsets, offsets, indexing="ij")
    mirror = np.stack([fx.ravel(), fy.ravel(), fz.ravel()], axis=1)
    mirror = mirror[mirror[:, 2] <= 0.0] - np.array([0.0, 0.0, 0.5 * spacing])
    layer = np.array([0.0, 0.0, 0.5 * spacing])

    def kernel_sum(points: np.ndarray, at: np.ndarray) -> float:
        return float(sum(poly6(float(r2), h) for r2 in ((points - at) ** 2).sum(axis=1)))

    wall_volume = 1.0 / kernel_sum(wall, wall[wall.shape[0] // 2])
    return kernel_sum(mirror, layer) * spacing**3 / (kernel_sum(wall, layer) * wall_volume)


@njit(cache=True)
def _axis_gaps(p, origin, inverse_h, h, count, gaps):
    """gaps[o] = squared distance (m²) from coordinate p to the slab of cell c + o − 1 along one axis, for
    o = 0, 1, 2, where c is p's (clamped) cell; inf where that cell does not exist. A border cell's slab
    reaches to infinity on the outer side. Returns c."""
    c = cell_coordinate(p, origin, inverse_h, count)
    for o in range(3):
        cell = c + o - 1
        if cell < 0 or cell >= count:
            gaps[o] = np.inf
            continue
        lo = origin + cell * h if cell > 0 else -np.inf
        hi = origin + (cell + 1) * h if cell < count - 1 else np.inf
        outside = max(lo - p, p - hi, 0.0)
        gaps[o] = outside * outside
    return c


@njit(cache=True)
def mark_near_cells(x, y, z, cell_start, origin, dims, h, todo, reach, near):
    """near[c] = 1 where some boundary particle is closer than h to cell c's box, so that a fluid particle
    anywhere in c may have it as a neighbour; elsewhere the density pass skips the wall search.

    Only the 27 cells around each boundary particle can qualify (cells are h wide); the distance to a box
    is summed from the distances to its slab along each axis. x, y, z (B,) m sorted into the grid
    (cell_start). Only cells marked in todo are written (near must be 0 there on entry), from the
    particles of the cells marked in reach, which must cover the 27 cells around each todo cell.
    near, todo, reach: (n_cells,) uint8.
    """
    nx, ny, nz = dims[0], dims[1], dims[2]
    inverse_h = 1.0 / h
    h2 = h * h
    gx, gy, gz = np.empty(3), np.empty(3), np.empty(3)
    for c in range(reach.shape[0]):
        if reach[c] == 0:
            continue
        for b in range(cell_start[c], cell_start[c + 1]):
            cx = _axis_gaps(x[b], origin[0], inverse_h, h, nx, gx)
            cy = _axis_gaps(y[b], origin[1], inverse_h, h, ny, gy)
            cz = _axis_gaps(z[b], origin[2], inverse_h, h, nz, gz)
            for oz in range(3):
                for oy in range(3):
                    yz = gy[oy] + gz[oz]
                    if yz >= h2:
                        continue
                    row = nx * (cy + oy - 1 + ny * (cz + oz - 1))
                    for ox in range(3):
                        target = row + cx + ox - 1
                        if gx[ox] + yz < h2 and todo[target] == 1:
                            near[target] = 1


def build_boundary(
    points, normals, rest_density, origin, dims, h, volume_scale, previous: BoundarySet | None = None, depth=0.0
) -> BoundarySet:
    """Sort boundary points into the fluid grid and give each its mass ρ0 V_b · volume_scale.

    depth (m): how far the points lie behind their surfaces (:attr:`BoundarySet.depth`).

    previous: the set this one replaces, in the same grid (origin, dims, h), or None. V_b and the near
    cells are then recomputed only within a cell of the cells whose particles changed and copied
    elsewhere: the result is the same as without it, bit for bit.
    """
    count = len(points)
    n_cells = int(np.prod(dims))
    positions = np.ascontiguousarray(points.T)
    directions = np.ascontiguousarray(normals.T)
    keys = np.zeros(count, dtype=np.int64)
    order = np.zeros(count, dtype=np.int64)
    cell_start = np.zeros(n_cells + 1, dtype=np.int32)
    inverse_h = 1.0 / h
    assign_cells(positions[0], positions[1], positions[2], count, origin, inverse_h, dims, keys)
    counting_sort(keys, count, n_cells, cell_start, order)
    sorted_positions = np.zeros_like(positions)
    sorted_normals = np.zeros_like(directions)
    gather_float(positions, order, count, sorted_positions)
    gather_float(directions, order, count, sorted_normals)
    x, y, z = sorted_positions
    grid_key = (tuple(float(v) for v in origin), tuple(int(v) for v in dims), float(h))
    if previous is not None and previous.grid_key != grid_key:
        previous = None  # another grid: its cells are not these cells
    if previous is None:
        todo = reach = np.ones(n_cells, dtype=np.uint8)
        previous_volume, previous_start = np.zeros(0), cell_start
        near = np.zeros(n_cells, dtype=np.uint8)
    else:
        changed = np.zeros(n_cells, dtype=np.uint8)
        old = previous
        changed_cells(old.positions, old.normals, old.cell_start, sorted_positions, sorted_normals, cell_start, changed)
        todo = np.zeros(n_cells, dtype=np.uint8)
        dilate_cells(changed, dims, todo)
        reach = np.zeros(n_cells, dtype=np.uint8)
        dilate_cells(todo, dims, reach)
        previous_volume, previous_start = previous.volumes, previous.cell_start
        near = np.where(todo == 1, np.uint8(0), previous.near)
    volume = np.zeros(count)
    grid = Grid(cell_start, np.asarray(origin, dtype=np.float64), inverse_h, np.asarray(dims, dtype=np.int64))
    boundary_volumes(sorted_positions, sorted_normals, count, grid, h, todo, previous_volume, previous_start, volume)
    mark_near_cells(x, y, z, cell_start, origin, dims, h, todo, reach, near)
    masses = rest_density * volume_scale * volume
    return BoundarySet(sorted_positions, sorted_normals, masses, volume, cell_start, near, grid_key, float(depth))
