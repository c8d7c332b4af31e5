"""Uniform neighbour grid of cell size h, rebuilt every step by counting sort.

Cells are numbered x-fastest, key = ix + nx (iy + ny iz), so the three cells
ix-1..ix+1 of one (iy, iz) row are consecutive keys and, once the particles
are sorted by key, one contiguous run of particle indices: the 27-cell search
is 9 runs. Particle arrays are physically reordered into key order (structure
of arrays, one 1-D array per coordinate), so neighbours sit close in memory.

Sorting is serial (its scatter order is then fixed, so runs are reproducible
bit for bit); computing keys and gathering the arrays run in parallel.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange


class Grid(NamedTuple):
    """The neighbour grid as the pair kernels read it (a NamedTuple, so numba takes it as one argument)."""

    #: (n_cells + 1,) int32 or int64: the particles of cell c are [cell_start[c], cell_start[c + 1]).
    cell_start: np.ndarray
    #: (3,) m: the corner of cell (0, 0, 0).
    origin: np.ndarray
    #: 1/h (1/m).
    inverse_cell_size: float
    #: (3,) int64 cell counts.
    dims: np.ndarray


@njit(cache=True)
def cell_coordinate(coordinate, origin, inverse_cell_size, cell_count):
    """Index of the cell holding ``coordinate`` (m) along one axis, clamped to [0, cell_count − 1]."""
    index = int(np.floor((coordinate - origin) * inverse_cell_size))
    if index < 0:
        return 0
    if index >= cell_count:
        return cell_count - 1
    return index


@njit(cache=True)
def cell_key(x, y, z, origin, inverse_cell_size, dims):
    """Key ix + nx (iy + ny iz) of the cell holding (x, y, z) (m), clamped to the border cells."""
    ix = cell_coordinate(x, origin[0], inverse_cell_size, dims[0])
    iy = cell_coordinate(y, origin[1], inverse_cell_size, dims[1])
    iz = cell_coordinate(z, origin[2], inverse_cell_size, dims[2])
    return ix + dims[0] * (iy + dims[1] * iz)


@njit(cache=True, parallel=True)
def assign_cells(x, y, z, n, origin, inverse_cell_size, dims, keys):
    """keys[i] = ix + nx (iy + ny iz), the cell of particle i.

    x, y, z: (≥n,) positions (m); origin: (3,) grid corner (m);
    inverse_cell_size: 1/h (1/m); dims: (3,) int64 cell counts; keys: (≥n,) int64 output.
    Positions outside the grid are clamped to its border cells.
    """
    for i in prange(n):
        keys[i] = cell_key(x[i], y[i], z[i], origin, inverse_cell_size, dims)


#: Cells per block of the counting sort's running sum (a power of two): a block with no particle is filled with
#: the sum so far in one vectorised store instead of a dependent add per cell.
SORT_BLOCK = 32
_SORT_SHIFT = SORT_BLOCK.bit_length() - 1


@njit(cache=True)
def counting_sort(keys, n, n_keys, cell_start, order):
    """Stable counting sort of keys[:n] in [0, n_keys): order[k] = index of the k-th particle in key order.

    cell_start: (n_keys + 1,) int32 or int64 output; the particles of cell c are
    order[cell_start[c]:cell_start[c+1]]. The running sum over the cells dominates in a sparse world
    (410 000 cells for 10 000 drops of rain), so it goes by blocks of SORT_BLOCK cells: an empty block is
    filled with the sum so far, and only the cells of occupied blocks are counted and summed one by one.
    The particles are then placed walking backwards, with cell_start[c] as the fill cursor from the end of
    cell c down to its start. cell_start is int32 where the caller allows it (half the memory to fill).
    """
    n_blocks = (n_keys + SORT_BLOCK - 1) >> _SORT_SHIFT
    occupied = np.zeros(n_blocks, dtype=np.uint8)
    for i in range(n):
        occupied[keys[i] >> _SORT_SHIFT] = 1
    for b in range(n_blocks):
        if occupied[b]:
            cell_start[b << _SORT_SHIFT : min((b + 1) << _SORT_SHIFT, n_keys)] = 0
    for i in range(n):
        cell_start[keys[i]] += 1
    running = 0
    for b in range(n_blocks):
        lo, hi = b << _SORT_SHIFT, min((b + 1) << _SORT_SHIFT, n_keys)
        if occupied[b]:
            for c in range(lo, hi):
                running += cell_start[c]
                cell_start[c] = running
        else:
            cell_start[lo:hi] = running
    cell_start[n_keys] = n
    for i in range(n - 1, -1, -1):
        k = keys[i]
        cell_start[k] -= 1
        order[cell_start[k]] = i


@njit(cache=True, parallel=True)
def gather_float(source, order, n, target):
    """target[:, k] = source[:, order[k]] for k < n; source, target: (d, ≥n) float64, order: (≥n,) int64."""
    for k in prange(n):
        i = order[k]
        for d in range(source.shape[0]):
            target[d, k] = source[d, i]


@njit(cache=True, parallel=True)
def gather_int(source, order, n, target):
    """target[k] = source[order[k]] for k < n; source, target: (≥n,) int64."""
    for k in prange(n):
        target[k] = source[order[k]]


@njit(cache=True)
def compact(status, n, positions, velocities, density, neighbour_count, ids, counts):
    """Keep the particles with status 0, in order, at the front of the arrays; returns how many.

    counts: (≥ max status + 1,) int64 output, the number of particles per status. In place and serial:
    one pass that only reads ahead of where it writes (NumPy's masked copies cost far more: docs/sph.md,
    "What we tried"). positions, velocities: (3, ≥n) float; density:
    (≥n,) float; neighbour_count: (≥n,) int32; ids: (≥n,) int64.
    """
    counts[:] = 0
    kept = 0
    for i in range(n):
        s = status[i]
        counts[s] += 1
        if s != 0:
            continue
        if kept != i:
            for d in range(3):
                positions[d, kept] = positions[d, i]
                velocities[d, kept] = velocities[d, i]
            density[kept] = density[i]
            neighbour_count[kept] = neighbour_count[i]
            ids[kept] = ids[i]
        kept += 1
    return kept


@njit(cache=True)
def insert_sorted(first_new, n, positions, velocities, ids, origin, inverse_cell_size, dims, cell_start):
    """Merge particles [first_new, n), appended after particles sorted into the grid, into their cells: the
    arrays and ``cell_start`` become what a stable :func:`counting_sort` of all n (and the gathers) would give,
    the appended particles after their cell's earlier ones. For the few free drops that rejoin a substep
    after the sort: one pass back over the particles after the first cell they enter and over the cells
    from it, where a sort passes three times over every cell."""
    m = n - first_new
    if m <= 0:
        return
    new_keys = np.empty(m, dtype=np.int64)
    for t in range(m):
        i = first_new + t
        new_keys[t] = cell_key(positions[0, i], positions[1, i], positions[2, i], origin, inverse_cell_size, dims)
    rank = np.argsort(new_keys, kind="mergesort")  # stable: equal keys keep their order
    keys = new_keys[rank]
    held_pos = np.empty((3, m))
    held_vel = np.empty((3, m))
    held_ids = np.empty(m, dtype=np.int64)
    for t in range(m):
        i = first_new + rank[t]
        for d in range(3):
            held_pos[d, t] = positions[d, i]
            held_vel[d, t] = velocities[d, i]
        held_ids[t] = ids[i]
    # Back to front: an existing particle moves up by the number of new ones in cells before or at its own.
    write = n - 1
    read = first_new - 1
    for t in range(m - 1, -1, -1):
        end = cell_start[keys[t] + 1]  # the old end of the new particle's cell
        while read >= end:
            for d in range(3):
                positions[d, write] = positions[d, read]
                velocities[d, write] = velocities[d, read]
            ids[write] = ids[read]
            write -= 1
            read -= 1
        for d in range(3):
            positions[d, write] = held_pos[d, t]
            velocities[d, write] = held_vel[d, t]
        ids[write] = held_ids[t]
        write -= 1
    # cell_start[c] grows by the number of new particles in cells before c.
    t = 0
    added = 0
    for c in range(keys[0] + 1, cell_start.shape[0]):
        while t < m and keys[t] < c:
            added += 1
            t += 1
        cell_start[c] += added
