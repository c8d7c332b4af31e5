"""Plain-NumPy oracles of the jitted kernels, written for clarity, not speed.

Each function computes what one numba kernel computes, by brute force over
all pairs (or all triangles), with the same equations; the tests run both on
small seeded inputs and compare. Nothing here is used by the simulation.
"""

from __future__ import annotations

import math

import numpy as np

from .collide import BARYCENTRIC_TOLERANCE, PLANE_TOLERANCE
from .triangle_bins import SOLID


def poly6(r2: np.ndarray, h: float) -> np.ndarray:
    """W_poly6 (1/m³) of squared distances r2 (m²)."""
    q = np.maximum(h * h - r2, 0.0)
    return 315.0 / (64.0 * math.pi * h**9) * q**3


def poly6_gradient(d: np.ndarray, h: float) -> np.ndarray:
    """∇W_poly6 (1/m⁴) at offsets d (..., 3) m."""
    r2 = (d**2).sum(-1)
    q = np.maximum(h * h - r2, 0.0)
    return (-945.0 / (32.0 * math.pi * h**9) * q**2)[..., None] * d


def poly6_laplacian(r2: np.ndarray, h: float) -> np.ndarray:
    """∇²W_poly6 (1/m⁵) of squared distances r2 (m²)."""
    inside = r2 < h * h
    return np.where(inside, -945.0 / (32.0 * math.pi * h**9) * (h * h - r2) * (3.0 * h * h - 7.0 * r2), 0.0)


def spiky_gradient(d: np.ndarray, h: float) -> np.ndarray:
    """∇W_spiky (1/m⁴) at offsets d (..., 3) m; zero at d = 0."""
    r = np.linalg.norm(d, axis=-1)
    safe = np.where(r > 0.0, r, 1.0)
    factor = np.where((r < h) & (r > 0.0), -45.0 / (math.pi * h**6) * (h - r) ** 2 / safe, 0.0)
    return factor[..., None] * d


def viscosity_laplacian(r: np.ndarray, h: float) -> np.ndarray:
    """∇²W_visc (1/m⁵) of distances r (m)."""
    return np.where(r < h, 45.0 / (math.pi * h**6) * (h - r), 0.0)


def counting_sort(keys: np.ndarray, n_keys: int) -> tuple[np.ndarray, np.ndarray]:
    """(cell_start (n_keys + 1,), order): a stable sort by key."""
    order = np.argsort(keys, kind="stable")
    cell_start = np.concatenate([[0], np.cumsum(np.bincount(keys, minlength=n_keys))])
    return cell_start, order


def density(positions, boundary_positions, boundary_normals, boundary_mass, h, mass, rest_density, stiffness,
            min_gradient_moment, boundary_depth=0.0):  # fmt: skip
    """(density, pressure, pressure_term, volume, fluid neighbour sets, boundary neighbour sets) by brute force.

    positions (N, 3) m; boundary_positions, boundary_normals (B, 3); boundary_mass (B,) kg; boundary_depth (m):
    how far the boundary particles lie behind their surfaces (b acts on the water side of its surface alone).
    """
    d = positions[:, None, :] - positions[None, :, :]
    r2 = (d**2).sum(-1)
    near = r2 < h * h
    rho = mass * (poly6(r2, h) * near).sum(1)
    db = positions[:, None, :] - boundary_positions[None, :, :]
    rb2 = (db**2).sum(-1)
    facing = (db * boundary_normals[None, :, :]).sum(-1) >= boundary_depth - PLANE_TOLERANCE
    near_b = (rb2 < h * h) & facing
    rho = rho + (boundary_mass[None, :] * poly6(rb2, h) * near_b).sum(1)
    pressure = stiffness * np.maximum(rho - rest_density, 0.0)
    r = np.sqrt(r2)
    rb = np.sqrt(rb2)
    off_diagonal = near & ~np.eye(len(positions), dtype=bool)
    spiky_moment = 45.0 / (math.pi * h**6) / 3.0
    fluid_moment = (np.where(off_diagonal, (h - r) ** 2 * r, 0.0)).sum(1)
    boundary_moment = (np.where(near_b, boundary_mass[None, :] * (h - rb) ** 2 * rb, 0.0)).sum(1)
    moment = spiky_moment * (mass / rho * fluid_moment + boundary_moment / rest_density)
    term = pressure / (rho * rho * np.maximum(moment, min_gradient_moment))
    neighbours = [set(np.flatnonzero(row)) for row in off_diagonal]
    boundary_neighbours = [set(np.flatnonzero(row)) for row in near_b]
    return rho, pressure, term, mass / rho, neighbours, boundary_neighbours


