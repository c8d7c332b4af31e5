"""Pair forces: pressure, viscosity and the colour field, then colour-field surface tension (Müller 2003).

:func:`pair_forces` visits each pair of the half neighbour list once and adds
equal and opposite shares to both particles, in the four colours of work
units of :mod:`density` (race-free, and independent of the thread count). Forces are
per unit volume in the paper (f_i); here they are divided by ρ_i and stored
as accelerations a_i = f_i / ρ_i, one array per term, so that each can be
checked against its NumPy oracle; the integrator adds them. Inside the pass
the pair loop reads and adds to packed rows per particle (:class:`PackedPairs`),
copied in and out once: the pass is bound by its memory traffic, not its
arithmetic.

The pressure term is the symmetric form of Monaghan (1992), not Müller's
arithmetic mean −Σ m (p_i + p_j)/(2 ρ_j) ∇W: inside the fluid Σ_j V_j ∇W = 0,
so the mean form yields only half of ∇p, and a column at rest would carry
twice the hydrostatic pressure (and a dam break would collapse too slowly).
Both forms give equal and opposite pair forces, so momentum is conserved.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .density import COLOURS, colour_units
from .kernels import FASTMATH

#: Σ_b (m_b / m) A(|r_i − r_b|) n_b · n (1) for a lone particle touching a flat wall, averaged over its
#: position along the wall (3.2–6.1 with it, as the boundary layer is sampled a spacing apart); measured
#: at h = 2 spacings. SPHParams.wall_adhesion / ADHESION_AT_CONTACT is the ``adhesion`` of pair_forces.
ADHESION_AT_CONTACT = 4.7
#: Support a of the adhesion kernel over h (1): 3h/4 reaches 0.05 m off the surface (the layer lies 0.025 m
#: behind it), so that wetting acts on water touching a wall; with a = h it reached 0.075 m and pulled
#: rain falling past a catcher's outer wall onto it (and under it, into a catcher below).
ADHESION_REACH = 0.75
#: What the force pass reads of a neighbour j, packed per particle (:class:`PackedPairs`).
_X, _Y, _Z, _VX, _VY, _VZ, _TERM, _VOLUME = range(8)
PACKED_INPUTS = 8
#: What it adds to j: pressure and viscosity accelerations, colour gradient (3 each), colour Laplacian.
_PRESSURE, _VISCOSITY, _GRADIENT, _LAPLACIAN = 0, 3, 6, 9
PACKED_SUMS = 10


class PackedPairs(NamedTuple):
    """The force pass's work arrays: per particle, what the pair loop reads of j in one row (one cache line)
    and what it adds to j in another, instead of eight and ten arrays touched per pair (SoA); the pass is
    bound by those reads and writes, and the packed rows make it 1.16-1.29x faster with the same sums in the
    same order (the same bits)."""

    inputs: np.ndarray  # (≥n, PACKED_INPUTS) float64
    sums: np.ndarray  # (≥n, PACKED_SUMS) float64


def packed_pairs(capacity: int) -> PackedPairs:
    """Work arrays for :func:`pair_forces` of up to ``capacity`` particles."""
    return PackedPairs(np.zeros((capacity, PACKED_INPUTS)), np.zeros((capacity, PACKED_SUMS)))


#: r² (m²) below which a pair has no direction: the pair gets no pressure push and no colour gradient
#: (both vanish or are undefined there) instead of a NaN.
_MIN_R2 = 1.0e-18


@njit(cache=True, parallel=True, fastmath=set(FASTMATH))
def pair_forces(
    positions,
    velocities,
    density,
    pressure_term,
    volume,
    n,
    h,
    mass,
    rest_density,
    viscosity,
    wall_viscosity,
    adhesion,
    grid,
    n_groups,
    boundary,
    lists,
    pressure_acceleration,
    viscosity_acceleration,
    colour_gradient,
    colour_laplacian,
    work,
):
    """Accelerations (m/s²) of particle i from its neighbours j and boundary particles b, r = r_i − r_j:

    pressure   a_i = −Σ_j m (P_i + P_j) ∇W_spiky(r)                 (P = p/(ρ² κ), see density_and_pressure)
                     −Σ_b m_b P_i ∇W_spiky(r_i − r_b)               (walls, see :mod:`boundary`)
    viscosity  a_i =  μ Σ_j m (v_j − v_i) / (ρ_i ρ_j) ∇²W_visc(r)
                     −μ_w Σ_b m_b v_i / (ρ_i ρ0) ∇²W_visc(r_i − r_b)  (walls at rest: wall friction)
    adhesion   a_i −= α Σ_b (m_b / m) A(|r_i − r_b|) n_b,  A(r) = (4 (6 r − 4 r²/a − 2 a) / a)^¼ for a/2 < r ≤ a,
               a = ADHESION_REACH · h (Akinci et al. 2013's adhesion kernel, scaled to 1 at its peak r =
               3a/4), toward the surface b stands for (n_b its water-side normal)
    colour     ∇c_i = Σ_j m/ρ_j ∇W_poly6(r) + Σ_b m_b/ρ0 ∇W_poly6,   ∇²c_i likewise with ∇²W_poly6 and the
               self term m/ρ_i ∇²W_poly6(0); walls count as filled, so water touching a wall is not taken
               for a free surface.

    positions, velocities: (3, ≥n) m and m/s sorted by grid key; density ρ (kg/m³), pressure_term P
    (Pa·m⁶/kg²), volume m/ρ (m³): (≥n,); h (m), mass (kg), rest_density ρ0 (kg/m³), viscosity μ and
    wall_viscosity μ_w (Pa·s), adhesion α (m/s²: SPHParams.wall_adhesion / ADHESION_AT_CONTACT). grid,
    n_groups, boundary and lists (every count within its list's width):
    as :func:`density.density_sums` left them.
    Outputs: pressure_acceleration, viscosity_acceleration (3, ≥n) m/s²; colour_gradient (3, ≥n) 1/m
    and colour_laplacian (≥n,) 1/m², for :func:`surface_tension`. work: a :class:`PackedPairs` of ≥ n rows.
    """
    x, y, z = positions[0], positions[1], positions[2]
    vx, vy, vz = velocities[0], velocities[1], velocities[2]
    cell_start, dims = grid.cell_start, grid.dims
    bx, by, bz = boundary.positions[0], boundary.positions[1], boundary.positions[2]
    bnx, bny, bnz = boundary.normals[0], boundary.normals[1], boundary.normals[2]
    boundary_mass = boundary.masses
    neighbours, neighbour_count = lists.fluid, lists.fluid_count
    boundary_neighbours, boundary_count = lists.boundary, lists.boundary_count
    nx, ny, nz = dims[0], dims[1], dims[2]
    h2 = h * h
    spiky_gradient = -45.0 / (math.pi * h**6)  # ∇W_spiky = spiky_gradient (h − r)² r̂
    viscosity_laplacian = 45.0 / (math.pi * h**6)  # ∇²W_visc = viscosity_laplacian (h − r)
    poly6_derivative = -945.0 / (32.0 * math.pi * h**9)  # ∇W_poly6 = poly6_derivative (h² − r²)² r
    self_laplacian = poly6_derivative * h2 * 3.0 * h2  # ∇²W_poly6 at r = 0
    reach = ADHESION_REACH * h  # support of the adhesion kernel (m)
    packed, acc = work.inputs, work.sums
    for i in prange(n):
        packed[i, _X], packed[i, _Y], packed[i, _Z] = x[i], y[i], z[i]
        packed[i, _VX], packed[i, _VY], packed[i, _VZ] = vx[i], vy[i], vz[i]
        packed[i, _TERM], packed[i, _VOLUME] = pressure_term[i], volume[i]
        for d in range(_LAPLACIAN):
            acc[i, d] = 0.0
        acc[i, _LAPLACIAN] = volume[i] * self_laplacian
    for colour in range(COLOURS):
        _, unit_first, unit_end, bounds = colour_units(cell_start, nx, ny, nz, colour, n_groups)
        for group in prange(n_groups):
            for unit in range(bounds[group], bounds[group + 1]):
                for i in range(unit_first[unit], unit_end[unit]):
                    xi, yi, zi = packed[i, _X], packed[i, _Y], packed[i, _Z]
                    vxi, vyi, vzi = packed[i, _VX], packed[i, _VY], packed[i, _VZ]
                    term_i = packed[i, _TERM]
                    volume_i = packed[i, _VOLUME]
                    apx = apy = apz = 0.0
                    avx = avy = avz = 0.0
                    cx = cy = cz = 0.0
                    lap = 0.0
                    for k in range(neighbour_count[i]):
                        j = np.uint64(neighbours[i, k])
                        dx = xi - packed[j, _X]
                        dy = yi - packed[j, _Y]
                        dz = zi - packed[j, _Z]
                        r2 = max(dx * dx + dy * dy + dz * dz, _MIN_R2)
                        inverse_r = 1.0 / math.sqrt(r2)
                        q = h - r2 * inverse_r
                        volume_j = packed[j, _VOLUME]
                        # Pressure: −m (P_i + P_j) ∇W_spiky on i, the opposite on j.
                        f = -mass * (term_i + packed[j, _TERM]) * spiky_gradient * q * q * inverse_r
                        apx += f * dx
                        apy += f * dy
                        apz += f * dz
                        acc[j, _PRESSURE] -= f * dx
                        acc[j, _PRESSURE + 1] -= f * dy
                        acc[j, _PRESSURE + 2] -= f * dz
                        # Viscosity: μ m (v_j − v_i)/(ρ_i ρ_j) ∇²W_visc = μ V_i V_j / m ∇²W (v_j − v_i), symmetric.
                        g = viscosity * volume_i * volume_j / mass * viscosity_laplacian * q
                        ux = g * (packed[j, _VX] - vxi)
                        uy = g * (packed[j, _VY] - vyi)
                        uz = g * (packed[j, _VZ] - vzi)
                        avx += ux
                        avy += uy
                        avz += uz
                        acc[j, _VISCOSITY] -= ux
                        acc[j, _VISCOSITY + 1] -= uy
                        acc[j, _VISCOSITY + 2] -= uz
                        # Colour field: ∇W_poly6(r_j − r_i) = −∇W_poly6(r), ∇²W_poly6 is even.
                        w = h2 - r2
                        c = poly6_derivative * w
                        gradient = c * w
                        cx += volume_j * gradient * dx
                        cy += volume_j * gradient * dy
                        cz += volume_j * gradient * dz
                        acc[j, _GRADIENT] -= volume_i * gradient * dx
                        acc[j, _GRADIENT + 1] -= volume_i * gradient * dy
                        acc[j, _GRADIENT + 2] -= volume_i * gradient * dz
                        laplacian = c * (3.0 * h2 - 7.0 * r2)
                        lap += volume_j * laplacian
                        acc[j, _LAPLACIAN] += volume_i * laplacian
                    wall_drag = 0.0
                    hx = hy = hz = 0.0
                    for k in range(boundary_count[i]):
                        b = np.uint64(boundary_neighbours[i, k])
                        dx = xi - bx[b]
                        dy = yi - by[b]
                        dz = zi - bz[b]
                        r2 = max(dx * dx + dy * dy + dz * dz, _MIN_R2)
                        inverse_r = 1.0 / math.sqrt(r2)
                        q = h - r2 * inverse_r
                        f = -boundary_mass[b] * term_i * spiky_gradient * q * q * inverse_r
                        apx += f * dx
                        apy += f * dy
                        apz += f * dz
                        volume_b = boundary_mass[b] / rest_density
                        wall_drag += volume_b * viscosity_laplacian * q
                        w = h2 - r2
                        c = poly6_derivative * w
                        cx += volume_b * c * w * dx
                        cy += volume_b * c * w * dy
                        cz += volume_b * c * w * dz
                        lap += volume_b * c * (3.0 * h2 - 7.0 * r2)
                        r = r2 * inverse_r
                        shape = 6.0 * r - 4.0 * r2 / reach - 2.0 * reach
                        if r > 0.5 * reach and shape > 0.0:
                            hold = boundary_mass[b] / mass * math.sqrt(math.sqrt(4.0 * shape / reach))
                            hx += hold * bnx[b]
                            hy += hold * bny[b]
                            hz += hold * bnz[b]
                    wall_rate = wall_viscosity * wall_drag / density[i]
                    acc[i, _PRESSURE] += apx - adhesion * hx
                    acc[i, _PRESSURE + 1] += apy - adhesion * hy
                    acc[i, _PRESSURE + 2] += apz - adhesion * hz
                    acc[i, _VISCOSITY] += avx - wall_rate * vxi
                    acc[i, _VISCOSITY + 1] += avy - wall_rate * vyi
                    acc[i, _VISCOSITY + 2] += avz - wall_rate * vzi
                    acc[i, _GRADIENT] += cx
                    acc[i, _GRADIENT + 1] += cy
                    acc[i, _GRADIENT + 2] += cz
                    acc[i, _LAPLACIAN] += lap
    for i in prange(n):
        for d in range(3):
            pressure_acceleration[d, i] = acc[i, _PRESSURE + d]
            viscosity_acceleration[d, i] = acc[i, _VISCOSITY + d]
            colour_gradient[d, i] = acc[i, _GRADIENT + d]
        colour_laplacian[i] = acc[i, _LAPLACIAN]


@njit(cache=True, parallel=True)
def surface_tension(colour_gradient, colour_laplacian, density, n, tension, threshold, surface_acceleration):
    """a_i = −σ ∇²c_i n̂_i / ρ_i where |∇c_i| > threshold, else 0 (m/s²), n̂ = ∇c / |∇c| (Müller 2003 §4.4).

    colour_gradient (3, ≥n) 1/m, colour_laplacian (≥n,) 1/m², density (≥n,) kg/m³, tension σ (N/m),
    threshold (1/m): inside the fluid ∇c is noise and its direction meaningless. Output (3, ≥n) m/s².
    """
    for i in prange(n):
        gx, gy, gz = colour_gradient[0, i], colour_gradient[1, i], colour_gradient[2, i]
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        s = 0.0
        if norm > threshold and norm > 0.0:
            s = -tension * colour_laplacian[i] / (norm * density[i])
        surface_acceleration[0, i] = s * gx
        surface_acceleration[1, i] = s * gy
        surface_acceleration[2, i] = s * gz
