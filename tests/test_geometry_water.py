"""Water in partly full parts: the paper's partial cylinder against the circular segment, closed bodies, fills."""

import math

import numpy as np
import pytest

from catchwater_model import orientation
from catchwater_model.geometry import GeometryError, level_for_fill, part_mesh, part_water, water_mesh
from catchwater_model.geometry.mesh import component_count, euler_characteristic, is_closed_and_oriented
from catchwater_model.geometry.pipe_water import arm_water
from catchwater_model.geometry.sliced_cylinder import CUT_FLAT, CUT_X
from catchwater_model.parts import CATALOGUE, PIPE_RADIUS

R = PIPE_RADIUS


def segment_area(level: float) -> float:
    """Area of the part of a circle of radius R below a chord at height ``level`` above its centre."""
    depth = level + R
    return R * R * math.acos((R - depth) / R) - (R - depth) * math.sqrt(2 * R * depth - depth * depth)


def polygon_area(n: int) -> float:
    return 0.5 * n * R * R * math.sin(2 * math.pi / n)


def lying_straights():
    """Orientations that lay the straight pipe along a horizontal axis, each with a different side down."""
    out = []
    for o in range(orientation.COUNT):
        if orientation.rotate(o, (0, 0, 1)) == (1, 0, 0):
            out.append(o)
    assert len(out) == 4
    return out


def assert_closed(mesh):
    assert is_closed_and_oriented(mesh)
    assert euler_characteristic(mesh) == 2 * component_count(mesh)
    assert mesh.volume() > 0


@pytest.mark.parametrize("o", lying_straights())
def test_lying_pipe_holds_the_circular_segment_volume(o):
    levels = np.linspace(-R, R, 22)[1:-1]
    assert len(levels) == 20
    for level in levels:
        water = part_water("straight", o, float(level), n=64)
        assert water.volume() == pytest.approx(segment_area(level) * 1.0, rel=0.01)
        # It lies at the bottom of the pipe, up to the level, over the pipe's whole length.
        assert water.vertices[:, 2].min() == pytest.approx(-R)
        assert water.vertices[:, 2].max() == pytest.approx(level)
        assert np.ptp(water.vertices[:, 0]) == pytest.approx(1.0)
        assert_closed(water)


def test_full_and_empty_levels_give_the_whole_bore_and_nothing():
    o = lying_straights()[0]
    full = part_water("straight", o, R, n=64)
    assert full.volume() == pytest.approx(polygon_area(64) * 1.0, rel=1e-12)
    assert part_water("straight", o, R + 0.1, n=64).volume() == pytest.approx(full.volume(), rel=1e-12)
    assert len(part_water("straight", o, -R, n=64)) == 0
    assert len(part_water("straight", o, -0.4, n=64)) == 0


@pytest.mark.parametrize("level", [-0.45, -0.2, -0.01, 0.0, 0.13, 0.37, 0.5])
def test_up_and_down_arms_hold_a_cylinder_of_the_right_height(level):
    n = 32
    area = polygon_area(n)
    # Arm pointing down (world-down is the arm's −Y): water from the mouth at −0.5 up to the level or the cut (y = 0).
    down = arm_water(R, CUT_FLAT, n, (0, -1, 0), level)
    top = min(level, 0.0)
    assert down.volume() == pytest.approx(area * (top + 0.5), rel=1e-9)
    assert down.vertices[:, 1].min() == pytest.approx(-0.5) and down.vertices[:, 1].max() == pytest.approx(top)
    assert_closed(down)
    # Arm pointing up (world-down is +Y): the arm spans heights 0..0.5 (height = −y); water from 0 up to the level.
    up = arm_water(R, CUT_FLAT, n, (0, 1, 0), level)
    height = min(max(level, 0.0), 0.5)
    if height == 0.0:
        assert len(up) == 0
    else:
        assert up.volume() == pytest.approx(area * height, rel=1e-9)
        assert -up.vertices[:, 1].max() == pytest.approx(0.0, abs=1e-12)
        assert -up.vertices[:, 1].min() == pytest.approx(height)
        assert_closed(up)


