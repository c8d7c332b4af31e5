"""Gallery: every part, and the water in it at a few fills, logged to Rerun for a look.

    python -m viz.gallery --save gallery.rrd
    python -m viz.gallery            # opens the native viewer

Parts stand in a row along x, each drawn as its transparent wall so the inner
skin shows through; behind each part, one copy per fill level holds the water.
"""

from __future__ import annotations

import argparse

import numpy as np
import rerun as rr

from catchwater_model import orientation
from catchwater_model.geometry.mesh import GeometryError, Mesh
from catchwater_model.geometry.part_mesh import part_mesh
from catchwater_model.geometry.pipe_water import level_for_fill, part_water
from catchwater_model.parts import CATALOGUE

APPLICATION_ID = "catchwater_gallery"
PARTS_PATH = "gallery/parts"
WATER_PATH = "gallery/water"
#: Fills shown for every part (fraction of the bore volume).
FILLS = (0.25, 0.5, 0.75)
#: Distance between neighbouring exhibits, metres (a cell is 1 m).
SPACING = 1.5
#: Orientation each part is shown in (default: as catalogued). Upright, a straight pipe's water is only a shorter
#: cylinder, so it lies along x (a quarter turn about y) to show the paper's partial-cylinder shape.
ORIENTATIONS = {"straight": orientation.quarter_turn(1)}
#: RGBA colours: a see-through grey wall and water blue.
WALL_COLOUR = (200, 200, 210, 90)
WATER_COLOUR = (40, 110, 230, 200)


def part_path(name: str) -> str:
    return f"{PARTS_PATH}/{name}"


def water_path(name: str, fill: float) -> str:
    return f"{WATER_PATH}/{name}/{fill:g}"


def _mesh3d(mesh: Mesh, colour) -> rr.Mesh3D:
    vertices = mesh.vertices
    normals = np.zeros_like(vertices)
    np.add.at(normals, mesh.triangles.reshape(-1), np.repeat(mesh.normals(), 3, axis=0))
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    return rr.Mesh3D(
        vertex_positions=vertices, triangle_indices=mesh.triangles, vertex_normals=normals, albedo_factor=colour
    )


def log_gallery(rec: rr.RecordingStream, n: int = 32) -> None:
    """Log every catalogue part and its water at ``FILLS`` as static entities."""
    rec.log("gallery", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for column, name in enumerate(CATALOGUE):
        o = ORIENTATIONS.get(name, 0)
        rotation = orientation.matrix(o).astype(np.float64)
        wall = part_mesh(name, n).solid.transformed(rotation)
        rec.log(part_path(name), rr.Transform3D(translation=(column * SPACING, 0.0, 0.0)), static=True)
        rec.log(part_path(name), _mesh3d(wall, WALL_COLOUR), static=True)
        for row, fill in enumerate(FILLS, start=1):
            water = part_water(name, o, level_for_fill(name, o, fill, n), n)
            path = water_path(name, fill)
            rec.log(path, rr.Transform3D(translation=(column * SPACING, row * SPACING, 0.0)), static=True)
            rec.log(path, _mesh3d(water, WATER_COLOUR), static=True)
            rec.log(f"{path}/wall", _mesh3d(wall, WALL_COLOUR), static=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--save", metavar="PATH", help="write the recording to this .rrd file instead of a viewer")
    parser.add_argument("--sections", type=int, default=32, help="sections round each pipe (a multiple of 8)")
    args = parser.parse_args(argv)
    try:
        part_mesh(next(iter(CATALOGUE)), args.sections)
    except GeometryError as exc:
        parser.error(str(exc))
    rec = rr.RecordingStream(APPLICATION_ID)
    if args.save:
        rec.save(args.save)
    else:
        rec.spawn()
    log_gallery(rec, args.sections)
    rec.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
