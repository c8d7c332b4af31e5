"""The public API: parameter validation, reproducibility, read-only views, robustness to violent input."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from catchwater_sim.sph import Fluid, SPHParams
from catchwater_sim.sph.scenes import quad, tank_walls

FRAME = 1.0 / 30.0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("spacing", 0.0),
        ("spacing", float("nan")),
        ("support_ratio", 1.0),
        ("stiffness", -1.0),
        ("viscosity", float("inf")),
        ("max_speed", 0.0),
        ("cfl_number", 1.5),
        ("restitution", 1.1),
        ("friction", -0.1),
        ("max_bounces", 0),
        ("max_bounces", 2.0),
        ("airborne_density_ratio", 0.1),
        ("gravity", "9.81"),
    ],
)
def test_bad_params_name_the_field_and_range(field, value):
    with pytest.raises(ValueError, match=rf"SPHParams\.{field} must be"):
        SPHParams(**{field: value})


def test_min_time_step_cannot_exceed_max():
    with pytest.raises(ValueError, match="min_time_step"):
        SPHParams(min_time_step=0.01, max_time_step=0.005)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"bounds_min": (0, 0, 0), "bounds_max": (1, 0, 1)}, "bounds_max must exceed"),
        ({"bounds_max": (1, 1, float("nan"))}, "bounds_max must be 3 finite"),
        ({"capacity": 0}, "capacity must be an int"),
        ({"capacity": 2.5}, "capacity must be an int"),
        ({"seed": -1}, "seed must be an int"),
        ({"bounds_max": (1e4, 1e4, 1e4)}, "grid cells"),
    ],
)
def test_bad_fluid_arguments(kwargs, message):
    args = {"bounds_min": (0, 0, 0), "bounds_max": (1, 1, 1), "capacity": 10, "seed": 0} | kwargs
    with pytest.raises(ValueError, match=message):
        Fluid(SPHParams(), **args)


@pytest.fixture
def fluid():
    return Fluid(SPHParams(), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), capacity=100, seed=0)


def test_bad_surfaces_sinks_and_zones(fluid):
    tri, normals = quad((0, 0, 0.5), (1, 0, 0), (0, 1, 0), (0, 0, 1))
    with pytest.raises(ValueError, match=r"shape \(M, 3, 3\)"):
        fluid.set_surfaces(tri[:, :2], normals)
    with pytest.raises(ValueError, match="normals must have shape"):
        fluid.set_surfaces(tri, normals[:1])
    with pytest.raises(ValueError, match="non-zero"):
        fluid.set_surfaces(tri, np.zeros_like(normals))
    with pytest.raises(ValueError, match="off the triangle's plane"):
        fluid.set_surfaces(tri, np.tile([1.0, 0.0, 0.0], (2, 1)))
    bad = tri.copy()
    bad[0, 0, 0] = np.inf
    with pytest.raises(ValueError, match="finite"):
        fluid.set_surfaces(bad, normals)
    with pytest.raises(ValueError, match="sink_ids must be >= 0"):
        fluid.set_sinks(tri, [0, -1])
    with pytest.raises(ValueError, match="sink_ids must be 2 integers"):
        fluid.set_sinks(tri, [0])
    with pytest.raises(ValueError, match="zone_grid"):
        fluid.set_ground_zones(np.zeros(4, dtype=int), 1.0)
    with pytest.raises(ValueError, match="cell_size"):
        fluid.set_ground_zones(np.zeros((2, 2), dtype=int), 0.0)


def test_bad_emitters_and_particles(fluid):
    with pytest.raises(ValueError, match="exactly one of"):
        fluid.add_box_emitter((0, 0, 0), (1, 1, 1), (0, 0, 0))
    with pytest.raises(ValueError, match="exactly one of"):
        fluid.add_box_emitter((0, 0, 0), (1, 1, 1), (0, 0, 0), particles_per_s=1.0, m3_per_s=1.0)
    with pytest.raises(ValueError, match="particles_per_s must be in"):
        fluid.add_box_emitter((0, 0, 0), (1, 1, 1), (0, 0, 0), particles_per_s=-1.0)
    with pytest.raises(ValueError, match="bounds_min <= low <= high <= bounds_max"):
        fluid.add_box_emitter((0, 0, 0), (2, 1, 1), (0, 0, 0), particles_per_s=1.0)
    with pytest.raises(ValueError, match="velocity"):
        fluid.add_box_emitter((0, 0, 0), (1, 1, 1), (0, 0, -100), particles_per_s=1.0)
    with pytest.raises(ValueError, match="direction must be non-zero"):
        fluid.add_disc_emitter((0.5, 0.5, 0.5), (0, 0, 0), 0.1, 1.0, particles_per_s=1.0)
    with pytest.raises(ValueError, match="inside the bounds"):
        fluid.add_disc_emitter((0.05, 0.5, 0.5), (0, 0, 1), 0.1, 1.0, particles_per_s=1.0)
    with pytest.raises(ValueError, match="speed must be in"):
        fluid.add_disc_emitter((0.5, 0.5, 0.5), (0, 0, 1), 0.1, 99.0, particles_per_s=1.0)
    with pytest.raises(ValueError, match="emitter_id must be one of"):
        fluid.remove_emitter(3)
    with pytest.raises(ValueError, match="inside"):
        fluid.add_particles([[0.5, 0.5, 1.5]], [[0, 0, 0]])
    with pytest.raises(ValueError, match="max_speed"):
        fluid.add_particles([[0.5, 0.5, 0.5]], [[0, 0, 17.0]])
    with pytest.raises(ValueError, match="finite"):
        fluid.add_particles([[0.5, np.nan, 0.5]], [[0, 0, 0]])
    for frame_dt in (0.0, -1.0, float("nan"), 2.0):
        with pytest.raises(ValueError, match="frame_dt must be in"):
            fluid.step_frame(frame_dt)
    assert fluid.ledger.emitted == 0


def test_views_are_read_only(fluid):
    fluid.add_particles([[0.5, 0.5, 0.5]], [[0.0, 0.0, 0.0]])
    for view in (fluid.positions, fluid.velocities, fluid.ids, fluid.densities):
        with pytest.raises(ValueError, match="read-only"):
            view[0] = 0


def run_rain(seed: int, threads: int | None = None, frames: int = 12):
    if threads is not None:
        numba.set_num_threads(threads)
    try:
        fluid = Fluid(SPHParams(), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), capacity=3000, seed=seed)
        fluid.set_surfaces(*tank_walls((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)))
        fluid.add_box_emitter((0.2, 0.2, 0.6), (0.8, 0.8, 0.9), (0.0, 0.0, -2.0), particles_per_s=6000.0)
        for _ in range(frames):
            fluid.step_frame(FRAME)
        order = np.argsort(fluid.ids)
        return fluid.ids[order].copy(), fluid.positions[order].copy(), fluid.velocities[order].copy()
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def test_same_seed_same_run_bit_for_bit():
    first, second = run_rain(3), run_rain(3)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    other = run_rain(4)
    assert not np.array_equal(first[1][:100], other[1][:100])


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two threads")
def test_thread_count_does_not_change_the_result():
    one, two = run_rain(5, threads=1, frames=6), run_rain(5, threads=2, frames=6)
    for a, b in zip(one, two, strict=True):
        np.testing.assert_array_equal(a, b)


def test_violent_input_stays_finite_and_inside():
    """All particles at one point at top speed, in a closed box: no NaN, nothing through the walls."""
    rng = np.random.default_rng(0)
    fluid = Fluid(SPHParams(), (0.0, 0.0, 0.0), (0.5, 0.5, 0.5), capacity=2000, seed=0)
    walls, normals = tank_walls((0.0, 0.0, 0.0), (0.5, 0.5, 0.5))
    lid, lid_normals = quad((0.0, 0.0, 0.5), (0.5, 0.0, 0.0), (0.0, 0.5, 0.0), (0.0, 0.0, -1.0))
    fluid.set_surfaces(np.concatenate([walls, lid]), np.concatenate([normals, lid_normals]))
    count = 2000
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    positions = np.full((count, 3), 0.25) + rng.normal(0.0, 1e-7, (count, 3))
    fluid.add_particles(positions, directions * fluid.params.max_speed)
    for _ in range(10):
        stats = fluid.step_frame(FRAME)
        assert np.all(np.isfinite(fluid.positions)) and np.all(np.isfinite(fluid.velocities))
        assert np.all(fluid.positions >= -1e-9) and np.all(fluid.positions <= 0.5 + 1e-9)
        assert stats.max_speed <= fluid.params.max_speed * (1 + 1e-12)
    assert fluid.count == count and fluid.ledger.imbalance == 0
