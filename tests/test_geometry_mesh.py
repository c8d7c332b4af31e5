"""The mesh checks themselves, on meshes small enough to verify by hand."""

import numpy as np
import pytest

from catchwater_model.geometry.mesh import (
    GeometryError,
    Mesh,
    boundary_edges,
    component_count,
    concat,
    euler_characteristic,
    is_closed_and_oriented,
    weld,
)

CUBE_VERTICES = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
# Two triangles per face, anticlockwise seen from outside (vertex index = 4x + 2y + z).
CUBE_TRIANGLES = np.array(
    [
        [0, 1, 3], [0, 3, 2],  # x = 0
        [4, 6, 7], [4, 7, 5],  # x = 1
        [0, 4, 5], [0, 5, 1],  # y = 0
        [2, 3, 7], [2, 7, 6],  # y = 1
        [0, 2, 6], [0, 6, 4],  # z = 0
        [1, 5, 7], [1, 7, 3],  # z = 1
    ]
)  # fmt: skip


def cube() -> Mesh:
    return Mesh(CUBE_VERTICES, CUBE_TRIANGLES)


def test_unit_cube_is_closed_with_volume_one_and_outward_normals():
    m = cube()
    assert is_closed_and_oriented(m)
    assert euler_characteristic(m) == 2
    assert m.volume() == pytest.approx(1.0)
    assert m.area() == pytest.approx(6.0)
    centroids = m.corners().mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", m.normals(), centroids - 0.5) > 0)


def test_flipped_cube_has_negative_volume():
    assert cube().flipped().volume() == pytest.approx(-1.0)
    assert is_closed_and_oriented(cube().flipped())


def test_missing_face_is_open_and_one_flipped_triangle_is_inconsistent():
    open_box = Mesh(CUBE_VERTICES, CUBE_TRIANGLES[:-2])
    assert not is_closed_and_oriented(open_box)
    assert len(boundary_edges(open_box)) == 4
    bad = CUBE_TRIANGLES.copy()
    bad[0] = bad[0][::-1]
    assert not is_closed_and_oriented(Mesh(CUBE_VERTICES, bad))


def test_weld_joins_two_separately_built_halves():
    # Each half of the cube carries its own copy of the shared vertices.
    halves = [Mesh(CUBE_VERTICES, CUBE_TRIANGLES[:6]), Mesh(CUBE_VERTICES + 1e-12, CUBE_TRIANGLES[6:])]
    joined = concat(halves)
    assert not is_closed_and_oriented(joined)
    welded = weld(joined)
    assert len(welded.vertices) == 8
    assert is_closed_and_oriented(welded)
    assert component_count(welded) == 1


def test_transform_scales_volume_and_two_cubes_are_two_components():
    moved = cube().transformed(np.eye(3), (3.0, 0.0, 0.0), 2.0)
    assert moved.volume() == pytest.approx(8.0)
    both = concat([cube(), moved])
    assert component_count(both) == 2
    assert euler_characteristic(both) == 4


def test_bad_index_is_rejected():
    with pytest.raises(GeometryError):
        Mesh(CUBE_VERTICES, [[0, 1, 8]])
