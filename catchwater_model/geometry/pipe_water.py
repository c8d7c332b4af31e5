"""The water in a partly full part, as closed meshes.

The water surface is one horizontal plane at height ``level`` (cell units
above the part centre, world up), as in communicating vessels. Each arm's water is built
in the arm's own frame by the paper's partial-cylinder algorithm, chosen by
where world-down points in that frame (r = o·q applied to the axes):

- down along +Y (the arm points up, its mouth on top): the water sits at the cut
  end, from y = max(−0.5, −level) to the cut — a shortened sliced cylinder;
- down along −Y (the arm points down): the water sits at the clean end, from
  y = −0.5 to min(cut, level);
- down in the XZ plane at angle b (a multiple of π/2): the wetted arc is
  θ ∈ [b − a, b + a] with a = arccos(−level / r), sampled in ``n`` sections, the
  chord between its ends the water surface.

Each arm's body is a prism over a region of the (x, z) disc between a flat
bottom and the cut (the lower envelope of planes), so it is cut into the
pieces where one plane of the cut is lowest and every face is exactly planar.
A catcher's funnel water is its funnel cavity clipped at the level.

``fill`` (0..1, as the simulation publishes it) is the fraction of the part's
bore volume holding water; :func:`level_for_fill` turns it into the level.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .. import orientation as rotations
from ..parts import by_name
from .arms import arms_of
from .clipping import clip_below, prism_body
from .mesh import GeometryError, Mesh, concat
from .part_mesh import DEFAULT_SECTIONS, cell_centre, check_cell_size, part_mesh, part_type
from .sliced_cylinder import CLEAN_END_Y, Cut, check_sections, circle_table

#: Levels sampled per part and gravity direction to invert volume(level) for fill → level.
FILL_TABLE_LEVELS = 33
#: World up.
UP = np.array([0.0, 0.0, 1.0])


def arm_water(radius: float, cut: Cut, n: int, down, level: float) -> Mesh:
    """Closed water body of one arm in its own frame for a world water ``level`` (cell units above the centre).

    ``down`` is world-down in the arm frame, a grid unit vector.
    """
    n = check_sections(n)
    down = tuple(int(round(v)) for v in down)
    circle = circle_table(n) * radius
    planes = cut.planes
    if down == (0, 1, 0):
        # Arm points up: height is −y, so water is y ≥ −level, at the cut end.
        bottom = max(CLEAN_END_Y, -level)
        return prism_body(circle, bottom, planes)
    if down == (0, -1, 0):
        # Arm points down: height is y, water from the clean end up to the level or the cut.
        if level <= CLEAN_END_Y:
            return Mesh.empty()
        return prism_body(circle, CLEAN_END_Y, [*planes, (0.0, 0.0, level)])
    if down[1] != 0 or abs(down[0]) + abs(down[2]) != 1:
        raise GeometryError(f"down direction {down!r} is not a grid unit vector")
    if level <= -radius:
        return Mesh.empty()
    if level >= radius:
        return prism_body(circle, CLEAN_END_Y, planes)
    b = math.atan2(down[2], down[0])
    a = math.acos(-level / radius)
    theta = b - a + (2 * a / n) * np.arange(n + 1)
    arc = radius * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    return prism_body(arc, CLEAN_END_Y, planes)


def _check_level(level) -> float:
    try:
        value = float(level)
    except (TypeError, ValueError):
        raise GeometryError(f"water level must be a number, got {level!r}") from None
    if not math.isfinite(value):
        raise GeometryError(f"water level must be finite, got {level!r}")
    return value


@lru_cache(maxsize=256)
def _part_water(name: str, orientation: int, level: float, n: int) -> Mesh:
    part = by_name(name)
    bodies = []
    for arm in arms_of(part):
        # The 2006 paper §3.6: the arm's rotation in the world is r = o·q.
        r = rotations.matrix(rotations.compose(orientation, arm.q)).astype(np.float64)
        body = arm_water(part.radius, arm.cut(), n, r.T @ -UP, level)
        bodies.append(body.transformed(r))
    if part.is_catcher:
        o = rotations.matrix(orientation).astype(np.float64)
        bodies.append(clip_below(part_mesh(name, n).funnel.transformed(o), level))
    return concat(bodies)


def part_water(type_name, orientation: int, level: float, n: int = DEFAULT_SECTIONS) -> Mesh:
    """Closed water mesh of a part for a water ``level`` (cell units above its centre); centre at the origin, world axes."""
    return _part_water(
        part_type(type_name).name, rotations.check_index(orientation), _check_level(level), check_sections(n)
    )


def level_range(type_name, orientation: int) -> tuple[float, float]:
    """Lowest and highest point of the part's bore above its centre (cell units) in that orientation."""
    pm = part_mesh(type_name, DEFAULT_SECTIONS)
    z = pm.bore.vertices @ rotations.matrix(orientation).astype(np.float64)[2]
    return float(z.min()), float(z.max())


