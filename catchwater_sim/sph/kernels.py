"""Smoothing kernels of Müller, Charypar & Gross 2003, normalised for support radius h.

Each kernel W(r, h) vanishes for r >= h and integrates to 1 over the ball of
radius h. The three kernels are chosen per term, as the paper does:

* poly6 for density and the colour field: smooth, and a function of r² only,
  so the density pass needs no square root;
* spiky for pressure: its gradient does not vanish at r -> 0, so close
  particles keep repelling instead of clumping;
* viscosity for viscous diffusion: its Laplacian is positive everywhere, so
  viscosity only ever removes relative kinetic energy.

All functions are scalar ``@njit`` helpers that the physics kernels call
inside their particle loops (LLVM inlines them); they also run from Python.
Arguments: ``r2`` squared distance (m²), ``r`` distance (m), ``h`` support
radius (m), ``dx, dy, dz`` the vector r_i - r_j (m). Kernels are in 1/m³,
gradients in 1/m⁴, Laplacians in 1/m⁵.
"""

from __future__ import annotations

import math

from numba import njit

#: Distance below which a pair direction r/|r| is undefined (m); pairs closer
#: than this get no direction-dependent force (their gradient is ~0 anyway for
#: poly6 and is given no direction for spiky rather than a NaN).
MIN_PAIR_DISTANCE = 1.0e-9

#: The fast-math flags of the pair loops (``@njit(fastmath=set(FASTMATH))``; numba takes a set):
#: reassociation and fused multiply-add let a row's distance loop run in SIMD. Not ``arcp`` or ``afn``
#: (approximate reciprocals and functions, which ``fastmath=True`` adds): with them, the pair forces a
#: process compiled and the object code numba cached of them rounded differently (the loops take
#: ``1 / sqrt(r²)``), so a sim that compiled (cold cache) and its replay that loaded (warm) parted after
#: a few seconds of rain, 1e-5 apart (docs/sim.md, "What we tried"); without these two flags, and
#: only them, the two agree. tests/test_sph_jit_cache.py holds them to the same bits.
FASTMATH = frozenset({"nnan", "ninf", "nsz", "reassoc", "contract"})


@njit(cache=True)
def poly6(r2, h):
    """W_poly6 = 315 / (64 π h⁹) · (h² − r²)³ for r < h, in 1/m³."""
    h2 = h * h
    if r2 >= h2:
        return 0.0
    q = h2 - r2
    return 315.0 / (64.0 * math.pi * h**9) * q * q * q


@njit(cache=True)
def poly6_gradient_factor(r2, h):
    """∇W_poly6 = f · (r_i − r_j) with f = −945 / (32 π h⁹) · (h² − r²)², in 1/m⁵ (so f·r is 1/m⁴)."""
    h2 = h * h
    if r2 >= h2:
        return 0.0
    q = h2 - r2
    return -945.0 / (32.0 * math.pi * h**9) * q * q


@njit(cache=True)
def poly6_laplacian(r2, h):
    """∇²W_poly6 = −945 / (32 π h⁹) · (h² − r²)(3h² − 7r²), in 1/m⁵."""
    h2 = h * h
    if r2 >= h2:
        return 0.0
    return -945.0 / (32.0 * math.pi * h**9) * (h2 - r2) * (3.0 * h2 - 7.0 * r2)


@njit(cache=True)
def spiky(r, h):
    """W_spiky = 15 / (π h⁶) · (h − r)³ for r < h, in 1/m³."""
    if r >= h:
        return 0.0
    q = h - r
    return 15.0 / (math.pi * h**6) * q * q * q


@njit(cache=True)
def spiky_gradient_factor(r, h):
    """∇W_spiky = f · (r_i − r_j) with f = −45 / (π h⁶) · (h − r)² / r, in 1/m⁵.

    Returns 0 for r below :data:`MIN_PAIR_DISTANCE`: coincident particles have
    no defined direction to push along.
    """
    if r >= h or r < MIN_PAIR_DISTANCE:
        return 0.0
    q = h - r
    return -45.0 / (math.pi * h**6) * q * q / r


@njit(cache=True)
def viscosity(r, h):
    """W_visc = 15 / (2π h³) · (−r³/(2h³) + r²/h² + h/(2r) − 1) for 0 < r < h, in 1/m³."""
    if r >= h or r < MIN_PAIR_DISTANCE:
        return 0.0
    return 15.0 / (2.0 * math.pi * h**3) * (-(r**3) / (2.0 * h**3) + r * r / (h * h) + h / (2.0 * r) - 1.0)


@njit(cache=True)
def viscosity_laplacian(r, h):
    """∇²W_visc = 45 / (π h⁶) · (h − r) for r < h, in 1/m⁵."""
    if r >= h:
        return 0.0
    return 45.0 / (math.pi * h**6) * (h - r)