def pair_accelerations(positions, velocities, rho, term, volume, boundary_positions, boundary_mass, boundary_near,
                       rest_density, h, mass, viscosity, wall_viscosity, surface_tension,
                       surface_threshold, boundary_normals=None, adhesion=0.0, reach=0.75):  # fmt: skip
    """(pressure, viscosity, surface) accelerations (N, 3) m/s², by brute force over all pairs.

    boundary_near (N, B) bool: which boundary particles act on which fluid particle. The wall adhesion
    −α Σ_b (m_b/m) A(r) n_b (Akinci 2013's kernel of support a = reach · h, 1 at its peak r = 3a/4) is part of the pressure term.
    """
    n = len(positions)
    d = positions[:, None, :] - positions[None, :, :]
    r2 = (d**2).sum(-1)
    r = np.sqrt(r2)
    near = (r2 < h * h) & ~np.eye(n, dtype=bool)
    grad_spiky = spiky_gradient(d, h) * near[..., None]
    a_pressure = -(mass * (term[:, None] + term[None, :])[..., None] * grad_spiky).sum(1)
    db = positions[:, None, :] - boundary_positions[None, :, :]
    rb2 = (db**2).sum(-1)
    grad_b = spiky_gradient(db, h) * boundary_near[..., None]
    a_pressure -= (boundary_mass[None, :, None] * term[:, None, None] * grad_b).sum(1)
    if adhesion:
        rb = np.sqrt(rb2)
        a = reach * h
        shape = 6.0 * rb - 4.0 * rb2 / a - 2.0 * a
        held = boundary_near & (rb > 0.5 * a) & (shape > 0.0)
        kernel = np.where(held, np.maximum(4.0 * shape / a, 0.0) ** 0.25, 0.0)
        a_pressure -= adhesion * ((boundary_mass[None, :] / mass * kernel)[..., None] * boundary_normals[None]).sum(1)
    lap = viscosity_laplacian(r, h) * near
    dv = velocities[None, :, :] - velocities[:, None, :]
    a_viscosity = viscosity / rho[:, None] * (volume[None, :, None] * lap[..., None] * dv).sum(1)
    wall_lap = viscosity_laplacian(np.sqrt(rb2), h) * boundary_near
    wall_rate = wall_viscosity / rho * (boundary_mass[None, :] / rest_density * wall_lap).sum(1)
    a_viscosity -= wall_rate[:, None] * velocities
    colour_gradient = (volume[None, :, None] * poly6_gradient(d, h) * near[..., None]).sum(1)
    colour_gradient += (
        boundary_mass[None, :, None] / rest_density * poly6_gradient(db, h) * boundary_near[..., None]
    ).sum(1)
    colour_laplacian = volume * poly6_laplacian(np.zeros(n), h)
    colour_laplacian = colour_laplacian + (volume[None, :] * poly6_laplacian(r2, h) * near).sum(1)
    colour_laplacian += (boundary_mass[None, :] / rest_density * poly6_laplacian(rb2, h) * boundary_near).sum(1)
    norm = np.linalg.norm(colour_gradient, axis=1)
    surface = norm > surface_threshold
    scale = np.where(surface, -surface_tension * colour_laplacian / (np.where(surface, norm, 1.0) * rho), 0.0)
    return a_pressure, a_viscosity, scale[:, None] * colour_gradient


def airborne_weight(rho, airborne_density, bulk_density):
    """Share of air drag (1) per particle: 1 up to ``airborne_density``, 0 from ``bulk_density`` up."""
    return np.clip((bulk_density - rho) / (bulk_density - airborne_density), 0.0, 1.0)


def symplectic_euler(positions, velocities, rho, accelerations, dt, gravity, terminal_speed, airborne_density,
                     bulk_density, max_speed):  # fmt: skip
    """(new positions, new velocities, |a|) of one semi-implicit Euler step; accelerations is a sum (N, 3)."""
    a = accelerations.copy()
    a[:, 2] -= gravity
    speed = np.linalg.norm(velocities, axis=1)
    drag = gravity / terminal_speed**2 * speed * airborne_weight(rho, airborne_density, bulk_density)
    a -= drag[:, None] * velocities
    v = velocities + a * dt
    v_speed = np.linalg.norm(v, axis=1)
    v *= np.where(v_speed > max_speed, max_speed / np.maximum(v_speed, 1e-300), 1.0)[:, None]
    return positions + v * dt, v, np.linalg.norm(a, axis=1)