def test_sliced_arm_lying_down_holds_the_segment_whatever_side_is_down():
    # A diagonally cut arm (y ≤ x) on its side: ∫ over the wetted segment of (x + ½) dA, x being sideways or vertical.
    n = 64
    level = 0.05
    for down in [(1, 0, 0), (-1, 0, 0), (0, 0, 1), (0, 0, -1)]:
        water = arm_water(R, CUT_X, n, down, level)
        assert_closed(water)
        area = segment_area(level)
        # Centroid of the segment along "down" lies at depth 4R sin³a / (3(2a − sin 2a)) below the centre.
        a = math.acos(-level / R)
        depth = 4 * R * math.sin(a) ** 3 / (3 * (2 * a - math.sin(2 * a)))
        x_centroid = depth * down[0]
        assert water.volume() == pytest.approx(area * (0.5 + x_centroid), rel=0.01)


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_part_water_is_closed_monotone_and_fills_the_bore(name):
    bore = part_mesh(name, 16).bore.volume()
    for o in (
        0,
        orientation.quarter_turn(0),
        orientation.quarter_turn(1, 2),
        orientation.compose(orientation.quarter_turn(0), orientation.quarter_turn(2)),
    ):
        volumes = []
        for level in np.linspace(-0.55, 0.55, 12):
            water = part_water(name, o, float(level), n=16)
            volumes.append(water.volume() if len(water) else 0.0)
            if len(water):
                assert_closed(water)
                assert water.vertices[:, 2].max() <= level + 1e-9
        assert np.all(np.diff(volumes) >= -1e-12)
        assert volumes[-1] == pytest.approx(bore, rel=1e-9)


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_water_surface_is_flat_and_faces_up(name):
    o = orientation.quarter_turn(0)
    level = level_for_fill(name, o, 0.4, n=16)
    water = part_water(name, o, level, n=16)
    corners = water.corners()
    on_surface = np.all(np.abs(corners[..., 2] - level) < 1e-9, axis=1)
    assert on_surface.any()
    normals = water.normals()[on_surface]
    big = (
        np.linalg.norm(
            np.cross(corners[on_surface, 1] - corners[on_surface, 0], corners[on_surface, 2] - corners[on_surface, 0]),
            axis=1,
        )
        > 1e-12
    )
    assert np.allclose(normals[big], (0.0, 0.0, 1.0), atol=1e-9)


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_fill_is_the_fraction_of_the_bore_volume(name):
    bore = part_mesh(name, 16).bore.volume()
    for o in (0, 5, 13, 22):
        assert len(water_mesh(name, o, 0.0, n=16)) == 0
        assert water_mesh(name, o, 1.0, n=16).volume() == pytest.approx(bore, rel=1e-9)
        for fill in (0.05, 0.2, 0.5, 0.8, 0.95):
            assert water_mesh(name, o, fill, n=16).volume() == pytest.approx(fill * bore, rel=0.01)


def test_water_mesh_is_placed_in_the_world_cell():
    o = lying_straights()[1]
    cell, size = (3, 1, 2), 0.5
    water = water_mesh("straight", o, 0.5, cell=cell, cell_size=size)
    centre = (np.array(cell) + 0.5) * size
    assert water.vertices.min(axis=0) == pytest.approx(centre + size * np.array([-0.5, -R, -R]))
    # Half full by volume is half way up, by symmetry (to the fill inversion's accuracy, well under a millimetre).
    assert water.vertices[:, 2].max() == pytest.approx(centre[2], abs=1e-3 * size)
    assert water.volume() == pytest.approx(0.5 * polygon_area(32) * size**3, rel=0.01)


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan"), "full", None])
def test_bad_fill_is_rejected(bad):
    with pytest.raises(GeometryError, match="fill"):
        water_mesh("tee", 0, bad)


def test_bad_level_and_orientation_are_rejected():
    with pytest.raises(GeometryError, match="level"):
        part_water("tee", 0, float("inf"))
    with pytest.raises(orientation.InvalidOrientation):
        water_mesh("tee", -1, 0.5)
