"""Drops placed apart: a hard-core selection of candidate positions, for rain.

A particle here is a blob of 0.125 L, far larger than a raindrop, and rain placed uniformly at random
(a Poisson process) puts about a quarter of a heavy rain's blobs within the kernel's reach h of another
(at 78 drops/m³, 1 − e^(−78 · 4π h³ / 3) ≈ 0.28). Two such blobs are an SPH pair for the whole fall: they
cohere and fall together, and they stay in every pass of the solver, where a lone drop flies free
(:mod:`free_flight`). Real drops of heavy rain are centimetres apart and do not merge in the air. So
rain is drawn as a hard-core process: candidates are taken in the order drawn and each is kept only if it
lies at least ``gap`` from every drop kept before it and from the drops already falling near it. The
process is uniform over its region (its intensity is the same everywhere), so every patch of ground still
gets its share of the rain.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _cell(p, low, inverse, cells):
    """The grid index of coordinate p (m) along one axis, clamped to [0, cells − 1]."""
    return min(max(int(math.floor((p - low) * inverse)), 0), cells - 1)


@njit(cache=True)
def _insert(points, following, head, slot, px, py, pz, low, inverse, dims):
    """Store point ``slot`` and link it at the head of its cell's chain."""
    key = _cell(px, low[0], inverse, dims[0]) + dims[0] * (
        _cell(py, low[1], inverse, dims[1]) + dims[1] * _cell(pz, low[2], inverse, dims[2])
    )
    points[slot, 0], points[slot, 1], points[slot, 2] = px, py, pz
    following[slot] = head[key]
    head[key] = slot


@njit(cache=True)
def hard_core(candidates, wanted, gap, neighbours, low, high, kept):
    """Indices of the candidates kept, written in order to ``kept``; returns how many (at most ``wanted``).

    candidates (K, 3) m, taken in order; neighbours (M, 3) m: drops already there, which every kept
    candidate must also clear by ``gap`` (m); low, high (3,) m: a box holding every candidate (neighbours
    outside it are placed in its border cells, which only makes the search look at them). kept (≥K,)
    int64 output. A uniform grid of cells ``gap`` wide makes each test a look at 27 cells.
    """
    dims = np.empty(3, dtype=np.int64)
    for d in range(3):
        dims[d] = max(1, int(math.ceil((high[d] - low[d]) / gap)))
    nx, ny, nz = dims[0], dims[1], dims[2]
    head = np.full(nx * ny * nz, -1, dtype=np.int64)
    total = neighbours.shape[0] + candidates.shape[0]
    points = np.empty((total, 3))
    following = np.empty(total, dtype=np.int64)
    inverse = 1.0 / gap
    gap2 = gap * gap
    for m in range(neighbours.shape[0]):
        _insert(points, following, head, m, neighbours[m, 0], neighbours[m, 1], neighbours[m, 2], low, inverse, dims)
    slot = neighbours.shape[0]
    count = 0
    for k in range(candidates.shape[0]):
        if count >= wanted:
            break
        px, py, pz = candidates[k, 0], candidates[k, 1], candidates[k, 2]
        cx, cy, cz = _cell(px, low[0], inverse, nx), _cell(py, low[1], inverse, ny), _cell(pz, low[2], inverse, nz)
        clear = True
        for oz in range(max(cz - 1, 0), min(cz + 2, nz)):
            for oy in range(max(cy - 1, 0), min(cy + 2, ny)):
                for ox in range(max(cx - 1, 0), min(cx + 2, nx)):
                    other = head[ox + nx * (oy + ny * oz)]
                    while other >= 0 and clear:
                        dx, dy, dz = points[other, 0] - px, points[other, 1] - py, points[other, 2] - pz
                        if dx * dx + dy * dy + dz * dz < gap2:
                            clear = False
                        other = following[other]
        if clear:
            _insert(points, following, head, slot, px, py, pz, low, inverse, dims)
            slot += 1
            kept[count] = k
            count += 1
    return count
