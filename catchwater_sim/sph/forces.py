"""Pair forces: pressure, viscosity and the colour field, then colour-field surface tension (Müller 2003).

:func:`pair_forces` visits each pair of the half neighbour list once and adds
equal and opposite shares to both particles, in the four colours of work
units of :mod:`density` (race-free, and independent of the thread count). Forces are
per unit volume in the paper (f_i); here they are divided by ρ_i and stored
as accelerations a_i = f_i / ρ_i, one array per term, so that each can be
checked against its NumPy oracle; the integrator adds them.

The pressure term is the symmetric form of Monaghan (1992), not Müller's
arithmetic mean −Σ m (p_i + p_j)/(2 ρ_j) ∇W: inside the fluid Σ_j V_j ∇W = 0,
so the mean form yields only half of ∇p, and a column at rest would carry
twice the hydrostatic pressure (and a dam break would collapse too slowly).
Both forms give equal and opposite pair forces, so momentum is conserved.
"""

from __future__ import annotations

import math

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
    and colour_laplacian (≥n,) 1/m², for :func:`surface_tension`.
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
    for i in prange(n):
        for d in range(3):
            pressure_acceleration[d, i] = 0.0
            viscosity_acceleration[d, i] = 0.0
            colour_gradient[d, i] = 0.0
        colour_laplacian[i] = volume[i] * self_laplacian
    for colour in range(COLOURS):
        _, unit_first, unit_end, bounds = colour_units(cell_start, nx, ny, nz, colour, n_groups)
        for group in prange(n_groups):
            for unit in range(bounds[group], bounds[group + 1]):
                for i in range(unit_first[unit], unit_end[unit]):
                    xi, yi, zi = x[i], y[i], z[i]
                    vxi, vyi, vzi = vx[i], vy[i], vz[i]
                    term_i = pressure_term[i]
                    volume_i = volume[i]
                    apx = apy = apz = 0.0
                    avx = avy = avz = 0.0
                    cx = cy = cz = 0.0
                    lap = 0.0
                    for k in range(neighbour_count[i]):
                        j = np.uint64(neighbours[i, k])
                        dx = xi - x[j]
                        dy = yi - y[j]
                        dz = zi - z[j]
                        r2 = max(dx * dx + dy * dy + dz * dz, _MIN_R2)
                        inverse_r = 1.0 / math.sqrt(r2)
                        q = h - r2 * inverse_r
                        volume_j = volume[j]
                        # Pressure: −m (P_i + P_j) ∇W_spiky on i, the opposite on j.
                        f = -mass * (term_i + pressure_term[j]) * spiky_gradient * q * q * inverse_r
                        apx += f * dx
                        apy += f * dy
                        apz += f * dz
                        pressure_acceleration[0, j] -= f * dx
                        pressure_acceleration[1, j] -= f * dy
                        pressure_acceleration[2, j] -= f * dz
                        # Viscosity: μ m (v_j − v_i)/(ρ_i ρ_j) ∇²W_visc = μ V_i V_j / m ∇²W (v_j − v_i), symmetric.
                        g = viscosity * volume_i * volume_j / mass * viscosity_laplacian * q
                        ux = g * (vx[j] - vxi)
                        uy = g * (vy[j] - vyi)
                        uz = g * (vz[j] - vzi)
                        avx += ux
                        avy += uy
                        avz += uz
                        viscosity_acceleration[0, j] -= ux
                        viscosity_acceleration[1, j] -= uy
                        viscosity_acceleration[2, j] -= uz
                        # Colour field: ∇W_poly6(r_j − r_i) = −∇W_poly6(r), ∇²W_poly6 is even.
                        w = h2 - r2
                        c = poly6_derivative * w
                        gradient = c * w
                        cx += volume_j * gradient * dx
                        cy += volume_j * gradient * dy
                        cz += volume_j * gradient * dz
                        colour_gradient[0, j] -= volume_i * gradient * dx
                        colour_gradient[1, j] -= volume_i * gradient * dy
                        colour_gradient[2, j] -= volume_i * gradient * dz
                        laplacian = c * (3.0 * h2 - 7.0 * r2)
                        lap += volume_j * laplacian
                        colour_laplacian[j] += volume_i * laplacian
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
                    pressure_acceleration[0, i] += apx - adhesion * hx
                    pressure_acceleration[1, i] += apy - adhesion * hy
                    pressure_acceleration[2, i] += apz - adhesion * hz
                    viscosity_acceleration[0, i] += avx - wall_rate * vxi
                    viscosity_acceleration[1, i] += avy - wall_rate * vyi
                    viscosity_acceleration[2, i] += avz - wall_rate * vzi
                    colour_gradient[0, i] += cx
                    colour_gradient[1, i] += cy
                    colour_gradient[2, i] += cz
                    colour_laplacian[i] += lap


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
