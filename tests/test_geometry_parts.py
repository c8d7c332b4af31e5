"""Part meshes: arms that meet exactly, closed walls, mouths on the cell faces, catchers that catch."""

import math

import numpy as np
import pytest

from catchwater_model import orientation
from catchwater_model.geometry import GeometryError, part_mesh, placed_mesh
from catchwater_model.geometry.arms import arms_of
from catchwater_model.geometry.mesh import (
    Mesh,
    boundary_edges,
    euler_characteristic,
    is_closed_and_oriented,
)
from catchwater_model.geometry.sliced_cylinder import (
    CUT_X,
    CUT_X_MINUS_X,
    CUT_X_Z,
    Cut,
    circle_table,
    rings,
    wall,
)
from catchwater_model.parts import CATALOGUE, PIPE_RADIUS, WALL_THICKNESS, UnknownPart

R = PIPE_RADIUS
OUTER = PIPE_RADIUS + WALL_THICKNESS
BRANCHED = ["elbow", "tee", "cross", "five_way"]


def crossings(edges: np.ndarray, edge_ids: np.ndarray, tris: np.ndarray, tri_ids: np.ndarray, eps=1e-10) -> int:
    """Number of (segment, triangle) pairs where the segment passes strictly through the triangle's interior.

    Pairs that share a vertex index are skipped (they touch by construction).
    """
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    p, q = edges[:, 0][:, None], edges[:, 1][:, None]
    d0 = np.einsum("eti,ti->et", p - a[None], normal)
    d1 = np.einsum("eti,ti->et", q - a[None], normal)
    through = (d0 * d1 < 0) & (np.abs(d0) > eps) & (np.abs(d1) > eps)
    t = np.where(through, d0 / np.where(through, d0 - d1, 1.0), 0.0)
    x = p + t[..., None] * (q - p)
    # Barycentric coordinates of x in each triangle.
    v0, v1, v2 = (b - a)[None], (c - a)[None], x - a[None]
    d00, d01, d11 = (v0 * v0).sum(-1), (v0 * v1).sum(-1), (v1 * v1).sum(-1)
    d20, d21 = (v2 * v0).sum(-1), (v2 * v1).sum(-1)
    den = d00 * d11 - d01 * d01
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    inside = (v > eps) & (w > eps) & (1 - v - w > eps)
    shared = (edge_ids[:, None, :, None] == tri_ids[None, :, None, :]).any(axis=(2, 3))
    return int((through & inside & ~shared).sum())


def self_crossings(mesh: Mesh) -> int:
    t = mesh.triangles
    edges = np.unique(np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1), axis=0)
    return crossings(mesh.vertices[edges], edges, mesh.corners(), t)


def opening_count(name: str) -> int:
    part = CATALOGUE[name]
    return len(part.connectors) + (1 if part.is_catcher else 0)


def test_the_paper_cuts_are_what_the_paper_says():
    x, z = np.array([0.3, -0.2, 0.1]), np.array([-0.1, 0.25, 0.4])
    assert np.allclose(CUT_X(x, z), x)
    assert np.allclose(CUT_X_MINUS_X(x, z), np.minimum(x, -x))
    assert np.allclose(CUT_X_Z(x, z), np.minimum(x, z))


def test_arms_use_the_papers_pieces():
    assert all(a.cut() == CUT_X for a in arms_of(CATALOGUE["elbow"]))
    assert arms_of(CATALOGUE["tee"])[0].cut() == CUT_X_MINUS_X
    # The five-way's four arms: y = x, y = −x, y = z.
    for arm in arms_of(CATALOGUE["five_way"])[:4]:
        assert arm.cut() == Cut(((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)))
    assert arms_of(CATALOGUE["cross"])[0].cut() == CUT_X_MINUS_X


