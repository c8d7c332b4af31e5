"""Drops in free flight (catchwater_sim.sph.free_flight) against physics and against the full solver.

A drop alone in the air follows the fall of a body under gravity and quadratic air drag (closed form for a
vertical fall, a fine Runge-Kutta solution of the same law for a slanted one), and the drops the solver
takes out of the substeps move exactly as the full solver moves them (``free_flight=False``); a drop that
falls into a pool joins it as before.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from catchwater_sim.sph import Fluid, SPHParams
from catchwater_sim.sph.scenes import tank_walls

FRAME = 1.0 / 30.0
PARAMS = SPHParams()
#: Symplectic Euler is first order: over 0.5 s at the 4 ms substep a drop near its terminal speed (|a| ≲ 1.2
#: m/s²) is off the exact path by about ½ |a| dt t ≈ 1.2 mm; the bound allows twice that.
PATH_TOLERANCE_M = 2.5e-3


def _vertical_fall(z0: float, v0: float, t: np.ndarray) -> np.ndarray:
    """Height of a body falling from z0 at speed v0 (down, m/s) under g and drag g (v / v_t)² (closed form)."""
    g, vt = PARAMS.gravity, PARAMS.terminal_speed
    a0 = math.atanh(v0 / vt)
    return z0 - (vt * vt / g) * (np.log(np.cosh(g * t / vt + a0)) - math.log(math.cosh(a0)))


def _rk4_fall(x0, v0, t_end: float, steps: int = 20_000) -> np.ndarray:
    """The same law in 3-D, dv/dt = −g ẑ − (g / v_t²) |v| v, integrated by RK4 at t_end / steps."""
    g, k = PARAMS.gravity, PARAMS.gravity / PARAMS.terminal_speed**2

    def rate(state):
        v = state[3:]
        return np.concatenate([v, -k * np.linalg.norm(v) * v - np.array([0.0, 0.0, g])])

    state = np.concatenate([np.asarray(x0, float), np.asarray(v0, float)])
    h = t_end / steps
    for _ in range(steps):
        k1 = rate(state)
        k2 = rate(state + 0.5 * h * k1)
        k3 = rate(state + 0.5 * h * k2)
        k4 = rate(state + h * k3)
        state = state + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return state[:3]


def _air(free_flight: bool = True, size=(2.0, 2.0, 6.0), capacity: int = 4000, seed: int = 0) -> Fluid:
    """Open air over solid ground: nothing for a drop to meet until it lands."""
    return Fluid(PARAMS, (0.0, 0.0, 0.0), size, capacity=capacity, seed=seed, free_flight=free_flight)


def test_a_lone_drop_falls_as_the_drag_law_says_and_flies_free():
    fluid = _air()
    z0, v0 = 5.5, 8.5  # a little slower than terminal (9 m/s): it still speeds up
    fluid.add_particles([[1.0, 1.0, z0]], [[0.0, 0.0, -v0]])
    frames = 15
    heights, free = [], []
    for _ in range(frames):
        free.append(fluid.step_frame(FRAME).free)
        heights.append(fluid.positions[0, 2])
    t = FRAME * np.arange(1, frames + 1)
    error = np.abs(np.array(heights) - _vertical_fall(z0, v0, t))
    print(f"vertical fall over {t[-1]:.2f} s: worst error {error.max() * 1e3:.2f} mm")
    assert error.max() < PATH_TOLERANCE_M
    assert free == [1] * frames  # the whole fall outside the substeps' passes


def test_a_slanted_drop_follows_the_3d_drag_law():
    fluid = _air()
    x0, v0 = (0.5, 0.6, 5.5), (0.45, 0.3, -8.8)
    fluid.add_particles([x0], [v0])
    frames = 15
    stats = [fluid.step_frame(FRAME) for _ in range(frames)]
    exact = _rk4_fall(x0, v0, frames * FRAME)
    error = float(np.linalg.norm(fluid.positions[0] - exact))
    print(f"slanted fall: {error * 1e3:.2f} mm from the RK4 solution after {frames * FRAME:.2f} s")
    assert error < PATH_TOLERANCE_M
    assert all(s.free == 1 for s in stats)


def _rain(fluid: Fluid, count: int, rng: np.random.Generator, size) -> None:
    positions = rng.uniform((0.1, 0.1, 3.0), (size[0] - 0.1, size[1] - 0.1, size[2] - 0.1), (count, 3))
    velocities = np.zeros((count, 3))
    velocities[:, 2] = -PARAMS.terminal_speed
    fluid.add_particles(positions, velocities)


def _by_id(fluid: Fluid):
    order = np.argsort(fluid.ids)
    return fluid.ids[order].copy(), fluid.positions[order].copy(), fluid.velocities[order].copy()


def test_rain_in_free_flight_is_the_full_solvers_rain_bit_for_bit():
    """Drops far apart and drops too close to fly free, falling onto solid ground and splashing: every
    particle where the full solver puts it, to the last bit, every frame."""
    size = (2.0, 2.0, 6.0)
    runs = []
    for free_flight in (True, False):
        fluid = _air(free_flight, size)
        rng = np.random.default_rng(7)
        _rain(fluid, 400, rng, size)
        frames, free = [], []
        for _ in range(24):
            free.append(fluid.step_frame(FRAME).free)
            frames.append(_by_id(fluid))
        runs.append((frames, free, fluid.ledger))
    (with_free, free_counts, ledger), (full, no_free, full_ledger) = runs
    assert no_free == [0] * 24
    assert max(free_counts) > 300, free_counts  # most of the rain flew free
    assert min(free_counts[-4:]) < max(free_counts)  # and the splash on the ground was back in the substeps
    for a, b in zip(with_free, full, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
    assert ledger == full_ledger


def test_rain_landing_on_zones_lands_in_free_flight_as_the_full_solver_delivers_it():
    """Ground of two delivering zones and a solid strip: drops landing on a zone are delivered in the frame
    and to the zone the full solver delivers them to, every frame, and they land from free flight; the
    positions of every drop still in the air match to the bit."""
    size = (2.0, 2.0, 6.0)
    zones = np.full((4, 4), 7)  # cells of 0.5 m: zone 7 at x < 1 m, zone 9 beyond, a solid strip across both
    zones[2:, :] = 9
    zones[:, 1] = -1
    runs = []
    for free_flight in (True, False):
        fluid = _air(free_flight, size)
        fluid.set_ground_zones(zones, 0.5)
        rng = np.random.default_rng(11)
        _rain(fluid, 400, rng, size)
        frames, ledgers, free = [], [], []
        for _ in range(24):
            free.append(fluid.step_frame(FRAME).free)
            frames.append(_by_id(fluid))
            ledgers.append(fluid.ledger)
        runs.append((frames, ledgers, free))
    (with_free, ledgers, free), (full, full_ledgers, _) = runs
    assert ledgers == full_ledgers
    assert ledgers[-1].delivered[7] > 50 and ledgers[-1].delivered[9] > 20  # most of the rain landed
    for a, b in zip(with_free, full, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def test_a_lone_drop_lands_on_a_zone_from_free_flight_in_the_frame_the_full_solver_delivers_it():
    frames = {}
    for free_flight in (True, False):
        fluid = _air(free_flight)
        fluid.set_ground_zones(np.full((2, 2), 3), 1.0)
        fluid.add_particles([[1.3, 0.7, 2.0]], [[0.0, 0.0, -PARAMS.terminal_speed]])
        stats = []
        while fluid.count:
            stats.append(fluid.step_frame(FRAME))
        frames[free_flight] = stats
        assert fluid.ledger.delivered == {3: 1}
    assert len(frames[True]) == len(frames[False]) == math.ceil(2.0 / PARAMS.terminal_speed / FRAME)
    assert [s.free for s in frames[True]] == [1] * len(frames[True])  # the landing frame too: never in the SPH


def _pool(free_flight: bool) -> Fluid:
    """A block of water at rest in a 1 m square tank, and a column of drops falling into it at the rain's speed."""
    size = (1.0, 1.0, 3.0)
    fluid = Fluid(PARAMS, (0.0, 0.0, 0.0), size, capacity=4000, seed=0, free_flight=free_flight)
    fluid.set_surfaces(*tank_walls((0.0, 0.0, 0.0), size))
    s = PARAMS.spacing
    xs = (np.arange(round(1.0 / s)) + 0.5) * s
    zs = (np.arange(4) + 0.5) * s
    gx, gy, gz = np.meshgrid(xs, xs, zs, indexing="ij")
    block = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    fluid.add_particles(block, np.zeros_like(block))
    for _ in range(6):  # the lattice settles a little
        fluid.step_frame(FRAME)
    drops = np.array([[0.5, 0.5, 1.2 + 0.15 * k] for k in range(10)])
    velocities = np.zeros_like(drops)
    velocities[:, 2] = -PARAMS.terminal_speed
    fluid.add_particles(drops, velocities)
    return fluid


