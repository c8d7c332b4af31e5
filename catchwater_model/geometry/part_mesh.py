"""Every catalogue part as meshes: skins, closed wall, bore, transducer and mouths.

Geometry is generated in cell units (the cell edge is 1; parts.PIPE_RADIUS and
parts.WALL_THICKNESS are given for a 1 m cell) and scaled by the cell size
when placed, so a part always fills its cell the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .. import orientation as rotations
from ..parts import WALL_THICKNESS, PartType, by_code, by_name
from . import catcher
from .arms import Arm, arms_of
from .mesh import GeometryError, Mesh, concat, weld
from .sliced_cylinder import CLEAN_END_Y, annulus, check_sections, fan, rings, wall

#: Section count used when none is given: smooth enough to look round, few enough for ~40 parts.
DEFAULT_SECTIONS = 32


@dataclass(frozen=True, eq=False)
class Mouth:
    """A connector mouth: ``centre`` on the cell face, outward unit ``direction``, bore ``radius`` (m or cell units)."""

    connector: int
    centre: np.ndarray
    direction: np.ndarray
    radius: float


@dataclass(frozen=True, eq=False)
class PartMesh:
    """The meshes of one part.

    ``outer``: outer skin, normals out into the air. ``inner``: inner skin,
    normals into the bore (and into a catcher's funnel). ``solid``: the closed
    wall (both skins, the rings at the mouths, a catcher's rim), normals out of
    the wall material everywhere; these are the water-stopping surfaces.
    ``bore``: the closed space water can fill, capped flat at the mouths and at
    a catcher's top. ``transducer``: the disc across a catcher's outlet, normal down the
    outlet (empty for pipes). ``funnel``: a catcher's closed funnel space above
    the transducer (empty for pipes). ``mouths``: one per connector.
    """

    name: str
    outer: Mesh
    inner: Mesh
    solid: Mesh
    bore: Mesh
    transducer: Mesh
    funnel: Mesh
    mouths: tuple[Mouth, ...]

    def transformed(self, rotation, translation, scale: float) -> PartMesh:
        r = np.asarray(rotation, dtype=np.float64)
        t = np.asarray(translation, dtype=np.float64)

        def move(m: Mesh) -> Mesh:
            return m.transformed(r, t, scale)

        mouths = tuple(
            Mouth(m.connector, scale * (r @ m.centre) + t, r @ m.direction, scale * m.radius) for m in self.mouths
        )
        return PartMesh(
            self.name,
            move(self.outer),
            move(self.inner),
            move(self.solid),
            move(self.bore),
            move(self.transducer),
            move(self.funnel),
            mouths,
        )


def part_type(type_name):
    """The catalogue entry for a part name (str), a message type code (int) or a ``PartType`` itself."""
    if isinstance(type_name, PartType):
        return type_name
    if isinstance(type_name, str):
        return by_name(type_name)
    return by_code(type_name)


def _arm_pieces(arm: Arm, radius: float, n: int, outer_setback: float):
    """Inner skin, outer skin, mouth ring and bore pieces of one arm, in the part frame."""
    q = arm.rotation
    inner_r, outer_r = radius, radius + WALL_THICKNESS
    inner_wall = wall(inner_r, arm.cut(), n).transformed(q)
    outer_wall = wall(outer_r, arm.cut(outer_setback), n).transformed(q)
    ring = annulus(inner_r, outer_r, n).transformed(q)
    clean, _ = rings(inner_r, arm.cut(), n)
    mouth_cap = fan(clean, (0.0, CLEAN_END_Y, 0.0)).transformed(q)
    mouth = Mouth(arm.connector, q @ np.array([0.0, CLEAN_END_Y, 0.0]), q @ np.array([0.0, -1.0, 0.0]), radius)
    return inner_wall, outer_wall, ring, mouth_cap, mouth


def _seam_ring(arm: Arm, radius: float, n: int, setback: float) -> np.ndarray:
    _, cut_end = rings(radius, arm.cut(setback), n)
    return catcher.by_angle_about_vertical(cut_end @ arm.rotation.T)


@lru_cache(maxsize=64)
def _build(name: str, n: int) -> PartMesh:
    part = by_name(name)
    arms = arms_of(part)
    setback = catcher.OUTER_SETBACK if part.is_catcher else 0.0
    pieces = [_arm_pieces(arm, part.radius, n, setback) for arm in arms]
    inner = [p[0].flipped() for p in pieces]
    outer = [p[1] for p in pieces]
    wall_extra = [p[2] for p in pieces]
    bore = [p[0] for p in pieces] + [p[3] for p in pieces]
    transducer = funnel = Mesh.empty()
    if part.is_catcher:
        if part.mouth != (0, 0, 1) or len(arms) != 1:
            raise GeometryError(f"catcher {name!r} must have its mouth up and one connector")
        arm = arms[0]
        inner_top = catcher.square_ring(
            catcher.RIM_HALF_SIDE - WALL_THICKNESS, catcher.RIM_HEIGHT - catcher.RIM_BEVEL, n
        )
        outer_top = catcher.square_ring(catcher.RIM_HALF_SIDE, catcher.RIM_HEIGHT, n)
        inner_seam = _seam_ring(arm, part.radius, n, 0.0)
        outer_seam = _seam_ring(arm, part.radius + WALL_THICKNESS, n, setback)
        inner_funnel = catcher.loft(inner_top, inner_seam)
        inner.append(inner_funnel.flipped())
        outer.append(catcher.loft(outer_top, outer_seam))
        wall_extra.append(catcher.rim(outer_top, inner_top))
        top_cap = fan(inner_top, (0.0, 0.0, inner_top[0, 2]))
        bore += [inner_funnel, top_cap]
        _, cut_end = rings(part.radius, arm.cut(), n)
        centre = (0.0, float(arm.cut()(0.0, 0.0)), 0.0)
        transducer = fan(cut_end, centre).transformed(arm.rotation)
        funnel = weld(concat([inner_funnel, top_cap, transducer]))
    inner_mesh = weld(concat(inner))
    outer_mesh = weld(concat(outer))
    return PartMesh(
        name=name,
        outer=outer_mesh,
        inner=inner_mesh,
        solid=weld(concat([outer_mesh, inner_mesh, *wall_extra])),
        bore=weld(concat(bore)),
        transducer=transducer,
        funnel=funnel,
        mouths=tuple(p[4] for p in pieces),
    )


def part_mesh(type_name, n: int = DEFAULT_SECTIONS) -> PartMesh:
    """The meshes of a part in its own frame (cell units, centre at the origin), ``n`` sections round the pipe."""
    return _build(part_type(type_name).name, check_sections(n))


def check_cell(cell) -> tuple[int, int, int]:
    try:
        values = tuple(cell)
    except TypeError:
        raise GeometryError(f"cell must be three integers, got {cell!r}") from None
    if len(values) != 3 or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in values):
        raise GeometryError(f"cell must be three integers, got {cell!r}")
    return tuple(int(v) for v in values)


def check_cell_size(cell_size) -> float:
    try:
        size = float(cell_size)
    except (TypeError, ValueError):
        raise GeometryError(f"cell size must be a number of metres, got {cell_size!r}") from None
    if not math.isfinite(size) or size <= 0:
        raise GeometryError(f"cell size must be a positive finite length in metres, got {cell_size!r}")
    return size


def cell_centre(cell, cell_size: float) -> np.ndarray:
    """World position (m) of the centre of cell (i, j, k): ((i + ½)c, (j + ½)c, (k + ½)c)."""
    return (np.asarray(check_cell(cell), dtype=np.float64) + 0.5) * check_cell_size(cell_size)


def placed_mesh(type_name, cell, orientation: int, cell_size: float = 1.0, n: int = DEFAULT_SECTIONS) -> PartMesh:
    """The meshes of a part placed in ``cell`` with one of the 24 orientations, world coordinates in metres.

    A value, kept for the parts of a game: every world revision asks again for the parts that did not move.
    """
    return _placed_mesh(
        part_type(type_name).name,
        check_cell(cell),
        rotations.check_index(orientation),
        check_cell_size(cell_size),
        check_sections(n),
    )


@lru_cache(maxsize=2048)
def _placed_mesh(name: str, cell: tuple[int, int, int], orientation: int, size: float, n: int) -> PartMesh:
    mesh = _build(name, n).transformed(rotations.matrix(orientation).astype(np.float64), cell_centre(cell, size), size)
    for mouth in mesh.mouths:
        mouth.centre.setflags(write=False)
        mouth.direction.setflags(write=False)
    return mesh
