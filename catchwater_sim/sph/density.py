"""Density, the neighbour lists, and pressure from the equation of state.

The density pass is the one that scans the grid. Each pair is visited once:
particle i looks only at the forward half of its 27 cells (its own cell after
i, the cell at +x, the row at +y, the three rows at +z: 13.5 cells instead of
27) and adds the pair's share to both i and j. To do this in parallel without
races, the grid is cut into units of two rows of one z-layer, in four colours
(:func:`colour_units`): a particle in layer k, row m writes only to layers k
and k + 1, rows m − 1 to m + 1, so all units of one colour can run at once.
Units rather than whole layers keep both threads busy when the water is a
shallow pool only a few layers deep. The order in which every sum is
accumulated is fixed, so the result does not depend on the thread count.

The pairs found (r < h) are kept in a half neighbour list (j after i) for the
force pass, which visits each pair once in the same way.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .collide import PLANE_TOLERANCE
from .grid import cell_coordinate
from .kernels import FASTMATH, poly6

#: Candidates per grid row the scratch buffer starts with; it grows when a row holds more.
_INITIAL_ROW_CAPACITY = 256


class NeighbourLists(NamedTuple):
    """The pairs the density pass found, for the force pass: per particle i, its fluid neighbours j > i in
    grid order (the half list) and its facing boundary particles, each with their true number, which may
    exceed the list's width (the caller then widens the list and runs the pass again)."""

    fluid: np.ndarray  # (≥n, K) int32
    fluid_count: np.ndarray  # (≥n,) int32
    boundary: np.ndarray  # (≥n, Kb) int32
    boundary_count: np.ndarray  # (≥n,) int32


class PairSums(NamedTuple):
    """The density pass's sums per particle, (≥n,) float64 each (see :func:`density_sums`)."""

    kernel_sum: np.ndarray  # m⁶
    fluid_moment: np.ndarray  # m³
    boundary_density: np.ndarray  # kg/m³
    boundary_moment: np.ndarray  # kg


@njit(cache=True)
def equation_of_state(density, rest_density, stiffness):
    """p = k · max(ρ − ρ0, 0) in Pa, from ρ (kg/m³), ρ0 (kg/m³), k (m²/s²).

    Clamped at zero: water does not hold tension, and a negative pressure at
    the free surface (where the kernel sum is truncated) would pull surface
    particles into clumps (the tensile instability).
    """
    excess = density - rest_density
    if excess < 0.0:
        return 0.0
    return stiffness * excess


@njit(cache=True)
def _row_span(cell_start, row, x_lo, x_hi):
    """First particle and count of the cells x_lo..x_hi of a grid row, as unsigned ints: unsigned
    indices spare numba's negative-index wraparound, so the loops over them vectorise."""
    first = np.uint64(cell_start[row + x_lo])
    return first, np.uint64(cell_start[row + x_hi + 1]) - first


#: Grid rows (along y) in one work unit of the pair passes. A unit writes to its own rows and to one row on
#: either side, so units of one colour must lie two rows apart: 2 is the least that is race-free, and gives
#: the most units to balance when the water is a shallow pool of few z-layers.
SLAB_ROWS = 2
#: Colours of the pair passes: z-layer parity × slab parity.
COLOURS = 4