def _crossing(tri: np.ndarray, normal: np.ndarray, sink: bool, p: np.ndarray, q: np.ndarray) -> float:
    """α of the crossing of segment p → q with one triangle (corners (3, 3), unit normal), or inf."""
    d0 = float((p - tri[0]) @ normal)
    d1 = float((q - tri[0]) @ normal)
    if sink:
        if (d0 >= 0.0) == (d1 >= 0.0):
            return math.inf
    elif not (d0 >= -PLANE_TOLERANCE and d1 < 0.0):
        return math.inf
    alpha = min(max(d0 / (d0 - d1), 0.0), 1.0)
    x = p + alpha * (q - p)
    e1, e2, w = tri[1] - tri[0], tri[2] - tri[0], x - tri[0]
    gram = np.array([[e1 @ e1, e1 @ e2], [e1 @ e2, e2 @ e2]])
    u, v = np.linalg.solve(gram, np.array([w @ e1, w @ e2]))
    tol = BARYCENTRIC_TOLERANCE
    return alpha if (u >= -tol and v >= -tol and u + v <= 1.0 + tol) else math.inf


def collide(p0, p1, velocities, dt, triangles, normals, kinds, zone_of, n_sinks, n_zones, bounds_lo, bounds_hi,
            restitution, friction, splash_speed, impact_friction, offset, max_bounces):  # fmt: skip
    """(positions, velocities, status) after resolving each step p0 → p1 against triangles and the ground.

    triangles (M, 3, 3) with unit water-side normals (M, 3); kinds (M,) SOLID or sink index;
    zone_of(x, y) → dense zone index or −1 for solid ground. One particle at a time, every triangle.
    """
    positions = p1.copy()
    v_out = velocities.copy()
    status = np.zeros(len(p0), dtype=np.int32)
    for i in range(len(p0)):
        p, q, v = p0[i].copy(), p1[i].copy(), velocities[i].copy()
        time_left = dt
        result = 0
        for bounce in range(max_bounces + 1):
            best, best_alpha = -2, math.inf
            if p[2] >= -PLANE_TOLERANCE and q[2] < 0.0:
                best, best_alpha = -1, min(max(p[2] / (p[2] - q[2]), 0.0), 1.0)
            for t in range(len(triangles)):
                alpha = _crossing(triangles[t], normals[t], kinds[t] != SOLID, p, q)
                if alpha < best_alpha:
                    best, best_alpha = t, alpha
            if best == -2:
                break
            hit = p + best_alpha * (q - p)
            if best >= 0 and kinds[best] != SOLID:
                result, q = 1 + kinds[best], hit
                break
            if best == -1:
                zone = zone_of(hit[0], hit[1])
                if zone >= 0:
                    result, q = 1 + n_sinks + zone, np.array([hit[0], hit[1], 0.0])
                    break
                normal = np.array([0.0, 0.0, 1.0])
                hit[2] = 0.0
            else:
                normal = normals[best]
            vn = v @ normal
            if vn < 0.0:
                tangential = v - vn * normal
                keep = 1.0 - friction
                excess = -vn - splash_speed
                if excess > 0.0:
                    slide = float(np.linalg.norm(tangential))
                    keep *= (
                        max(1.0 - impact_friction * (1.0 + restitution) * excess / slide, 0.0) if slide > 0.0 else 0.0
                    )
                v = keep * tangential - restitution * vn * normal
            if bounce == max_bounces:
                q = hit + offset * normal
                break
            time_left *= 1.0 - best_alpha
            p, q = hit, hit + v * time_left + offset * normal
        if result == 0 and (np.any(q < bounds_lo) or np.any(q > bounds_hi)):
            result = 1 + n_sinks + n_zones
        positions[i], v_out[i], status[i] = q, v, result
    return positions, v_out, status


def boundary_volumes(points: np.ndarray, normals: np.ndarray, h: float) -> np.ndarray:
    """V_b = 1 / Σ_k W_poly6 over boundary neighbours facing the same way (m³)."""
    r2 = ((points[:, None, :] - points[None, :, :]) ** 2).sum(-1)
    same_way = normals @ normals.T > 0.0
    return 1.0 / (poly6(r2, h) * same_way).sum(1)