def test_circle_table_is_exactly_symmetric_under_the_squares_symmetries():
    table = circle_table(32)
    assert np.allclose(np.hypot(table[:, 0], table[:, 1]), 1.0, atol=1e-15)
    points = {tuple(p) for p in table.tolist()}
    for fx, fz, swap in [(-1, 1, False), (1, -1, False), (1, 1, True), (-1, -1, True)]:
        image = {((fz * z, fx * x) if swap else (fx * x, fz * z)) for x, z in points}
        assert image == points


@pytest.mark.parametrize("name", BRANCHED)
def test_arm_cut_edges_coincide_with_the_neighbouring_arm(name):
    part = CATALOGUE[name]
    arms = arms_of(part)
    seams = [rings(R, arm.cut(), 32)[1] @ arm.rotation.T for arm in arms]
    for i, a in enumerate(arms):
        matched = np.zeros(len(seams[i]), dtype=bool)
        for j, b in enumerate(arms):
            if i == j:
                continue
            bisector = np.subtract(a.direction, b.direction)
            on_a = np.abs(seams[i] @ bisector) < 1e-12
            on_b = np.abs(seams[j] @ bisector) < 1e-12
            if np.dot(a.direction, b.direction) == 0:
                assert on_a.sum() >= 3, "perpendicular arms share a seam"
            pa, pb = seams[i][on_a], seams[j][on_b]
            assert len(pa) == len(pb)
            if len(pa):
                gaps = np.linalg.norm(pa[:, None] - pb[None], axis=2).min(axis=1)
                assert gaps.max() < 1e-9
            matched |= on_a
        assert matched.all(), "every cut-edge vertex lies on a seam with some other arm"


@pytest.mark.parametrize("name", BRANCHED)
def test_no_arm_pierces_another(name):
    part = CATALOGUE[name]
    for radius in (R, OUTER):
        meshes = [wall(radius, arm.cut(), 16).transformed(arm.rotation) for arm in arms_of(part)]
        for i, a in enumerate(meshes):
            # Every arm stays on its own side of the bisector with each other arm.
            for j, b in enumerate(meshes):
                if i != j:
                    normal = np.subtract(arms_of(part)[i].direction, arms_of(part)[j].direction)
                    assert (a.vertices @ normal).min() > -1e-12
                    assert (b.vertices @ normal).max() < 1e-12
                    t = a.triangles
                    edges = np.unique(
                        np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1), axis=0
                    )
                    none = np.full((len(edges), 2), -1)
                    assert crossings(a.vertices[edges], none, b.corners(), np.full((len(b), 3), -2)) == 0


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_wall_and_bore_are_closed_outward_and_of_the_right_genus(name):
    for n in (16, 32):
        pm = part_mesh(name, n)
        assert is_closed_and_oriented(pm.solid)
        assert is_closed_and_oriented(pm.bore)
        # The wall is a thickened sphere with one hole per opening: genus openings − 1.
        assert euler_characteristic(pm.solid) == 4 - 2 * opening_count(name)
        assert euler_characteristic(pm.bore) == 2
        assert pm.solid.volume() > 0 and pm.bore.volume() > 0


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_wall_does_not_intersect_itself(name):
    assert self_crossings(part_mesh(name, 16).solid) == 0


def _steinmetz_volumes():
    area = math.pi * R * R
    return {
        "straight": area,
        # A mitre joint: what one arm gains past the centre the other loses.
        "elbow": area,
        # Run cylinder plus the branch outside it (half a Steinmetz solid, 16r³/3, is inside).
        "tee": 1.5 * area - 8 * R**3 / 3,
        "cross": 2 * area - 16 * R**3 / 3,
        # ∫(½ − max(|x|,|z|)) over the disc for the vertical arm, ∫(½ + min(−|x|, z)) for each of the four.
        "five_way": 2.5 * area - R**3 * (8 + 12 * math.sqrt(2)) / 3,
    }


@pytest.mark.parametrize("name", BRANCHED + ["straight"])
def test_bore_volume_matches_the_analytic_pipe_junction(name):
    assert part_mesh(name, 64).bore.volume() == pytest.approx(_steinmetz_volumes()[name], rel=0.01)