@njit(cache=True)
def colour_units(cell_start, nx, ny, nz, colour, n_groups):
    """The work units of one colour of the pair passes, and their split into n_groups runs of about equal
    particle count.

    A unit is a slab of SLAB_ROWS grid rows of one z-layer, so its particles are contiguous in grid order.
    Colour c (0..3) holds the units of layer parity c // 2 and slab parity c % 2. A particle writes only to
    its own layer and the next, and to its own row and the rows on either side, so no two units of one
    colour write the same particle: they run in parallel without races. Units are never split, so every
    sum is added in the same order whatever the grouping (and the thread count).

    Returns (layer, first, end, bounds): per unit (U,) int64 its z-layer and its particle range
    [first, end), and (n_groups + 1,) int64 bounds into the units, one run per group.
    """
    layer_parity, slab_parity = colour // 2, colour % 2
    slabs = (ny + SLAB_ROWS - 1) // SLAB_ROWS
    layers = (nz - layer_parity + 1) // 2
    per_layer = (slabs - slab_parity + 1) // 2
    units = layers * per_layer
    layer = np.empty(units, dtype=np.int64)
    first = np.empty(units, dtype=np.int64)
    end = np.empty(units, dtype=np.int64)
    u = 0
    for a in range(layers):
        iz = layer_parity + 2 * a
        for b in range(per_layer):
            y0 = (slab_parity + 2 * b) * SLAB_ROWS
            y1 = min(y0 + SLAB_ROWS, ny)
            layer[u] = iz
            first[u] = cell_start[nx * (y0 + ny * iz)]
            end[u] = cell_start[nx * (y1 + ny * iz)]
            u += 1
    total = 0
    for u in range(units):
        total += end[u] - first[u]
    bounds = np.full(n_groups + 1, units, dtype=np.int64)
    bounds[0] = 0
    group = 1
    running = 0
    for u in range(units):
        while group < n_groups and running * n_groups >= group * total:
            bounds[group] = u
            group += 1
        running += end[u] - first[u]
    return layer, first, end, bounds


