"""The bridge's scene logic, in-process: what each message becomes in the recording, and what is not re-logged.

A real Rerun recording to a file in tmp_path, read back; no ROS graph needed.
"""

from __future__ import annotations

import numpy as np
import pytest
import rerun as rr
import viz_recording as rec_read
from catchwater_msgs.msg import (
    Cursor,
    Cursors,
    FlowState,
    GameState,
    Link,
    Part,
    PartFlow,
    Player,
    PlayerScore,
    Scores,
    World,
    Zone,
)
from viz_support import Recorded, strict_rerun  # noqa: F401 — the fixture applies to this module too

from catchwater_msgs_py.codes import Phase
from catchwater_msgs_py.pointcloud import PointCloudError, to_pointcloud2
from viz import colours, paths
from viz.scene import WATER_LEVELS, ZONE_LEVEL_SCALE

MESH = "Mesh3D:vertex_positions"
ALBEDO = "Mesh3D:albedo_factor"
CLEAR = "Clear:is_recursive"


@pytest.fixture
def recorded(tmp_path):
    return Recorded(tmp_path / "scene.rrd")


def _part(pid, code=1, cell=(1, 1, 1), orientation=0, owner=1):
    return Part(id=pid, type=code, cell=list(cell), orientation=orientation, owner=owner)


def _world(revision, parts, zones=()):
    return World(revision=revision, size=[8, 8, 6], cell_size=1.0, parts=list(parts), zones=list(zones))


def _count(rows, entity):
    return sum(1 for r in rows if r.entity == entity)


def test_part_meshes_are_logged_once_per_change_and_cleared_when_removed(recorded):
    a, b, c = _part(1), _part(2, code=2, cell=(2, 2, 0), owner=2), _part(3, code=6, cell=(4, 4, 3))
    recorded.scene.world(_world(1, [a, b]))
    recorded.scene.world(_world(1, [a, b]))  # latched re-delivery: nothing new
    recorded.scene.world(_world(2, [a, b]))  # new revision, same parts
    recorded.scene.world(_world(3, [a, c]))  # b undone, c placed
    path = recorded.read()

    meshes = rec_read.rows(path, MESH, "/world/parts/**")
    assert _count(meshes, paths.part(1)) == 1
    assert _count(meshes, paths.part(2)) == 1
    assert _count(meshes, paths.part(3)) == 1
    clears = rec_read.rows(path, CLEAR, "/world/parts/**")
    assert [(r.entity, r.value) for r in clears] == [(paths.part(2), [True])]


def test_a_part_is_drawn_in_its_owners_colour_and_see_through(recorded):
    recorded.scene.world(_world(1, [_part(1, owner=1), _part(2, cell=(3, 3, 3), owner=2)]))
    path = recorded.read()
    albedo = {r.entity: r.value[0] for r in rec_read.rows(path, ALBEDO, "/world/parts/**")}
    for pid, owner in ((1, 1), (2, 2)):
        packed = albedo[paths.part(pid)]
        r, g, b, alpha = (packed >> 24) & 0xFF, (packed >> 16) & 0xFF, (packed >> 8) & 0xFF, packed & 0xFF
        assert (r, g, b) == colours.player_colour(owner)
        assert 0 < alpha < 255


def test_part_mesh_lies_in_its_cell(recorded):
    recorded.scene.world(_world(1, [_part(1, code=4, cell=(5, 2, 3))]))
    path = recorded.read()
    (row,) = rec_read.rows(path, MESH, paths.part(1))
    v = np.array(row.value)
    assert np.all(v >= np.array([5, 2, 3]) - 1e-6) and np.all(v <= np.array([6, 3, 4]) + 1e-6)


def test_a_world_with_an_unknown_part_draws_the_others_and_warns(recorded):
    recorded.scene.world(_world(1, [_part(1), _part(2, code=99, cell=(2, 2, 2))]))
    path = recorded.read()
    assert rec_read.entities(path, MESH, "/world/parts/**") == {paths.part(1), paths.part_inner(1)}
    assert any("#2" in w and "99" in w for w in recorded.warnings)


def test_an_older_world_revision_is_ignored(recorded):
    recorded.scene.world(_world(5, [_part(1)]))
    recorded.scene.world(_world(4, []))
    path = recorded.read()
    assert rec_read.rows(path, CLEAR, "/world/parts/**") == []
    assert any("older" in w for w in recorded.warnings)