def test_straight_wall_volume_is_an_annular_tube():
    assert part_mesh("straight", 64).solid.volume() == pytest.approx(math.pi * (OUTER**2 - R**2), rel=0.01)


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_inner_skin_is_open_only_at_the_mouths_and_the_catcher_top(name):
    n = 32
    part = CATALOGUE[name]
    pm = part_mesh(name, n)
    edges = boundary_edges(pm.inner)
    assert len(edges) == n * opening_count(name)
    points = pm.inner.vertices[np.unique(np.array(edges))]
    on_mouth = np.zeros(len(points), dtype=bool)
    for d in part.connectors:
        d = np.array(d, dtype=float)
        here = np.abs(points @ d - 0.5) < 1e-12
        radial = points[here] - 0.5 * d
        assert np.allclose(np.linalg.norm(radial, axis=1), R, atol=1e-12)
        on_mouth |= here
    if part.is_catcher:
        top = ~on_mouth
        assert np.allclose(np.abs(points[top][:, :2]).max(axis=1), 0.5 - WALL_THICKNESS)
        on_mouth |= top
    assert on_mouth.all()


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_mouths_follow_every_orientation(name):
    part = CATALOGUE[name]
    cell, size = (2, 1, 3), 2.0
    centre = (np.array(cell) + 0.5) * size
    for o in range(orientation.COUNT):
        placed = placed_mesh(name, cell, o, cell_size=size, n=16)
        assert [m.connector for m in placed.mouths] == list(range(len(part.connectors)))
        for mouth, connector in zip(placed.mouths, part.connectors, strict=True):
            d = np.array(orientation.rotate(o, connector), dtype=float)
            assert np.array_equal(mouth.direction, d)
            assert np.allclose(mouth.centre, centre + 0.5 * size * d, atol=1e-12)
            assert mouth.radius == pytest.approx(R * size)
            # The inner skin's rim on that face is a circle of the pipe radius round the mouth centre.
            rim = placed.inner.vertices[np.abs((placed.inner.vertices - mouth.centre) @ d) < 1e-9]
            assert len(rim) == 16
            assert np.allclose(np.linalg.norm(rim - mouth.centre, axis=1), R * size, atol=1e-9)


@pytest.mark.parametrize("name", ["vertical_catcher", "horizontal_catcher"])
def test_catcher_top_catches_every_drop_in_its_column(name):
    """Rain falling straight down anywhere over the cell first meets the transducer or a wall facing up into the funnel."""
    pm = part_mesh(name, 32)
    rng = np.random.default_rng(7)
    drops = np.concatenate([rng.uniform(-0.5, 0.5, size=(400, 2)), [[0.499, 0.0], [0.4999, 0.4999], [-0.4999, 0.2]]])
    surfaces = [
        (pm.solid.corners(), pm.solid.normals(), False),
        (pm.transducer.corners(), pm.transducer.normals(), True),
    ]
    tris = np.concatenate([s[0] for s in surfaces])
    normals = np.concatenate([s[1] for s in surfaces])
    is_transducer = np.concatenate([np.full(len(s[0]), s[2]) for s in surfaces])
    a, b, c = tris[:, 0, :2], tris[:, 1, :2], tris[:, 2, :2]
    for p in drops:

        def side(u, v, p=p):
            return (v[:, 0] - u[:, 0]) * (p[1] - u[:, 1]) - (v[:, 1] - u[:, 1]) * (p[0] - u[:, 0])

        s1, s2, s3 = side(a, b), side(b, c), side(c, a)
        under = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
        under &= np.abs(normals[:, 2]) > 1e-9
        assert under.any(), f"a drop at {p} misses the catcher"
        # Height of each triangle's plane under the drop; the drop meets the highest first.
        n, corner = normals[under], tris[under, 0]
        heights = corner[:, 2] - ((p[0] - corner[:, 0]) * n[:, 0] + (p[1] - corner[:, 1]) * n[:, 1]) / n[:, 2]
        first = np.argmax(heights)
        if is_transducer[under][first]:
            continue
        assert n[first, 2] > 0, f"the first wall a drop at {p} meets faces up"
        assert n[first, :2] @ p <= 1e-9, f"and leans towards the middle of the cell, not out of it (drop at {p})"


