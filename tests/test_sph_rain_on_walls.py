"""Rain on a wet pipe drips from under it; water in contact with a wall still slides and falls (issue 32).

A raindrop that strikes a wall faster than the splash threshold merges with the wall's film and loses
its tangential speed (SPHParams.impact_friction), and the film clings to convex walls through wetting
(SPHParams.wall_adhesion), so rain landing on a horizontal pipe runs round it and leaves from its
underside, within the pipe's own 1 m column, as from a real wet pipe. Before, a drop kept 98 % of its
tangential speed and the pipe threw it 0.4–1.3 m sideways like a billiard ball: half past the column.

What must not change: adhesion is weaker than gravity, so water touching a ceiling falls, and water
resting or flowing on a wall is no impact, so a catcher's funnel still delivers its rain at the rate the
rain falls on it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from catchwater_model import orientation
from catchwater_model.geometry import collision_surfaces
from catchwater_model.parts import by_name
from catchwater_model.world import World, ground_zones
from catchwater_sim.config import MM_PER_H_IN_M_PER_S, SimConfig
from catchwater_sim.sph import Fluid, SPHParams
from catchwater_sim.sph.scenes import quad
from catchwater_sim.water import Water
from catchwater_sim.world_spec import from_world

PARAMS = SPHParams()
FRAME_S = 1.0 / 60.0
#: The pipe's axis (m): a level straight at cell (2, 1, 1) along y.
AXIS_X, AXIS_Z = 2.5, 1.5
#: Ground strips (m) that count landings across x.
STRIP_M = 0.1


pytestmark = pytest.mark.usefixtures("one_numba_thread")


def level_pipe_fluid(capacity: int) -> Fluid:
    world = World((5, 3, 3))
    world.place("straight", (2, 1, 1), orientation.pointing(by_name("straight"), {0: (0, 1, 0)}), owner=1)
    surfaces = collision_surfaces(list(world.parts.values()))
    fluid = Fluid(PARAMS, (0.0, 0.0, 0.0), (5.0, 3.0, 3.0), capacity=capacity)
    fluid.set_surfaces(surfaces.triangles, surfaces.normals)
    strips = int(round(5.0 / STRIP_M))
    rows = int(round(3.0 / STRIP_M))
    fluid.set_ground_zones(np.repeat(np.arange(strips, dtype=np.int32)[:, None], rows, axis=1), STRIP_M)
    return fluid


def test_rain_on_a_level_pipe_lands_under_it():
    """Rain at the terminal speed over the whole top of a level pipe (outer radius 0.22 m, 0.8 m of its
    length) for 3 s: ≥ 90 % of what reaches the ground lands within ±0.5 m of the axis (the pipe's own
    column); a real wet pipe sheds it from its underside, within ±0.3 m."""
    fluid = level_pipe_fluid(4000)
    half = 0.22
    fluid.add_box_emitter(
        (AXIS_X - half, 1.1, 2.6), (AXIS_X + half, 1.9, 2.7), (0.0, 0.0, -PARAMS.terminal_speed), particles_per_s=40
    )
    landed = np.zeros(int(round(5.0 / STRIP_M)))
    for _ in range(int(3.0 / FRAME_S)):
        fluid.step_frame(FRAME_S)
        for strip, count in fluid.take_zone_counts().items():
            landed[strip] += count
    centres = (np.arange(len(landed)) + 0.5) * STRIP_M
    total = landed.sum()
    assert total >= 80, f"too few drops landed: {total}"
    near = landed[np.abs(centres - AXIS_X) < 0.5].sum() / total
    print(f"landed {int(total)}: {near:.1%} within ±0.5 m of the axis; by 0.1 m strip {landed.astype(int).tolist()}")
    assert near >= 0.90, f"only {near:.1%} landed within ±0.5 m of the pipe's axis"


def test_water_touching_a_ceiling_falls_as_freely_as_from_rest():
    """Lone particles just under a horizontal sheet (touching it): adhesion is weaker than gravity, so none
    hangs there; each falls 0.5 m within twice the free-fall time √(2 · 0.5 / g) (the adhesion, fading out
    0.075 m below the sheet, delays it by ~0.1 s)."""
    sheet, normals = quad((0.5, 0.5, 1.5), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0), 4, 4)
    fluid = Fluid(PARAMS, (0.0, 0.0, 0.0), (2.0, 2.0, 2.0), capacity=16)
    fluid.set_surfaces(sheet, normals)
    offsets = np.linspace(0.0, 0.05, 4, endpoint=False)  # over one spacing of the boundary layer's sampling
    start = np.array([[0.7 + 0.15 * k + offsets[k], 0.8 + offsets[k], 1.5 - 1.0e-4] for k in range(4)])
    fluid.add_particles(start, np.zeros((4, 3)))
    limit = 2.0 * math.sqrt(2.0 * 0.5 / PARAMS.gravity)
    for _ in range(int(math.ceil(limit / FRAME_S))):
        fluid.step_frame(FRAME_S)
    drop = 1.5 - fluid.positions[:, 2]
    assert np.all(drop >= 0.5), f"fell only {np.round(drop, 3)} m in {limit:.2f} s"


def test_a_catcher_delivers_the_rain_on_its_rim():
    """Heavy rain for 5 s on a catcher (its 1 m × 1 m rim) over a vertical straight: what its
    funnel passes into the pipes (the catcher's sink) is the rain on the rim, q · 1 m² · (T − fall time −
    the funnel's few tenths of a second), within 10 %: water sliding down the funnel is not held."""
    intensity_mm_h = 100_000.0
    world = World((3, 3, 3))
    world.place("vertical_catcher", (1, 1, 1), 0, owner=1)
    world.place("straight", (1, 1, 0), 0, owner=1)
    spec = from_world(world, ground_zones((3, 3, 3), [1]))
    water = Water(SimConfig(rain_intensity_mm_h=intensity_mm_h, particle_budget=6000), spec)
    water.set_rain(True)
    seconds = 5.0
    for _ in range(int(round(seconds / water.frame_dt))):
        water.step_frame()
    absorbed = sum(water.fluid.ledger.absorbed.values()) * water.particle_volume
    rain = water.rain
    fall = (rain.top_m - 2.0) / rain.speed_m_s  # from the rain's top to the rim at z = 2 m
    expected = intensity_mm_h * MM_PER_H_IN_M_PER_S * 1.0 * (seconds - fall - 0.3)
    print(f"catcher's sink took {absorbed * 1e3:.1f} L, rain on its rim {expected * 1e3:.1f} L")
    assert absorbed == pytest.approx(expected, rel=0.10)
