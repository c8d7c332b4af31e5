"""No particle passes a thin wall, at the largest speed the solver allows, at normal or grazing incidence."""

from __future__ import annotations

import math

import numpy as np
import pytest

from catchwater_sim.sph import Fluid, SPHParams
from catchwater_sim.sph.scenes import cylinder, quad

PARAMS = SPHParams()
SPEED = PARAMS.max_speed  # m/s: velocities are clamped to this, so nothing moves faster
FRAME = 1.0 / 60.0  # s: checked every frame; a particle past a wall would stay past it for many frames
#: Slack (m) beyond the surface that still counts as on it (rounding of hit points).
SLACK = 1e-9


def fire(fluid: Fluid, positions: np.ndarray, directions: np.ndarray) -> None:
    directions = directions / np.linalg.norm(directions, axis=1)[:, None]
    assert fluid.add_particles(positions, SPEED * directions) == len(positions)


def directions_towards(normal: np.ndarray, count: int, min_angle_deg: float, max_angle_deg: float, rng):
    """Unit vectors making an angle in [min, max] degrees with the surface, heading into it (−normal)."""
    normal = np.asarray(normal, dtype=np.float64)
    helper = np.array([0.0, 0.0, 1.0]) if abs(normal[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u)
    w = np.cross(normal, u)
    elevation = np.radians(rng.uniform(min_angle_deg, max_angle_deg, count))
    azimuth = rng.uniform(0.0, 2.0 * math.pi, count)
    tangent = np.cos(azimuth)[:, None] * u + np.sin(azimuth)[:, None] * w
    return np.cos(elevation)[:, None] * tangent - np.sin(elevation)[:, None] * normal


@pytest.mark.parametrize(("incidence", "angles"), [("normal", (60.0, 90.0)), ("grazing", (0.2, 3.0))])
def test_single_sheet_stops_everything(incidence, angles):
    """A one-sided sheet of 800 triangles across the whole world at x = 1 m; 3 000 particles fired at it."""
    rng = np.random.default_rng(7)
    fluid = Fluid(PARAMS, (0.0, 0.0, 0.0), (2.0, 2.0, 2.0), capacity=4000, seed=1)
    sheet, normals = quad((1.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0.0, 0.0, 2.0), (-1.0, 0.0, 0.0), 20, 20)
    fluid.set_surfaces(sheet, normals)
    count = 3000
    gap = rng.uniform(1e-4, 0.3, count) if incidence == "normal" else rng.uniform(1e-6, 0.02, count)
    positions = np.stack([1.0 - gap, rng.uniform(0.3, 1.7, count), rng.uniform(0.3, 1.7, count)], axis=1)
    fire(fluid, positions, directions_towards((-1.0, 0.0, 0.0), count, *angles, rng))
    hits_seen = 0
    for _ in range(30):
        fluid.step_frame(FRAME)
        x = fluid.positions[:, 0]
        assert np.all(x <= 1.0 + SLACK), f"{int(np.sum(x > 1.0 + SLACK))} particles passed the sheet"
        hits_seen = max(hits_seen, int(np.sum(x > 1.0 - 0.01)))
    assert hits_seen > count // 10, "the particles should have reached the sheet"
    assert fluid.ledger.imbalance == 0


@pytest.mark.parametrize("incidence", ["normal", "grazing"])
def test_closed_pipe_wall_stops_everything(incidence):
    """A pipe of radius 0.2 m, wall 0.02 m thick (outer face outward, inner face inward, 24 facets around,
    along the world's whole y extent): particles fired at it from outside stay out, from inside stay in."""
    rng = np.random.default_rng(11)
    inner_radius, outer_radius, facets = 0.2, 0.22, 24
    axis = np.array([1.0, 0.0, 1.0])
    fluid = Fluid(PARAMS, (0.0, 0.0, 0.0), (2.0, 2.0, 2.0), capacity=5000, seed=2)
    outer, outer_normals = cylinder(axis, outer_radius, 2.0, facets, 16, inward=False)
    inner, inner_normals = cylinder(axis, inner_radius, 2.0, facets, 16, inward=True)
    fluid.set_surfaces(np.concatenate([outer, inner]), np.concatenate([outer_normals, inner_normals]))

    count = 2000
    theta = rng.uniform(0.0, 2.0 * math.pi, count)
    radial = np.stack([np.cos(theta), np.zeros(count), np.sin(theta)], axis=1)
    along = np.array([0.0, 1.0, 0.0])
    tangent = np.cross(along, radial)
    y = rng.uniform(0.5, 1.5, count)
    # Facets lie between the inscribed and the circumscribed radius: start clear of both.
    inner_inscribed = inner_radius * math.cos(math.pi / facets)
    if incidence == "normal":
        start_out, start_in = rng.uniform(0.25, 0.5, count), rng.uniform(0.0, 0.17, count)
        aim_out = -radial + 0.3 * rng.normal(size=(count, 3))
        aim_in = radial + 0.3 * rng.normal(size=(count, 3))
    else:
        start_out = outer_radius + rng.uniform(1e-5, 0.01, count)
        start_in = inner_inscribed - rng.uniform(1e-5, 0.01, count)
        slope = np.tan(np.radians(rng.uniform(0.5, 5.0, count)))[:, None]
        aim_out = tangent - slope * radial
        aim_in = tangent + slope * radial
    outside = axis + start_out[:, None] * radial
    inside = axis + start_in[:, None] * radial
    outside[:, 1] = y
    inside[:, 1] = y
    fire(fluid, np.concatenate([outside, inside]), np.concatenate([aim_out, aim_in]))
    starts_outside = np.zeros(fluid.capacity, dtype=bool)
    starts_outside[fluid.ids[:count]] = True

    inscribed = outer_radius * math.cos(math.pi / facets)
    for _ in range(30):
        fluid.step_frame(FRAME)
        offset = fluid.positions - axis
        r = np.hypot(offset[:, 0], offset[:, 2])
        was_out = starts_outside[fluid.ids]
        assert np.all(r[was_out] >= inscribed - SLACK), f"{int(np.sum(r[was_out] < inscribed))} got into the wall"
        assert np.all(r[~was_out] <= inner_radius + SLACK), f"{int(np.sum(r[~was_out] > inner_radius))} got out"
    assert fluid.ledger.imbalance == 0