@njit(cache=True, parallel=True, fastmath=set(FASTMATH))
def density_sums(positions, n, h, grid, n_groups, boundary, lists, sums):
    """The pair sums behind ρ and the pressure-gradient correction, and the neighbour lists.

    kernel_sum_i   = Σ_j (h² − r_ij²)³ over fluid j with r_ij < h, self included (m⁶; ρ = m · 315/(64π h⁹) ·
                     kernel_sum + boundary_density);
    fluid_moment_i = Σ_{j≠i} (h − r_ij)² r_ij (m³), the spiky-gradient moment of the neighbours;
    boundary_density_i = Σ_b m_b W_poly6(r_ib) (kg/m³), boundary_moment_i = Σ_b m_b (h − r_ib)² r_ib (kg)
                     over boundary particles b within h that face i: i on the water side of b's surface,
                     (r_i − r_b)·n_b ≥ depth − PLANE_TOLERANCE (:attr:`boundary.BoundarySet.depth`).

    positions: (3, ≥n) fluid positions (m) sorted by grid key, in ``grid`` (:class:`grid.Grid`, cells of
    edge h m). boundary: a :class:`boundary.BoundarySet` sorted in the same grid; its ``near`` cells are
    the only ones searched for walls. n_groups: unit groups per colour run in parallel
    (:func:`colour_units`; a few per thread; any value gives the same result).
    Outputs: ``lists`` (:class:`NeighbourLists`) and ``sums`` (:class:`PairSums`).

    fastmath (:data:`kernels.FASTMATH`): positions are finite by construction, and reassociating the sums
    lets the distance loop over a row's candidates run in SIMD; the result is still the same for any
    thread count, and whether the kernel was compiled or loaded from numba's cache.
    """
    x, y, z = positions[0], positions[1], positions[2]
    cell_start, origin, inverse_cell_size, dims = grid.cell_start, grid.origin, grid.inverse_cell_size, grid.dims
    bx, by, bz = boundary.positions[0], boundary.positions[1], boundary.positions[2]
    bnx, bny, bnz = boundary.normals[0], boundary.normals[1], boundary.normals[2]
    boundary_mass, boundary_cell_start, boundary_near = boundary.masses, boundary.cell_start, boundary.near
    facing = boundary.depth - PLANE_TOLERANCE
    neighbours, neighbour_count = lists.fluid, lists.fluid_count
    boundary_neighbours, boundary_count = lists.boundary, lists.boundary_count
    kernel_sum, fluid_moment = sums.kernel_sum, sums.fluid_moment
    boundary_density, boundary_moment = sums.boundary_density, sums.boundary_moment
    nx, ny, nz = dims[0], dims[1], dims[2]
    h2 = h * h
    cell_size = 1.0 / inverse_cell_size
    width = neighbours.shape[1]
    boundary_width = boundary_neighbours.shape[1]
    for i in prange(n):
        kernel_sum[i] = h2 * h2 * h2  # the particle's own share, r = 0
        fluid_moment[i] = 0.0
    for colour in range(COLOURS):
        unit_layer, unit_first, unit_end, bounds = colour_units(cell_start, nx, ny, nz, colour, n_groups)
        for group in prange(n_groups):
            r2_row = np.empty(_INITIAL_ROW_CAPACITY)
            hit_row = np.empty(_INITIAL_ROW_CAPACITY, dtype=np.uint64)
            for unit in range(bounds[group], bounds[group + 1]):
                iz = unit_layer[unit]
                for i in range(unit_first[unit], unit_end[unit]):
                    xi, yi, zi = x[i], y[i], z[i]
                    ix = cell_coordinate(xi, origin[0], inverse_cell_size, nx)
                    iy = cell_coordinate(yi, origin[1], inverse_cell_size, ny)
                    x_lo, x_hi = max(ix - 1, 0), min(ix + 1, nx - 1)
                    own_sum = 0.0
                    own_moment = 0.0
                    count = 0
                    # Forward half: this row from i + 1 to the end of cell ix + 1, the row at +y, three rows at +z.
                    for part in range(5):
                        if part == 0:
                            row = nx * (iy + ny * iz)
                            first = np.uint64(i + 1)
                            length = np.uint64(max(cell_start[row + x_hi + 1] - (i + 1), 0))
                        elif part == 1:
                            if iy + 1 >= ny:
                                continue
                            first, length = _row_span(cell_start, nx * (iy + 1 + ny * iz), x_lo, x_hi)
                        else:
                            cy = iy + part - 3
                            if iz + 1 >= nz or cy < 0 or cy >= ny:
                                continue
                            if cy != iy:
                                # A diagonal row whose nearest edge is h or more from i in (y, z) holds no
                                # neighbour (about one in five). A particle clamped into a border cell lies
                                # beyond that cell's outer face, so the gap it reads is a lower bound still.
                                gap_y = origin[1] + (iy if cy < iy else iy + 1) * cell_size - yi
                                gap_z = origin[2] + (iz + 1) * cell_size - zi
                                if gap_y * gap_y + gap_z * gap_z >= h2:
                                    continue
                            first, length = _row_span(cell_start, nx * (cy + ny * (iz + 1)), x_lo, x_hi)
                        if length > r2_row.shape[0]:
                            r2_row = np.empty(2 * np.int64(length))
                            hit_row = np.empty(2 * np.int64(length), dtype=np.uint64)
                        for k in range(length):
                            j = first + k
                            dx = xi - x[j]
                            dy = yi - y[j]
                            dz = zi - z[j]
                            r2_row[k] = dx * dx + dy * dy + dz * dz
                        # The hits, gathered without a branch: about one candidate in six is a neighbour, at
                        # random, so a test per candidate would mispredict often.
                        hits = 0
                        for k in range(length):
                            hit_row[hits] = k
                            hits += np.int64(r2_row[k] < h2)
                        for m in range(hits):
                            k = hit_row[m]
                            r2 = r2_row[k]
                            j = first + k
                            q = h2 - r2
                            share = q * q * q
                            own_sum += share
                            kernel_sum[j] += share
                            if count < width:
                                neighbours[i, count] = j
                            count += 1
                            r = math.sqrt(r2)
                            moment = (h - r) * (h - r) * r
                            own_moment += moment
                            fluid_moment[j] += moment
                    neighbour_count[i] = count
                    kernel_sum[i] += own_sum
                    fluid_moment[i] += own_moment
                    # Boundary particles act on i alone: all 27 cells.
                    b_count = 0
                    b_density = 0.0
                    b_moment = 0.0
                    iz_lo, iz_hi = max(iz - 1, 0), min(iz + 2, nz)
                    if boundary_near[ix + nx * (iy + ny * iz)] == 0:
                        iz_hi = iz_lo
                    for cz in range(iz_lo, iz_hi):
                        for cy in range(max(iy - 1, 0), min(iy + 2, ny)):
                            row = nx * (cy + ny * cz)
                            # The same two passes as the fluid rows: distances in SIMD, then the few hits. The facing
                            # test runs in the SIMD pass too (a candidate that does not face i reads as out of reach):
                            # near a wall, two in three boundary particles within h of i lie behind their surface,
                            # and testing each of them after the pass cost 12-15 % of it in heavy rain on 40 parts.
                            first, length = _row_span(boundary_cell_start, row, x_lo, x_hi)
                            if length > r2_row.shape[0]:
                                r2_row = np.empty(2 * np.int64(length))
                                hit_row = np.empty(2 * np.int64(length), dtype=np.uint64)
                            for k in range(length):
                                b = first + k
                                dx = xi - bx[b]
                                dy = yi - by[b]
                                dz = zi - bz[b]
                                faces = dx * bnx[b] + dy * bny[b] + dz * bnz[b] >= facing
                                r2_row[k] = dx * dx + dy * dy + dz * dz if faces else h2
                            hits = 0
                            for k in range(length):
                                hit_row[hits] = k
                                hits += np.int64(r2_row[k] < h2)
                            for m in range(hits):
                                b = first + hit_row[m]
                                r2 = r2_row[hit_row[m]]
                                b_density += boundary_mass[b] * poly6(r2, h)
                                r = math.sqrt(r2)
                                b_moment += boundary_mass[b] * (h - r) * (h - r) * r
                                if b_count < boundary_width:
                                    boundary_neighbours[i, b_count] = b
                                b_count += 1
                    boundary_count[i] = b_count
                    boundary_density[i] = b_density
                    boundary_moment[i] = b_moment