@lru_cache(maxsize=128)
def _volume_table(name: str, down: tuple[int, int, int], n: int) -> tuple[np.ndarray, np.ndarray]:
    """Water volume (cell units³) at ``FILL_TABLE_LEVELS`` levels, for gravity along ``down`` in the part frame.

    The volume depends on the orientation only through where down points in
    the part, so six tables cover all 24 orientations.
    """
    index = next(i for i in range(rotations.COUNT) if rotations.rotate(i, down) == (0, 0, -1))
    low, high = level_range(name, index)
    # Dense near both ends, where the volume of a lying pipe grows like depth^1.5.
    levels = low + (high - low) * 0.5 * (1.0 - np.cos(np.linspace(0.0, math.pi, FILL_TABLE_LEVELS)))
    volumes = np.array([_part_water(name, index, float(h), n).volume() for h in levels])
    volumes[0] = 0.0
    return levels, np.maximum.accumulate(volumes)


def level_for_fill(type_name, orientation: int, fill: float, n: int = DEFAULT_SECTIONS) -> float:
    """The water level (cell units above the part centre) at which the part's bore holds ``fill`` of its volume.

    Interpolated in a table of volume against level, then one false-position
    step on the real water body, which brings the volume within a fraction of
    a percent even at small fills where the volume grows like depth^1.5.
    """
    name = part_type(type_name).name
    o = rotations.check_index(orientation)
    fill = check_fill(fill)
    n = check_sections(n)
    down = rotations.rotate(rotations.inverse(o), (0, 0, -1))
    levels, volumes = _volume_table(name, down, n)
    target = fill * volumes[-1]
    if fill in (0.0, 1.0):
        return float(levels[0] if fill == 0.0 else levels[-1])
    k = int(np.clip(np.searchsorted(volumes, target), 1, len(levels) - 1))
    (h0, h1), (v0, v1) = levels[k - 1 : k + 1], volumes[k - 1 : k + 1]
    guess = float(np.interp(target, (v0, v1), (h0, h1)))
    v_guess = _part_water(name, o, guess, n).volume()
    if v_guess < target:
        h0, v0 = guess, v_guess
    else:
        h1, v1 = guess, v_guess
    return float(np.interp(target, (v0, v1), (h0, h1))) if v1 > v0 else guess


def check_fill(fill) -> float:
    try:
        value = float(fill)
    except (TypeError, ValueError):
        raise GeometryError(f"fill must be a number between 0 and 1, got {fill!r}") from None
    if not 0.0 <= value <= 1.0:
        raise GeometryError(f"fill must be between 0 (dry) and 1 (full), got {fill!r}")
    return value


def water_mesh(
    type_name, orientation: int, fill: float, cell=(0, 0, 0), cell_size: float = 1.0, n: int = DEFAULT_SECTIONS
) -> Mesh:
    """Closed water mesh of a part ``fill`` (0..1 of its bore volume) full, placed in the world (m).

    One closed shell per arm (and one for a catcher's funnel); neighbouring
    shells touch on the planes where the arms meet.
    """
    name = part_type(type_name).name
    size = check_cell_size(cell_size)
    level = level_for_fill(name, orientation, fill, n)
    return _part_water(name, rotations.check_index(orientation), level, n).transformed(
        np.eye(3), cell_centre(cell, size), size
    )
