"""The free water's surface: a block of water encloses its own volume, a lone drop stays a drop, nothing lingers.

No ROS: :mod:`viz.surface` on known particle sets, and the scene logging the
result to a real recording that is read back.
"""

from __future__ import annotations

import numpy as np
import pytest
import viz_recording as rec_read
from viz_support import Recorded, strict_rerun  # noqa: F401 — the fixture applies to this module too

from viz import colours, paths
from viz.scene import STREAK_EXPOSURE_S, STREAK_RADIUS_FRACTION
from viz.surface import SurfaceParams, reconstruct, spray_mask

#: The simulation's particle spacing, m: one particle per spacing³ of water.
SPACING_M = 0.05
VOLUME_TOLERANCE = 0.10


def lattice_block(n: int, corner=(1.0, 1.0, 0.5)) -> np.ndarray:
    """A cube of water on the lattice: n³ particles at cell centres, spanning n spacings a side."""
    g = (np.arange(n) + 0.5) * SPACING_M
    return (np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3) + corner).astype(np.float32)


def enclosed_volume(vertices: np.ndarray, triangles: np.ndarray) -> float:
    """Signed volume inside a closed triangle mesh (divergence theorem), positive for outward winding."""
    v = vertices.astype(np.float64)
    a, b, c = (v[triangles[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def open_edges(triangles: np.ndarray) -> int:
    """Edges not shared by exactly two triangles (0 for a watertight, edge-manifold surface)."""
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    _, uses = np.unique(edges, axis=0, return_counts=True)
    return int(np.count_nonzero(uses != 2))


@pytest.mark.parametrize("n", [12, 20])
def test_a_block_of_water_encloses_its_volume_and_is_watertight(n):
    block = lattice_block(n)
    found = reconstruct(block)
    mesh = found.mesh
    assert len(found.spray) == 0, "no particle of a solid block is spray"
    assert len(mesh.triangles) > 0
    assert open_edges(mesh.triangles) == 0
    volume = enclosed_volume(mesh.vertices, mesh.triangles)
    truth = (n * SPACING_M) ** 3
    assert volume == pytest.approx(truth, rel=VOLUME_TOLERANCE), f"{volume:.5f} m³ against {truth:.5f} m³"
    # The surface hugs the block: within a particle spacing of its faces.
    lo, hi = block.min(axis=0) - SPACING_M / 2, block.max(axis=0) + SPACING_M / 2
    assert np.all(mesh.vertices >= lo - SPACING_M) and np.all(mesh.vertices <= hi + SPACING_M)
    # Normals are unit and point out of the block, so the water is shaded from the outside.
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-4)
    outward = np.einsum("ij,ij->i", mesh.normals, mesh.vertices - block.mean(axis=0))
    assert np.all(outward > 0)


def test_a_single_drop_is_kept_as_spray_of_its_own_position():
    drop = np.array([[2.0, 3.0, 1.5]], np.float32)
    found = reconstruct(drop)
    assert len(found.mesh.vertices) == 0 and len(found.mesh.triangles) == 0
    np.testing.assert_array_equal(found.spray, drop)


def test_drops_around_a_pool_are_spray_and_the_pool_is_not():
    pool = lattice_block(10)
    drops = np.array([[4.0, 4.0, 3.0], [4.0, 4.5, 3.0], [6.0, 1.0, 2.0]], np.float32)  # 0.5 m apart: alone
    xyz = np.concatenate([pool, drops])
    params = SurfaceParams()
    mask = spray_mask(xyz, params.support_m, params.spray_neighbours)
    assert not mask[: len(pool)].any()
    assert mask[len(pool) :].all()
    found = reconstruct(xyz, params)
    np.testing.assert_array_equal(found.spray, drops)
    # The surface is the pool's alone: within a spacing of the pool's faces.
    assert np.all(found.mesh.vertices <= pool.max(axis=0) + SPACING_M)
    assert np.all(found.mesh.vertices >= pool.min(axis=0) - SPACING_M)


def test_an_empty_cloud_gives_an_empty_surface():
    found = reconstruct(np.zeros((0, 3), np.float32))
    assert found.mesh.vertices.shape == (0, 3) and found.mesh.triangles.shape == (0, 3) and found.spray.shape == (0, 3)


@pytest.mark.parametrize(
    ("field", "value"),
    [("particle_radius", 0.0), ("smoothing_length", -1.0), ("iso_level", 1.0), ("cube_size", float("nan")),
     ("rate_hz", 0.0), ("spray_neighbours", -1), ("spray_neighbours", 2.5)],
)  # fmt: skip
def test_bad_surface_parameters_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        SurfaceParams(**{field: value})


def test_malformed_positions_are_refused():
    with pytest.raises(ValueError, match="shape"):
        reconstruct(np.zeros((4, 2), np.float32))
    with pytest.raises(ValueError, match="finite"):
        reconstruct(np.array([[0.0, np.nan, 1.0]], np.float32))


def test_the_scene_logs_the_surface_in_water_colour_and_an_empty_cloud_clears_it(tmp_path):
    recorded = Recorded(tmp_path / "surface.rrd")
    recorded.scene.free_water(lattice_block(12), 1.0)
    recorded.scene.free_water(np.array([[3.0, 3.0, 3.0]], np.float32), 2.0)  # a drop: no surface, one spray drop
    recorded.scene.free_water(np.zeros((0, 3), np.float32), 3.0)
    path = recorded.read()
    meshes = rec_read.rows(path, "Mesh3D:vertex_positions", paths.SURFACE)
    assert [r.sim_time for r in meshes] == [pytest.approx(1.0), pytest.approx(2.0), pytest.approx(3.0)]
    assert len(meshes[0].value) > 0 and meshes[1].value == [] and meshes[2].value == []
    (normals, *_) = rec_read.rows(path, "Mesh3D:vertex_normals", paths.SURFACE)
    assert len(normals.value) == len(meshes[0].value)
    (albedo, *_) = rec_read.rows(path, "Mesh3D:albedo_factor", paths.SURFACE)
    packed = albedo.value[0]
    assert packed == int.from_bytes(bytes(colours.WATER), "big") and 0 < (packed & 0xFF) < 255  # translucent
    spray = [len(r.value) for r in rec_read.rows(path, "LineStrips3D:strips", paths.SPRAY)]
    assert spray == [0, 1, 0]
    (radius, *_) = rec_read.rows(path, "LineStrips3D:radii", paths.SPRAY)
    assert radius.value == [pytest.approx(STREAK_RADIUS_FRACTION * SurfaceParams().particle_radius)]
    assert recorded.scene.surfaces_logged == 3


def test_rain_is_drawn_as_streaks_as_long_as_each_drop_falls_in_an_exposure(tmp_path):
    recorded = Recorded(tmp_path / "rain.rrd")
    drops = np.array([[1.0, 1.0, 4.0], [5.0, 5.0, 2.0], [7.0, 2.0, 1.0]], np.float32)  # far apart: all spray
    speeds = np.array([9.0, 0.1, 3.0], np.float32)
    recorded.scene.free_water(drops, 1.0, speeds)
    (strips,) = rec_read.rows(recorded.read(), "LineStrips3D:strips", paths.SPRAY)
    radius = SurfaceParams().particle_radius
    for (bottom, top), at, speed in zip(strips.value, drops, speeds, strict=True):
        np.testing.assert_allclose(bottom, at)  # from the drop up: the way it fell
        np.testing.assert_allclose(top, at + [0, 0, max(speed * STREAK_EXPOSURE_S, 2 * radius)], rtol=1e-5)
    assert strips.value[0][1][2] - strips.value[0][0][2] == pytest.approx(0.3)  # 9 m/s rain: 30 cm


def test_a_far_flung_drop_is_spray_and_changes_nobody_elses_count():
    near = np.concatenate([lattice_block(8), np.array([[3.0, 3.0, 3.0]], np.float32)])
    far = np.concatenate([near, np.array([[5e3, -5e3, 5e3]], np.float32)])  # too far for a dense count grid
    params = SurfaceParams()
    a = spray_mask(near, params.support_m, params.spray_neighbours)
    b = spray_mask(far, params.support_m, params.spray_neighbours)
    np.testing.assert_array_equal(b[:-1], a)
    assert b[-1] and a[-1] and not a[:-1].any()