def test_particles_are_coloured_by_speed_and_stamped_with_sim_time(recorded):
    xyz = np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2]], np.float32)
    speed = np.array([0.0, 100.0, colours.SPEED_FULL_SCALE_M_PER_S / 2], np.float32)
    recorded.scene.particles(to_pointcloud2(xyz, {"speed": speed}, stamp=2.5))
    path = recorded.read()
    (pos,) = rec_read.rows(path, "Points3D:positions", paths.PARTICLES)
    (col,) = rec_read.rows(path, "Points3D:colors", paths.PARTICLES)
    np.testing.assert_allclose(pos.value, xyz)
    assert pos.sim_time == pytest.approx(2.5)
    unpack = [((c >> 24) & 0xFF, (c >> 16) & 0xFF, (c >> 8) & 0xFF) for c in col.value]
    assert unpack[0] == colours.SPEED_STOPS[0][1]  # at rest: the slow end of the ramp
    assert unpack[1] == colours.SPEED_STOPS[-1][1]  # beyond full scale: clamped to the fast end
    mid = colours.SPEED_STOPS[1][1]
    assert all(abs(a - b) <= 3 for a, b in zip(unpack[2], mid, strict=True))  # half scale: the middle stop


def test_a_malformed_cloud_is_refused_not_logged(recorded):
    cloud = to_pointcloud2(np.zeros((4, 3), np.float32), {"speed": np.zeros(4, np.float32)})
    cloud.data = bytes(cloud.data)[:-4]
    with pytest.raises(PointCloudError):
        recorded.scene.particles(cloud)
    assert recorded.scene.frames_logged == 0


def _flows(t, **fills):
    return FlowState(sim_time=t, parts=[PartFlow(part_id=int(k[1:]), fill=v) for k, v in fills.items()])