@njit(cache=True, parallel=True)
def density_and_pressure(
    sums,
    n,
    h,
    mass,
    rest_density,
    stiffness,
    min_gradient_moment,
    density,
    pressure,
    pressure_term,
    volume,
    water_density,
):
    """ρ_i = m W_poly6 sums + wall share (kg/m³), the water's share alone (kg/m³, for air drag),
    p_i = k max(ρ_i − ρ0, 0) (Pa), V_i = m / ρ_i (m³), and the pressure term P_i = p_i / (ρ_i² κ_i)
    (Pa·m⁶/kg²) of the pair force.

    κ_i = (15 / (π h⁶)) (V_i fluid_moment_i + boundary_moment_i / ρ0) = −(1/3) tr Σ_j V_j r_ij ⊗ ∇W_spiky
    is the discrete first moment of the spiky gradient: 1 in the continuum, 0.91–0.96 for settled
    packings at h = 2 spacings. Dividing by it makes the SPH pressure gradient of a linear pressure
    field exact, which hydrostatic pressure needs (uncorrected, a column at rest carries ~8 % too
    much). It falls towards 0.5 at a free surface, where it is floored at ``min_gradient_moment``.
    Inputs: the :class:`PairSums` of :func:`density_sums`; h (m), mass (kg), ρ0 (kg/m³), k (m²/s²).
    Outputs (≥n,): density, pressure, pressure_term, volume, water_density.
    """
    kernel_sum, fluid_moment = sums.kernel_sum, sums.fluid_moment
    boundary_density, boundary_moment = sums.boundary_density, sums.boundary_moment
    poly6_norm = 315.0 / (64.0 * math.pi * h**9)
    spiky_moment = 15.0 / (math.pi * h**6)
    for i in prange(n):
        water = mass * poly6_norm * kernel_sum[i]
        rho = water + boundary_density[i]
        water_density[i] = water
        p = equation_of_state(rho, rest_density, stiffness)
        v = mass / rho
        kappa = spiky_moment * (v * fluid_moment[i] + boundary_moment[i] / rest_density)
        density[i] = rho
        pressure[i] = p
        volume[i] = v
        pressure_term[i] = p / (rho * rho * max(kappa, min_gradient_moment))
