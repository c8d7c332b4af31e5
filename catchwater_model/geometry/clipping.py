"""Exact cutting of the convex pieces water bodies are made of, and of closed meshes by a water plane.

:func:`prism_body` builds a body over a convex region of the (x, z) plane,
between a flat bottom and a top that is the lower envelope of a few planes
(an arm's cut): the region is split into the convex pieces where one plane is
lowest, so every face is exactly planar and neighbouring pieces share their
vertices. :func:`clip_below` keeps the part of a closed mesh under a
horizontal plane and caps it.
"""

from __future__ import annotations

import numpy as np

from .mesh import Mesh, weld

#: Distances below this (cell units) count as lying on a clipping line or plane.
ON_PLANE = 1e-12
#: Regions with a smaller area (cell units²) are dropped as slivers.
MIN_AREA = 1e-14
#: How far a clipping plane is moved off a vertex it would pass through, cell units (far below anything visible).
PLANE_NUDGE = 1e-9

# Edge labels of the 2D regions: which edges get a side wall.
_WALL_EDGE = -1
_INNER_EDGE = -2


def _clip(points: np.ndarray, labels: np.ndarray, a: float, b: float, c: float, label: int):
    """Sutherland–Hodgman: keep a·x + b·z + c ≤ 0 of a convex polygon; new edges get ``label``.

    ``labels[i]`` belongs to the edge from point i to point i + 1. Each edge
    emits its start point if kept, then its crossing point if it crosses; the
    crossing is computed from the edge's start whichever way it crosses, so
    two regions clipped on opposite sides of a line get the same float.
    """
    if not len(points):
        return points, labels
    d = points @ np.array([a, b]) + c
    d[np.abs(d) < ON_PLANE] = 0.0
    if np.all(d <= 0):
        return points, labels
    q, dq = np.roll(points, -1, axis=0), np.roll(d, -1)
    kept = d <= 0
    crosses = ((d < 0) & (dq > 0)) | ((d > 0) & (dq < 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(crosses, d / (d - dq), 0.0)
    crossing = points + t[:, None] * (q - points)
    # A kept start whose edge leaves along the line, or a crossing on the way out, starts an edge on the line.
    leaving = dq > 0
    start_labels = np.where(kept & leaving & (d == 0), label, labels)
    cross_labels = np.where(d < 0, label, labels)
    slots = np.stack([points, crossing], axis=1).reshape(-1, 2)
    slot_labels = np.stack([start_labels, cross_labels], axis=1).reshape(-1)
    use = np.stack([kept, crosses], axis=1).reshape(-1)
    return slots[use], slot_labels[use]


def _area(points: np.ndarray) -> float:
    if len(points) < 3:
        return 0.0
    x, z = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x * np.roll(z, -1) - np.roll(x, -1) * z))


def prism_body(polygon: np.ndarray, bottom: float, planes) -> Mesh:
    """Closed mesh of {(x, z) in polygon, bottom ≤ y ≤ min_k(a_k x + b_k z + c_k)}, outward normals.

    ``polygon`` (K, 2) is convex and anticlockwise in (x, z). Where the top comes
    down to the bottom the body is cut off there (no zero-height walls).
    """
    distinct: list[tuple[float, float, float]] = []
    for plane in planes:
        # Two planes closer than ON_PLANE would both claim the whole region: keep one.
        if all(max(abs(u - v) for u, v in zip(plane, kept, strict=True)) >= ON_PLANE for kept in distinct):
            distinct.append(tuple(float(v) for v in plane))
    planes = distinct
    points = np.asarray(polygon, dtype=np.float64)
    labels = np.full(len(points), _WALL_EDGE)
    for a, b, c in planes:
        points, labels = _clip(points, labels, -a, -b, bottom - c, _INNER_EDGE)
    if _area(points) <= MIN_AREA:
        return Mesh.empty()
    vertices, triangles, count = [], [], 0
    for k, (a, b, c) in enumerate(planes):
        region, region_labels = points, labels
        for j, (a2, b2, c2) in enumerate(planes):
            if j != k:
                region, region_labels = _clip(region, region_labels, a - a2, b - b2, c - c2, _INNER_EDGE)
        if _area(region) <= MIN_AREA:
            continue
        m = len(region)
        x, z = region[:, 0], region[:, 1]
        top_y = a * x + b * z + c
        top_y[np.abs(top_y - bottom) < ON_PLANE] = bottom
        vertices += [np.stack([x, top_y, z], axis=1), np.stack([x, np.full(m, bottom), z], axis=1)]
        top, base = count + np.arange(m), count + m + np.arange(m)
        count += 2 * m
        i = np.arange(1, m - 1)
        # Top faces +y, bottom −y; the polygon runs anticlockwise in (x, z), whose normal is −y.
        triangles += [np.stack([np.full(m - 2, top[0]), top[i + 1], top[i]], axis=1)]
        triangles += [np.stack([np.full(m - 2, base[0]), base[i], base[i + 1]], axis=1)]
        w = np.flatnonzero(region_labels == _WALL_EDGE)
        w1 = (w + 1) % m
        triangles += [np.stack([base[w], top[w1], base[w1]], axis=1), np.stack([base[w], top[w], top[w1]], axis=1)]
    return _drop_cancelling(weld(Mesh(np.concatenate(vertices), np.concatenate(triangles))))