def test_water_is_relogged_only_when_the_fill_level_moves_a_step(recorded):
    recorded.scene.world(_world(1, [_part(1), _part(2, cell=(3, 3, 3))]))
    step = 1.0 / WATER_LEVELS
    half = (WATER_LEVELS // 2) * step  # on a level, so a quarter step either way stays on it
    recorded.scene.flows(_flows(1.0, p1=half, p2=0.0))
    recorded.scene.flows(_flows(2.0, p1=half + step / 4))  # below one step: no new mesh
    recorded.scene.flows(_flows(3.0, p1=half + 2 * step))
    recorded.scene.flows(_flows(4.0, p1=0.0))
    recorded.scene.flows(_flows(5.0, p1=1.5))  # impossible: warned, not drawn
    path = recorded.read()
    water = rec_read.rows(path, MESH, paths.water(1))
    assert [r.sim_time for r in water] == [pytest.approx(1.0), pytest.approx(3.0)]
    assert [r.sim_time for r in rec_read.rows(path, CLEAR, paths.water(1))] == [pytest.approx(4.0)]
    assert rec_read.rows(path, MESH, paths.water(2)) == []  # dry from the start
    assert any("1.5" in w for w in recorded.warnings)


def test_cursor_ghost_is_its_players_colour_tinted_by_legality_with_its_links_and_open_ends(recorded):
    recorded.scene.game_state(GameState(players=[Player(id=1, name="ada", seat=0, active=True)]))
    recorded.scene.world(_world(1, [_part(7, cell=(2, 2, 2))]))
    # A straight (connectors +z, -z) below part 7, joined to it by its +z end: only -z stays open.
    legal = Cursor(
        player=1,
        part_type=1,
        cell=[2, 2, 1],
        orientation=0,
        legal=True,
        links=[Link(part_a=0, connector_a=0, part_b=7, connector_b=1)],
    )
    illegal = Cursor(player=2, part_type=2, cell=[2, 2, 2], orientation=0, legal=False, reason="occupied")
    recorded.scene.cursors(Cursors(cursors=[legal, illegal]))
    recorded.scene.cursors(Cursors(cursors=[legal, illegal]))  # unchanged: not re-logged
    recorded.scene.cursors(Cursors(cursors=[legal]))  # player 2's cursor gone
    path = recorded.read()
    albedo = {r.entity: r.value[0] for r in rec_read.rows(path, ALBEDO, "/world/cursors/**")}
    for player, is_legal in ((1, True), (2, False)):
        assert albedo[paths.cursor(player)] == int.from_bytes(bytes(colours.ghost_colour(player, is_legal)), "big")
    assert colours.ghost_colour(1, True) != colours.ghost_colour(1, False) != colours.ghost_colour(2, False)
    assert _count(rec_read.rows(path, MESH, "/world/cursors/**"), paths.cursor(1)) == 1
    (strip,) = rec_read.rows(path, "LineStrips3D:strips", paths.cursor_links(1))
    np.testing.assert_allclose(strip.value[0], [[2.5, 2.5, 1.5], [2.5, 2.5, 2.5]])  # ghost centre → part 7's centre
    (vectors,) = rec_read.rows(path, "Arrows3D:vectors", paths.cursor_open(1))
    (origins,) = rec_read.rows(path, "Arrows3D:origins", paths.cursor_open(1))
    assert len(vectors.value) == 1 and vectors.value[0][2] < 0 and vectors.value[0][:2] == [0, 0]  # -z, short
    assert 0 < -vectors.value[0][2] < 0.5 and origins.value[0][2] < 1.5
    (elbow_ends,) = rec_read.rows(path, "Arrows3D:vectors", paths.cursor_open(2))
    assert len(elbow_ends.value) == 2  # nothing joined: both of the elbow's connectors
    cleared = [(r.entity, r.value) for r in rec_read.rows(path, CLEAR, "/world/cursors/**")]
    assert (paths.cursor(2), [True]) in cleared  # the whole ghost, recursively
    assert all(entity != paths.cursor(1) for entity, _ in cleared)
    labels = {r.entity: r.value for r in rec_read.rows(path, "Points3D:labels", "/world/cursors/**")}
    assert labels == {paths.cursor_label(1): ["ada"], paths.cursor_label(2): ["player 2"]}  # names, no reasons
    # A ghost is fainter than any placed part and sits in a wire box: it never reads as a placed part.
    assert colours.ghost_colour(1, True)[3] < colours.PART_ALPHA
    (box,) = rec_read.rows(path, "Boxes3D:centers", paths.cursor_box(1))
    np.testing.assert_allclose(box.value[0], [2.5, 2.5, 1.5])
    wire = rr.components.FillMode.MajorWireframe.value
    assert [r.value for r in rec_read.rows(path, "Boxes3D:fill_mode", paths.cursor_box(1))] == [[wire]]


def test_the_ghosts_leave_the_scene_when_the_game_is_over(recorded):
    recorded.scene.game_state(GameState(players=[Player(id=1, name="ada", seat=0, active=True)], phase=Phase.RAINING))
    ghost = Cursor(player=1, part_type=1, cell=[2, 2, 1], orientation=0, legal=True)
    recorded.scene.cursors(Cursors(cursors=[ghost]))
    recorded.scene.game_state(GameState(players=[Player(id=1, name="ada", seat=0, active=True)], phase=Phase.OVER))
    recorded.scene.cursors(Cursors(cursors=[ghost]))  # the last cursors, sent again after the end
    path = recorded.read()
    assert _count(rec_read.rows(path, MESH, "/world/cursors/**"), paths.cursor(1)) == 1  # drawn once, in the rain
    cleared = [(r.entity, r.value) for r in rec_read.rows(path, CLEAR, "/world/cursors/**")]
    assert (paths.cursor(1), [True]) in cleared  # then gone (the whole ghost, recursively), and not drawn again


def test_scores_are_series_per_player_on_the_sim_time_line(recorded):
    recorded.scene.game_state(GameState(players=[Player(id=3, name="cy", seat=0, active=True)]))
    for t, vol, share in ((1.0, 0.2, 0.1), (2.0, 0.5, 0.3)):
        recorded.scene.scores(
            Scores(sim_time=t, players=[PlayerScore(player=3, volume=vol, fair_share=share)], fallen=1.0, delivered=0.7)
        )
    path = recorded.read()
    volume = [(r.sim_time, r.value[0]) for r in rec_read.rows(path, "Scalars:scalars", paths.score(3))]
    share = [(r.sim_time, r.value[0]) for r in rec_read.rows(path, "Scalars:scalars", paths.fair_share(3))]
    assert volume == [(pytest.approx(1.0), 0.2), (pytest.approx(2.0), 0.5)]
    assert share == [(pytest.approx(1.0), 0.1), (pytest.approx(2.0), 0.3)]
    names = [r.value for r in rec_read.rows(path, "SeriesLines:names", paths.score(3))]
    assert names == [["cy"]]
    delivered = rec_read.rows(path, "Scalars:scalars", paths.ledger("delivered"))
    assert [r.value[0] for r in delivered] == [0.7, 0.7]


def test_zones_are_ground_slabs_labelled_with_the_owner(recorded):
    recorded.scene.game_state(GameState(players=[Player(id=1, name="ada", seat=0, active=True)]))
    recorded.scene.world(_world(1, [], zones=[Zone(owner=1, min_cell=[0, 0], max_cell=[4, 8])]))
    path = recorded.read()
    (box,) = rec_read.rows(path, "Boxes3D:half_sizes", paths.zone(1))
    (centre,) = rec_read.rows(path, "Boxes3D:centers", paths.zone(1))
    np.testing.assert_allclose(np.array(box.value[0])[:2], [2.0, 4.0])  # 4 × 8 cells of 1 m
    np.testing.assert_allclose(np.array(centre.value[0])[:2], [2.0, 4.0])
    assert [r.value for r in rec_read.rows(path, "Points3D:labels", paths.zone_label(1))] == [["ada"]]
    (label_colour,) = rec_read.rows(path, "Points3D:colors", paths.zone_label(1))
    assert label_colour.value[0] == int.from_bytes(bytes((*colours.player_colour(1), 255)), "big")  # not paled


def test_each_zones_water_level_follows_the_players_delivered_volume_at_the_documented_scale(recorded):

    zones = [Zone(owner=1, min_cell=[0, 0], max_cell=[4, 8]), Zone(owner=2, min_cell=[4, 0], max_cell=[8, 8])]
    recorded.scene.world(_world(1, [], zones=zones))
    delivered = [(1.0, 0.0, 0.0), (2.0, 0.8, 0.2), (3.0, 3.2, 0.2), (4.0, 3.2, 0.2)]  # (sim time, m³, m³)
    for t, v1, v2 in delivered:
        scores = [PlayerScore(player=1, volume=v1), PlayerScore(player=2, volume=v2)]
        recorded.scene.scores(Scores(sim_time=t, rain_time=t, players=scores))
    path = recorded.read()
    for owner, column in ((1, 1), (2, 2)):
        sizes = rec_read.rows(path, "Boxes3D:half_sizes", paths.zone_water(owner))
        centres = rec_read.rows(path, "Boxes3D:centers", paths.zone_water(owner))
        drawn = {r.sim_time: 2 * np.array(r.value[0]) for r in sizes}
        # Logged when the level moves only; each drawn height is the volume over the zone's 32 m², × scale.
        expected = {}
        for t, *volumes in delivered:
            height = ZONE_LEVEL_SCALE * volumes[column - 1] / 32.0
            if not expected or abs(list(expected.values())[-1] - height) >= 1e-3:
                expected[t] = height
        assert {t: d[2] for t, d in drawn.items()} == pytest.approx(expected), (owner, drawn)
        assert all(tuple(d[:2]) == (4.0, 8.0) for d in drawn.values())
        assert all(np.array(c.value[0])[0] == pytest.approx(2.0 + 4.0 * (owner - 1)) for c in centres)


def test_world_axes_are_z_up(recorded):
    path = recorded.read()
    (row,) = rec_read.rows(path, "ViewCoordinates:xyz", paths.WORLD)
    right, forward, up = 3, 5, 1  # rerun ViewDir codes: RIGHT_HAND_Z_UP is x right, y forward, z up
    assert row.value == [[right, forward, up]]
    assert row.sim_time is None  # static: holds on every timeline


def test_a_catcher_holding_water_shows_it_in_its_bowl(recorded):
    catcher = _part(1, code=6, cell=(2, 3, 4))  # vertical catcher: bowl on top, outlet down
    recorded.scene.world(_world(1, [catcher]))
    recorded.scene.flows(_flows(1.0, p1=0.0))  # dry: nothing drawn
    recorded.scene.flows(_flows(2.0, p1=0.3))
    recorded.scene.flows(_flows(3.0, p1=0.9))
    path = recorded.read()
    rows = rec_read.rows(path, MESH, paths.water(1))
    assert [r.sim_time for r in rows] == [pytest.approx(2.0), pytest.approx(3.0)]
    low, high = (np.array(r.value) for r in rows)
    for v in (low, high):  # inside the catcher's cell
        assert np.all(v >= np.array([2, 3, 4]) - 1e-6) and np.all(v <= np.array([3, 4, 5]) + 1e-6)
    assert high[:, 2].max() > low[:, 2].max()  # fuller: the water stands higher in the bowl