@pytest.mark.parametrize(("name", "outlet", "area"), [
    ("vertical_catcher", (0.0, 0.0, -1.0), math.pi * R * R),
    ("horizontal_catcher", (1 / math.sqrt(2), 0.0, -1 / math.sqrt(2)), math.pi * R * R * math.sqrt(2)),
])  # fmt: skip
def test_transducer_spans_the_outlet_and_faces_down_it(name, outlet, area):
    pm = part_mesh(name, 64)
    assert np.allclose(pm.transducer.normals(), outlet, atol=1e-12)
    assert pm.transducer.area() == pytest.approx(area, rel=0.01)
    # Its rim is where the funnel meets the pipe: every rim vertex is a vertex of the inner skin.
    rim = pm.transducer.vertices[np.unique(np.array(boundary_edges(pm.transducer)))]
    gaps = np.linalg.norm(rim[:, None] - pm.inner.vertices[None], axis=2).min(axis=1)
    assert gaps.max() < 1e-12


def test_pipes_have_no_transducer():
    assert len(part_mesh("tee").transducer) == 0 and len(part_mesh("tee").funnel) == 0


@pytest.mark.parametrize("bad", [0, 12, 20, -8, 8.0, True, "32"])
def test_bad_section_counts_are_rejected(bad):
    with pytest.raises(GeometryError, match="multiple of 8"):
        part_mesh("straight", bad)


def test_bad_part_cell_and_size_are_rejected():
    with pytest.raises(UnknownPart):
        part_mesh("spiral")
    with pytest.raises(UnknownPart):
        part_mesh(99)
    with pytest.raises(GeometryError, match="cell"):
        placed_mesh("tee", (1, 2), 0)
    with pytest.raises(GeometryError, match="cell"):
        placed_mesh("tee", (1, 2, 0.5), 0)
    for size in (0, -1.0, float("nan"), float("inf"), "big"):
        with pytest.raises(GeometryError, match="cell size"):
            placed_mesh("tee", (0, 0, 0), 0, cell_size=size)
    with pytest.raises(orientation.InvalidOrientation):
        placed_mesh("tee", (0, 0, 0), 24)


def test_vertical_catcher_funnel_is_the_papers_sixteen_strips_in_four_tiers():
    pm = part_mesh("vertical_catcher", 16)
    v = pm.inner.vertices
    rim = v[np.abs(v[:, 2] - v[:, 2].max()) < 1e-12]
    half = 0.5 - WALL_THICKNESS
    # Four sections per side: the corners and the quarter points of each side.
    assert len(rim) == 16
    assert np.allclose(np.abs(rim[:, :2]).max(axis=1), half)
    along = np.sort(np.unique(np.round(rim[np.isclose(rim[:, 0], half), 1], 12)))
    assert np.allclose(along, np.linspace(-half, half, 5))
    # Every rim point runs down a straight line to the round base (radius R at the centre height), through 3 tier rings.
    base = v[(np.abs(v[:, 2]) < 1e-12) & np.isclose(np.hypot(v[:, 0], v[:, 1]), R)]
    assert len(base) == 16
    funnel = v[v[:, 2] > 1e-9]
    assert len(funnel) == 16 * 4
    for top in rim:
        angle = math.atan2(top[1], top[0])
        bottom = base[np.argmin(np.abs(np.angle(np.exp(1j * (np.arctan2(base[:, 1], base[:, 0]) - angle)))))]
        direction = (bottom - top) / np.linalg.norm(bottom - top)
        offsets = funnel - top
        on_line = np.linalg.norm(offsets - (offsets @ direction)[:, None] * direction, axis=1) < 1e-12
        assert on_line.sum() == 4, "rim point plus three tier points on one line"
