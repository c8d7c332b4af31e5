"""Part geometry: every pipe part and catcher generated from sliced cylinders, and the water inside them.

Pure numpy; the same meshes feed the viewer and the simulation's collision
surfaces. Lengths are metres in the world and
cell units in a part's own frame (cell edge 1, centre at the origin, REP-103
axes); a placed part is scaled by the cell size. Every mesh is a
:class:`Mesh`: ``vertices`` (N, 3) float64, ``triangles`` (M, 3) int32,
corners anticlockwise seen from the side the normal points to.

Public API
----------
``part_mesh(type_name, n=32) -> PartMesh``
    A part in its own frame. ``type_name`` is a catalogue name (or a
    ``Part.TYPE_*`` code); ``n`` sections round the pipe, a multiple of 8.
    ``PartMesh`` holds ``outer`` and ``inner`` (the two skins, open surfaces),
    ``solid`` (the closed wall: skins, mouth rings and catcher rim), ``bore``
    (the closed space water can fill), ``transducer`` and ``funnel`` (catchers
    only) and ``mouths`` (connector, centre, outward direction, radius).
``placed_mesh(type_name, cell, orientation, cell_size=1.0, n=32) -> PartMesh``
    The same in world coordinates, for cell (i, j, k) and orientation 0..23.
``collision_surfaces(placed_parts, cell_size=1.0, n=16) -> Surfaces``
    ``triangles`` (M, 3, 3), unit ``normals`` (M, 3) pointing to where water
    may be (into the bore, out into the air, into a funnel), ``part_ids`` (M,).
``transducers(placed_parts, cell_size=1.0, n=16) -> Surfaces``
    Each catcher's transducer, the disc across its outlet, normals down the outlet: particles crossing it
    along the normal are counted and removed.
``water_mesh(type_name, orientation, fill, cell=(0, 0, 0), cell_size=1.0, n=32) -> Mesh``
    The closed water body of a part whose bore is ``fill`` (0..1 of its
    volume) full, in world coordinates; ``level_for_fill`` gives the water
    level it implies and ``part_water`` the body for a given level.

``placed_parts`` is an iterable of :class:`catchwater_model.world.PlacedPart`
(only ``id``, ``type``, ``cell`` and ``orientation`` are read).
"""

from .mesh import GeometryError, Mesh
from .part_mesh import DEFAULT_SECTIONS, Mouth, PartMesh, cell_centre, part_mesh, placed_mesh
from .pipe_water import level_for_fill, level_range, part_water, water_mesh
from .surfaces import (
    COLLISION_SECTIONS,
    Surfaces,
    collision_surfaces,
    transducers,
)

__all__ = [
    "COLLISION_SECTIONS",
    "DEFAULT_SECTIONS",
    "GeometryError",
    "Mesh",
    "Mouth",
    "PartMesh",
    "Surfaces",
    "cell_centre",
    "collision_surfaces",
    "level_for_fill",
    "level_range",
    "part_mesh",
    "part_water",
    "placed_mesh",
    "transducers",
    "water_mesh",
]
