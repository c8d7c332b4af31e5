"""Small worlds for the simulation's tests, built with the game's own World (so links are the game's).

Each builder returns a :class:`catchwater_sim.world_spec.WorldSpec`; :func:`world_msg` turns one into the
``World`` message the game would publish.
"""

from __future__ import annotations

import math

import numpy as np

from catchwater_game.server import messages
from catchwater_model import orientation
from catchwater_model.geometry import COLLISION_SECTIONS
from catchwater_model.parts import PIPE_RADIUS, WALL_THICKNESS, by_name
from catchwater_model.world import World, Zone
from catchwater_sim.world_spec import WorldSpec, from_world


def facing(part: str, directions) -> int:
    """The first orientation index that turns ``part``'s connectors into exactly ``directions``."""
    wanted = {tuple(d) for d in directions}
    for index in range(orientation.COUNT):
        if {orientation.rotate(index, c) for c in by_name(part).connectors} == wanted:
            return index
    raise ValueError(f"no orientation turns {part} to {wanted}")


def strips(size, owners) -> list[Zone]:
    """One zone per owner: ground columns i in [a, b) for each (owner, a, b)."""
    return [Zone(owner, (a, 0), (b, size[1])) for owner, a, b in owners]


def build(size, parts, zones, owner: int = 1) -> WorldSpec:
    world = World(size)
    for name, cell, orient in parts:
        world.place(name, cell, orient, owner=owner)
    return from_world(world, zones)


def catcher_over_pipe() -> WorldSpec:
    """3 × 1 × 2: a catcher in the middle column over a straight pipe to the ground of zone 2."""
    size = (3, 1, 2)
    parts = [("vertical_catcher", (1, 0, 1), 0), ("straight", (1, 0, 0), 0)]
    return build(size, parts, strips(size, [(1, 0, 1), (2, 1, 2), (3, 2, 3)]))


def tee_split() -> WorldSpec:
    """5 × 1 × 3: a catcher over a tee whose two level arms turn down through elbows and pipes to zones 1 and 3."""
    size = (5, 1, 3)
    parts = [
        ("vertical_catcher", (2, 0, 2), 0),
        ("tee", (2, 0, 1), 0),
        ("elbow", (1, 0, 1), facing("elbow", [(1, 0, 0), (0, 0, -1)])),
        ("elbow", (3, 0, 1), facing("elbow", [(-1, 0, 0), (0, 0, -1)])),
        ("straight", (1, 0, 0), 0),
        ("straight", (3, 0, 0), 0),
    ]
    return build(size, parts, strips(size, [(1, 0, 2), (2, 2, 3), (3, 3, 5)]))


def open_elbow() -> WorldSpec:
    """4 × 1 × 3: a catcher over an elbow whose arm opens level towards +x at (2, 0.5, 1.5)."""
    size = (4, 1, 3)
    parts = [("vertical_catcher", (1, 0, 2), 0), ("elbow", (1, 0, 1), 0)]
    return build(size, parts, strips(size, [(1, 0, 2), (2, 2, 4)]))


def pipes_in_the_rain() -> WorldSpec:
    """3 × 2 × 3: straight pipes only: one upright with an open top (catching rain) and open bottom above a
    level pipe along x, one level along y, one upright to the ground."""
    size = (3, 2, 3)
    along_x = facing("straight", [(1, 0, 0), (-1, 0, 0)])
    along_y = facing("straight", [(0, 1, 0), (0, -1, 0)])
    parts = [
        ("straight", (1, 0, 2), 0),
        ("straight", (1, 0, 1), along_x),
        ("straight", (0, 1, 1), along_y),
        ("straight", (2, 1, 0), 0),
    ]
    return build(size, parts, strips(size, [(1, 0, 2), (2, 2, 3)]))


def _pipe_coordinates(positions: np.ndarray, part) -> tuple[np.ndarray, np.ndarray]:
    """(distance along the axis from the cell's centre, distance from the axis) in m of each particle."""
    axis = np.array(orientation.rotate(part.orientation, (0, 0, 1)), dtype=float)
    rel = positions - (np.array(part.cell, dtype=float) + 0.5)
    along = rel @ axis
    return along, np.linalg.norm(rel - along[:, None] * axis, axis=1)


def inside_a_pipe_wall(positions: np.ndarray, world: WorldSpec) -> int:
    """Particles (N, 3) m strictly inside the wall material of a straight pipe of ``world``: between the inner
    skin's circle (r) and the outer skin's inscribed polygon (faces at (r + wall)·cos(π/n)), within its length."""
    outer_faces = (PIPE_RADIUS + WALL_THICKNESS) * math.cos(math.pi / COLLISION_SECTIONS)
    bad = 0
    for part in world.parts:
        if part.type.name == "straight":
            along, radial = _pipe_coordinates(positions, part)
            bad += int(np.count_nonzero((np.abs(along) < 0.5) & (radial > PIPE_RADIUS) & (radial < outer_faces)))
    return bad


def near_a_pipe_wall(positions: np.ndarray, world: WorldSpec, margin: float = 0.1) -> int:
    """Particles (N, 3) m within ``margin`` of a straight pipe's wall (either side), within its length: the ones
    a wall check is about."""
    outer = PIPE_RADIUS + WALL_THICKNESS
    count = 0
    for part in world.parts:
        if part.type.name == "straight":
            along, radial = _pipe_coordinates(positions, part)
            near = (radial > PIPE_RADIUS - margin) & (radial < outer + margin)
            count += int(np.count_nonzero((np.abs(along) < 0.5) & near))
    return count


def world_msg(spec: WorldSpec, revision: int | None = None):
    """The ``World`` message of ``spec`` (stamped 0), as the game node would publish it."""

    revision = spec.revision if revision is None else revision
    return messages.world_of(revision, spec.size, spec.cell_size, spec.parts, spec.links, spec.zones)
