"""Body forces (gravity, air drag) and the symplectic Euler step.

Semi-implicit (symplectic) Euler: v ← v + a(x, v) dt, then x ← x + v dt with
the new v. It is first order but symplectic, so the energy of a resting pool
does not drift, and costs a single force evaluation per step.
"""

from __future__ import annotations

import math

from numba import njit, prange


@njit(cache=True)
def airborne_weight(density, airborne_density, bulk_density):
    """Share (0..1) of air drag felt by a particle of density ρ (kg/m³).

    1 up to ``airborne_density`` (drops, a few of them merged, spray), falling
    linearly to 0 at ``bulk_density``: drag acts on drops, not on bulk water.
    """
    if density >= bulk_density:
        return 0.0
    if density <= airborne_density:
        return 1.0
    return (bulk_density - density) / (bulk_density - airborne_density)


@njit(cache=True)
def velocity_step(ax, ay, az, ux, uy, uz, dt, gravity, drag_coefficient, drag_weight, max_speed):
    """One substep's new velocity from the pair accelerations (ax, ay, az) (m/s²), gravity and air drag
    felt at ``drag_weight`` (:func:`airborne_weight`), clamped to ``max_speed``: (ux, uy, uz, |a|).
    One place for this arithmetic, so a drop in free flight (:mod:`free_flight`) moves bit for bit as here."""
    az -= gravity
    speed = math.sqrt(ux * ux + uy * uy + uz * uz)
    drag = drag_coefficient * speed * drag_weight
    ax -= drag * ux
    ay -= drag * uy
    az -= drag * uz
    magnitude = math.sqrt(ax * ax + ay * ay + az * az)
    ux += ax * dt
    uy += ay * dt
    uz += az * dt
    speed = math.sqrt(ux * ux + uy * uy + uz * uz)
    if speed > max_speed:
        scale = max_speed / speed
        ux *= scale
        uy *= scale
        uz *= scale
    return ux, uy, uz, magnitude


@njit(cache=True, parallel=True)
def symplectic_euler(
    positions,
    velocities,
    density,
    pressure_acceleration,
    viscosity_acceleration,
    surface_acceleration,
    n,
    dt,
    gravity,
    terminal_speed,
    airborne_density,
    bulk_density,
    max_speed,
    new_positions,
    acceleration_magnitude,
):
    """Advance velocities in place and write the unconstrained new positions.

    a = a_pressure + a_viscosity + a_surface − g ẑ − w(ρ) g |v| v / v_t²   (quadratic drag: a = 0 at
    |v| = v_t in free fall), v ← v + a dt, clamped to |v| ≤ max_speed, x_new = x + v dt.

    positions, velocities: (3, ≥n) m and m/s; density: (≥n,) kg/m³, the water's share only (walls
    excluded); the three accelerations (3, ≥n) m/s²; dt (s), gravity (m/s²), terminal_speed (m/s),
    airborne_density and bulk_density (kg/m³, see :func:`airborne_weight`), max_speed (m/s). Outputs
    new_positions (3, ≥n) m, and acceleration_magnitude (≥n,) |a| in m/s², for the force time-step limit.
    """
    x, y, z = positions[0], positions[1], positions[2]
    vx, vy, vz = velocities[0], velocities[1], velocities[2]
    x_new, y_new, z_new = new_positions[0], new_positions[1], new_positions[2]
    drag_coefficient = gravity / (terminal_speed * terminal_speed)
    for i in prange(n):
        ax = pressure_acceleration[0, i] + viscosity_acceleration[0, i] + surface_acceleration[0, i]
        ay = pressure_acceleration[1, i] + viscosity_acceleration[1, i] + surface_acceleration[1, i]
        az = pressure_acceleration[2, i] + viscosity_acceleration[2, i] + surface_acceleration[2, i]
        weight = airborne_weight(density[i], airborne_density, bulk_density)
        ux, uy, uz, acceleration_magnitude[i] = velocity_step(
            ax, ay, az, vx[i], vy[i], vz[i], dt, gravity, drag_coefficient, weight, max_speed
        )
        vx[i], vy[i], vz[i] = ux, uy, uz
        x_new[i] = x[i] + ux * dt
        y_new[i] = y[i] + uy * dt
        z_new[i] = z[i] + uz * dt