def _drop_cancelling(mesh: Mesh) -> Mesh:
    """Remove pairs of triangles on the same three vertices facing opposite ways (a zero-height sheet)."""
    t = mesh.triangles
    if not len(t):
        return mesh
    inversions = (t[:, 0] > t[:, 1]).astype(int) + (t[:, 0] > t[:, 2]) + (t[:, 1] > t[:, 2])
    _, group, counts = np.unique(np.sort(t, axis=1), axis=0, return_inverse=True, return_counts=True)
    group = group.reshape(-1)
    pair = counts[group] == 2
    # A pair cancels when its two orderings differ in parity (one is the other reversed).
    parity_sum = np.zeros(len(counts), dtype=int)
    np.add.at(parity_sum, group, inversions % 2)
    drop = pair & (parity_sum[group] == 1)
    return Mesh(mesh.vertices, t[~drop]) if not drop.all() else Mesh.empty()


def clip_below(mesh: Mesh, level: float) -> Mesh:
    """The part of a closed, welded, outward mesh below the plane z = ``level``, capped flat.

    The cap is a fan from each cut loop's centroid, which is right for the
    star-shaped sections of a funnel.
    """
    if not len(mesh):
        return mesh
    v = mesh.vertices
    if v[:, 2].max() <= level + PLANE_NUDGE:
        return mesh
    if v[:, 2].min() >= level - PLANE_NUDGE:
        return Mesh.empty()
    while np.any(np.abs(v[:, 2] - level) < PLANE_NUDGE):
        level -= PLANE_NUDGE
    inside = v[:, 2] < level
    if inside.all():
        return mesh
    if not inside.any():
        return Mesh.empty()
    new_vertices = [v]
    crossing: dict[tuple[int, int], int] = {}
    count = len(v)

    def cross(i: int, j: int) -> int:
        nonlocal count
        key = (min(i, j), max(i, j))
        if key not in crossing:
            p, q = v[key[0]], v[key[1]]
            t = (level - p[2]) / (q[2] - p[2])
            point = p + t * (q - p)
            point[2] = level
            new_vertices.append(point[None])
            crossing[key] = count
            count += 1
        return crossing[key]

    triangles, cap_edges = [], {}
    for tri in mesh.triangles.tolist():
        flags = [bool(inside[i]) for i in tri]
        kept = sum(flags)
        if kept == 3:
            triangles.append(tri)
        elif kept:
            # Rotate so the lone vertex (inside for one kept, outside for two kept) comes first.
            lone = flags.index(kept == 1)
            a, b, c = tri[lone:] + tri[:lone]
            ab, ac = cross(a, b), cross(a, c)
            if kept == 1:
                triangles.append([a, ab, ac])
                cap_edges[ac] = ab
            else:
                triangles.append([ab, b, c])
                triangles.append([ab, c, ac])
                cap_edges[ab] = ac
    vertices = np.concatenate(new_vertices)
    extra = []
    while cap_edges:
        start, _ = next(iter(cap_edges.items()))
        loop = [start]
        while True:
            nxt = cap_edges.pop(loop[-1])
            if nxt == start:
                break
            loop.append(nxt)
        centre = len(vertices) + len(extra)
        extra.append(vertices[loop].mean(axis=0))
        triangles += [[centre, loop[i], loop[(i + 1) % len(loop)]] for i in range(len(loop))]
    if extra:
        vertices = np.concatenate([vertices, np.array(extra)])
    return weld(Mesh(vertices, np.array(triangles)))
