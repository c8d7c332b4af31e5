"""The simulation's view of the parts: wall triangles with water-side normals, transducers."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from catchwater_model import orientation
from catchwater_model.geometry import GeometryError, collision_surfaces, transducers
from catchwater_model.parts import PIPE_RADIUS, WALL_THICKNESS, by_name
from catchwater_model.world import PlacedPart

R = PIPE_RADIUS
SIZE = 0.5


def placed(pid: int, name: str, cell, orient: int) -> PlacedPart:
    return PlacedPart(pid, by_name(name), cell, orient, owner=1)


def lying_along_y() -> int:
    return next(o for o in range(orientation.COUNT) if orientation.rotate(o, (0, 0, 1)) == (0, 1, 0))


def test_straight_pipe_walls_face_the_bore_inside_and_the_air_outside():
    cell = (2, 3, 1)
    o = lying_along_y()
    s = collision_surfaces([placed(7, "straight", cell, o)], cell_size=SIZE)
    assert s.triangles.shape == (len(s), 3, 3) and s.triangles.dtype == np.float64
    assert np.array_equal(s.part_ids, np.full(len(s), 7))
    assert np.allclose(np.linalg.norm(s.normals, axis=1), 1.0)
    centre = (np.array(cell) + 0.5) * SIZE
    # Everything lies in the part's cell.
    assert np.all(s.triangles >= centre - SIZE / 2 - 1e-12) and np.all(s.triangles <= centre + SIZE / 2 + 1e-12)
    # The pipe runs along y; a triangle's distance from that axis tells the skin it is on.
    centroids = s.triangles.mean(axis=1)
    radial = centroids - centre
    radial[:, 1] = 0.0
    distance = np.linalg.norm(radial, axis=1)
    outward = np.einsum("ij,ij->i", radial / distance[:, None], s.normals)
    inner = distance < (R + WALL_THICKNESS / 2) * SIZE
    ring = np.abs(np.abs(centroids[:, 1] - centre[1]) - SIZE / 2) < 1e-12
    assert np.all(outward[inner & ~ring] < -0.99), "the inner skin faces the axis (into the bore)"
    assert np.all(outward[~inner & ~ring] > 0.99), "the outer skin faces away from it (into the air)"
    # The mouth rings face out of the cell along the pipe.
    assert np.allclose(np.abs(s.normals[ring, 1]), 1.0)
    assert np.all(np.sign(s.normals[ring, 1]) == np.sign(centroids[ring, 1] - centre[1]))


def test_catcher_inside_faces_into_the_funnel():
    s = collision_surfaces([placed(3, "vertical_catcher", (0, 0, 0), 0)], cell_size=1.0)
    centroids = s.triangles.mean(axis=1) - 0.5
    funnel = centroids[:, 2] > 0.05
    horizontal = np.linalg.norm(centroids[:, :2], axis=1)
    # On the funnel, the water side is up; the outside of the funnel faces down.
    up = s.normals[funnel, 2] > 0
    inward = np.einsum("ij,ij->i", s.normals[funnel, :2], centroids[funnel, :2]) / horizontal[funnel] < 0
    assert np.array_equal(up, inward)
    assert up.sum() > 0 and (~up).sum() > 0


def test_transducers_only_for_catchers_tagged_and_facing_down_the_outlet():
    o = orientation.quarter_turn(2)  # a quarter turn about z: the horizontal catcher's outlet points towards +y
    parts = [
        placed(1, "tee", (0, 0, 0), 0),
        placed(2, "vertical_catcher", (1, 0, 2), 0),
        placed(5, "horizontal_catcher", (2, 2, 1), o),
    ]
    t = transducers(parts, cell_size=SIZE)
    assert set(t.part_ids.tolist()) == {2, 5}
    assert np.allclose(t.normals[t.part_ids == 2], (0.0, 0.0, -1.0))
    assert np.allclose(t.normals[t.part_ids == 5], (0.0, 1 / math.sqrt(2), -1 / math.sqrt(2)))
    # The vertical catcher's transducer is a disc of the pipe radius across its centre.
    disc = t.triangles[t.part_ids == 2].reshape(-1, 3)
    centre = (np.array((1, 0, 2)) + 0.5) * SIZE
    assert np.allclose(disc[:, 2], centre[2])
    assert np.linalg.norm(disc[:, :2] - centre[:2], axis=1).max() == pytest.approx(R * SIZE)


def test_nothing_placed_gives_empty_arrays():
    assert collision_surfaces([]).triangles.shape == (0, 3, 3)
    assert transducers([]).triangles.shape == (0, 3, 3)


@pytest.mark.parametrize(
    "bad",
    [
        SimpleNamespace(id="x", type="tee", cell=(0, 0, 0), orientation=0),
        SimpleNamespace(id=1, type="tee", cell=(0, 0, 0)),
        SimpleNamespace(id=-3, type="tee", cell=(0, 0, 0), orientation=0),
        object(),
        (1, "tee", (0, 0, 0), 0),
        SimpleNamespace(id=True, type="tee", cell=(0, 0, 0), orientation=0),
    ],
)
def test_malformed_placed_parts_are_rejected(bad):
    with pytest.raises(GeometryError, match="part"):
        collision_surfaces([bad])


def test_linked_parts_meet_vertex_for_vertex_on_the_shared_face():
    # An elbow turned so its +x arm faces +y, and a straight lying along y in the next cell over.
    o_elbow = orientation.quarter_turn(2)  # +x connector now faces +y
    o_straight = lying_along_y()
    a = collision_surfaces([placed(1, "elbow", (0, 0, 0), o_elbow)], cell_size=SIZE)
    b = collision_surfaces([placed(2, "straight", (0, 1, 0), o_straight)], cell_size=SIZE)
    face_y = 1.0 * SIZE

    def face_points(s):
        p = s.triangles.reshape(-1, 3)
        return np.unique(np.round(p[np.abs(p[:, 1] - face_y) < 1e-12], 12), axis=0)

    pa, pb = face_points(a), face_points(b)
    assert len(pa) == 2 * 16  # inner and outer ring of the mouth
    assert np.array_equal(pa, pb)
