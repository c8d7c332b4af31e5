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

import numpy as np
from numba import njit, prange


@njit(cache=True)
def cell_coordinate(coordinate, origin, inverse_cell_size, cell_count):
    """Index of the cell holding ``coordinate`` (m) along one axis, clamped to [0, cell_count − 1]."""
    index = int(np.floor((coordinate - origin) * inverse_cell_size))
    if index < 0:
        return 0
    if index >= cell_count:
        return cell_count - 1
    return index


@njit(cache=True, parallel=True)
def assign_cells(x, y, z, n, origin, inverse_cell_size, dims, keys):
    """keys[i] = ix + nx (iy + ny iz), the cell of particle i.

    x, y, z: (≥n,) positions (m); origin: (3,) grid corner (m);
    inverse_cell_size: 1/h (1/m); dims: (3,) int64 cell counts; keys: (≥n,) int64 output.
    Positions outside the grid are clamped to its border cells.
    """
    nx, ny, nz = dims[0], dims[1], dims[2]
    for i in prange(n):
        ix = cell_coordinate(x[i], origin[0], inverse_cell_size, nx)
        iy = cell_coordinate(y[i], origin[1], inverse_cell_size, ny)
        iz = cell_coordinate(z[i], origin[2], inverse_cell_size, nz)
        keys[i] = ix + nx * (iy + ny * iz)


@njit(cache=True)
def counting_sort(keys, n, n_keys, cell_start, order):
    """Stable counting sort of keys[:n] in [0, n_keys): order[k] = index of the k-th particle in key order.

    cell_start: (n_keys + 1,) int64 output; the particles of cell c are order[cell_start[c]:cell_start[c+1]].
    """
    cell_start[:] = 0
    for i in range(n):
        cell_start[keys[i] + 1] += 1
    for c in range(n_keys):
        cell_start[c + 1] += cell_start[c]
    # Scatter with cell_start[c] as the fill cursor of cell c; afterwards it holds the start of c + 1.
    for i in range(n):
        k = keys[i]
        order[cell_start[k]] = i
        cell_start[k] += 1
    for c in range(n_keys, 0, -1):
        cell_start[c] = cell_start[c - 1]
    cell_start[0] = 0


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