def test_a_drop_falling_into_a_pool_joins_it_as_in_the_full_solver():
    runs = {}
    for free_flight in (True, False):
        fluid = _pool(free_flight)
        free, energy, height, drops = [], [], [], []
        for _ in range(20):
            free.append(fluid.step_frame(FRAME).free)
            ids, pos, vel = _by_id(fluid)
            energy.append(0.5 * PARAMS.particle_mass * float((vel * vel).sum()))
            height.append(float(pos[:, 2].mean()))
            drops.append(pos[-10:].copy())
        runs[free_flight] = (free, np.array(energy), np.array(height), drops, fluid.ledger)
    free, energy, height, drops, ledger = runs[True]
    _, full_energy, full_height, full_drops, full_ledger = runs[False]
    assert free[0] >= 8 and free[-1] == 0  # the column flew free, then joined the pool
    # Until they meet the pool, the drops are where the full solver has them, to the bit.
    for frame in range(3):
        np.testing.assert_array_equal(drops[frame], full_drops[frame])
    # Then the pool with them: the same to rounding (the summing order of a few pairs differs).
    print(
        f"after the drops: mean height {height[-1]:.6f} vs {full_height[-1]:.6f} m, kinetic energy"
        f" {energy.max():.4f} vs {full_energy.max():.4f} J at most"
    )
    assert np.max(np.abs(height - full_height)) < 1e-4
    assert np.max(np.abs(energy - full_energy)) < 0.02 * full_energy.max()
    assert ledger == full_ledger


@pytest.mark.parametrize("free_flight", [True, False])
def test_a_drop_over_a_wall_is_not_taken_free_through_it(free_flight):
    """A drop falling onto a sheet stops on it with free flight as without: the plan sees the wall ahead."""
    size = (1.0, 1.0, 3.0)
    fluid = Fluid(PARAMS, (0.0, 0.0, 0.0), size, capacity=10, seed=0, free_flight=free_flight)
    sheet = np.array(
        [[[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0]], [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.0, 1.0, 1.0]]]
    )
    fluid.set_surfaces(sheet, np.tile([0.0, 0.0, 1.0], (2, 1)))
    fluid.add_particles([[0.5, 0.5, 2.5]], [[0.0, 0.0, -PARAMS.terminal_speed]])
    for _ in range(30):
        fluid.step_frame(FRAME)
    assert fluid.count == 1 and fluid.positions[0, 2] >= 1.0
