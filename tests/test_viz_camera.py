"""The camera frames the world that is played, for small and large worlds, from the game's
viewpoint (looking along +x, from above and in front).

The eye is projected as the viewer does (a perspective of Rerun's default
55° vertical field of view, the 3D view's aspect), and the world's eight
corners must land inside the view and fill a fair part of it; the bridge
sends the layout framed for each World size it meets (read back from the .rrd).
"""

from __future__ import annotations

import numpy as np
import pytest
import viz_recording as rec_read
from catchwater_msgs.msg import World
from viz_support import Recorded, project, strict_rerun  # noqa: F401 — the fixture applies to this module too

from viz.blueprint import DEFAULT_WORLD_EXTENT_M, camera

#: Width / height of the 3D view: 3/4 of a 1280 × 800 window beside the side column, less the top and time bars
#: (about 1.5); a square view and a wide one bracket it.
ASPECTS = (1.0, 1.5, 2.0)
WORLDS_M = ((8.0, 8.0, 6.0), (4.0, 4.0, 4.0))
#: The world must fill at least this share of the view's height or width: framed, not a speck.
MIN_FILL = 0.45


def corners(extent) -> np.ndarray:
    return np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * np.asarray(extent)


@pytest.mark.parametrize("extent", WORLDS_M)
@pytest.mark.parametrize("aspect", ASPECTS)
def test_the_world_projects_inside_the_view_and_fills_it(extent, aspect):
    eye, target = camera(extent)
    ndc = project(corners(extent), eye, target, aspect)
    assert np.all(np.abs(ndc) < 1.0), f"world corners outside the view: {ndc}"
    span = ndc.max(axis=0) - ndc.min(axis=0)
    assert max(span[0], span[1]) / 2 >= MIN_FILL, f"the world fills only {span / 2} of the view"


@pytest.mark.parametrize("extent", WORLDS_M)
def test_the_view_looks_along_plus_x_from_above_and_in_front(extent):
    eye, target = camera(extent)
    look = target - eye
    assert eye[0] < 0 < look[0], "the camera stands in front (−x) and looks along +x"
    assert eye[2] > extent[2] and look[2] < 0, "from above, looking down"
    assert look[1] == pytest.approx(0.0) and eye[1] == pytest.approx(extent[1] / 2), "centred across"


def test_the_bridge_frames_the_camera_on_each_world_size_it_meets(tmp_path):
    recorded = Recorded(tmp_path / "camera.rrd")
    for revision, size in enumerate(((4, 4, 4), (4, 4, 4), (6, 5, 3)), start=1):
        recorded.scene.world(World(revision=revision, size=list(size), cell_size=0.5))
    path = recorded.read()
    # One layout per size (a repeat of the same size sends nothing); the file does not keep their order.
    sent = sorted(rec_read.blueprint_eyes(path), key=lambda eye: eye[0][1])
    expected = sorted((camera(np.array(size) * 0.5) for size in ((4, 4, 4), (6, 5, 3))), key=lambda eye: eye[0][1])
    assert len(sent) == len(expected)
    for (position, target), (eye, aim) in zip(sent, expected, strict=True):
        np.testing.assert_allclose(position, eye, rtol=1e-5)
        np.testing.assert_allclose(target, aim, rtol=1e-5)


def test_a_bad_extent_is_refused():
    with pytest.raises(ValueError, match="extent"):
        camera((8.0, 0.0, 6.0))
    camera(DEFAULT_WORLD_EXTENT_M)
