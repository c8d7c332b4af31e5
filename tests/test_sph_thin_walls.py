"""A part's wall (0.02 m) is thinner than the depth of its boundary layer (half a spacing, 0.025 m): each
face must act on the water on its own side alone, so that a drop touching either face of a thin wall
feels what a one-sided wall gives it, and rain landing on a pipe rebounds no faster than the restitution
lets it (it used to read both faces' layers, 1.26 ρ0, and be flung off at 1–2 m/s: issue 32)."""

from __future__ import annotations

import numpy as np
import pytest

from catchwater_model import orientation
from catchwater_model.geometry import collision_surfaces
from catchwater_model.parts import WALL_THICKNESS, by_name
from catchwater_model.world import World
from catchwater_sim.sph import Fluid, SPHParams
from catchwater_sim.sph.scenes import quad

PARAMS = SPHParams()
#: A substep short enough that a particle at rest moves by nothing that matters (s).
TINY_STEP = 1.0e-4


def lone_density(triangles, normals, at, bounds_max=(2.0, 2.0, 2.0)) -> float:
    """ρ (kg/m³) that a lone particle at rest at ``at`` reads beside the given solid triangles."""
    fluid = Fluid(PARAMS, (0.0, 0.0, 0.0), bounds_max, capacity=1)
    fluid.set_surfaces(triangles, normals)
    fluid.add_particles(np.array([at], dtype=np.float64), np.zeros((1, 3)))
    fluid.step_frame(TINY_STEP)
    return float(fluid.densities[0])


@pytest.mark.parametrize("gap", [1.0e-5, 0.002, 0.01])
def test_a_drop_touching_either_face_of_a_thin_wall_reads_a_one_sided_wall(gap):
    """Two sheets back to back, a wall of 0.02 m: the density beside each face is that beside the same sheet
    alone (the other face's layer, 5 mm beyond this face, acts only on its own side), and below ρ0, so a
    drop resting on a wall is pushed by no pressure."""
    thickness = WALL_THICKNESS  # the parts' wall at a 1 m cell, thinner than the layer's depth
    assert thickness < 0.5 * PARAMS.spacing
    corner = (0.5, 0.5, 1.0)
    top, top_n = quad(corner, (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), 4, 4)
    low = (corner[0], corner[1], corner[2] - thickness)
    bottom, bottom_n = quad(low, (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0), 4, 4)
    wall, wall_n = np.concatenate([top, bottom]), np.concatenate([top_n, bottom_n])
    above = (1.01, 1.02, corner[2] + gap)
    below = (1.01, 1.02, low[2] - gap)
    alone_above = lone_density(top, top_n, above)
    alone_below = lone_density(bottom, bottom_n, below)
    assert alone_above == pytest.approx(alone_below, rel=1e-9)
    assert alone_above < PARAMS.rest_density
    assert lone_density(wall, wall_n, above) == pytest.approx(alone_above, rel=1e-9)
    assert lone_density(wall, wall_n, below) == pytest.approx(alone_below, rel=1e-9)


def test_rain_landing_on_a_pipe_rebounds_no_faster_than_the_restitution_allows():
    """Drops at the terminal speed onto the top of a level straight (the real part's skins, 16 sections),
    one every 0.12 m along it (more than h apart, so each is alone) and across its top: after the bounce a
    drop rises at most restitution × impact speed (that of a facet normal to the fall; a tilted facet gives
    less), as no wall pressure acts on a lone drop. Both faces' layers pushed them up at 1.3 m/s."""
    world = World((4, 3, 3))
    world.place("straight", (1, 1, 1), orientation.pointing(by_name("straight"), {0: (0, 1, 0)}), owner=1)
    surfaces = collision_surfaces(list(world.parts.values()))
    fluid = Fluid(PARAMS, (0.0, 0.0, 0.0), (4.0, 3.0, 3.0), capacity=64)
    fluid.set_surfaces(surfaces.triangles, surfaces.normals)
    ys = np.arange(1.1, 1.95, 0.12)
    offsets = np.linspace(-0.15, 0.15, len(ys))  # from the axis, m: across the top of the 0.22 m outer skin
    start = np.stack([1.5 + offsets, ys, np.full(len(ys), 1.9)], axis=1)
    speed = PARAMS.terminal_speed
    fluid.add_particles(start, np.tile([0.0, 0.0, -speed], (len(ys), 1)))
    highest = np.full(len(ys), -np.inf)
    landed = np.zeros(len(ys), dtype=bool)
    for _ in range(6):  # 0.1 s: the fall, the bounce and the first hundredths of a second after it
        fluid.step_frame(1.0 / 60.0)
        assert fluid.count == len(ys), f"no drop may pass the wall or leave: {fluid.ledger}"
        order = np.argsort(fluid.ids)
        up = fluid.velocities[order, 2]
        landed |= up > -speed + 1.0
        highest = np.maximum(highest, np.where(landed, up, -np.inf))
    assert landed.all(), "every drop should have landed on the pipe"
    assert highest.max() <= PARAMS.restitution * speed + 1e-6, f"rebounds {np.round(highest, 2)} m/s"
