"""Helpers shared by the flow-network tests (no tests here): orientations by wanted directions, the link rule."""

from __future__ import annotations

import math

from catchwater_game import orientation
from catchwater_game.parts import by_name
from catchwater_game.world import PlacedPart, World
from catchwater_sim.flow import FlowNetwork, FlowResult, LinkSpec, PartSpec

#: Relative tolerance of the water ledger, per the flow network's contract.
LEDGER_TOLERANCE = 1e-9

#: Big enough for every test structure; links depend on the parts alone.
WORLD_SIZE_FOR_LINKS = (16, 16, 12)

EAST, WEST, NORTH, SOUTH, UP, DOWN = (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)


def orientation_for(type_name: str, wanted: dict[int, tuple[int, int, int]]) -> int:
    """The first of the 24 orientations that turns connector k of the part to ``wanted[k]`` for every k
    (and a catcher's mouth up)."""
    part_type = by_name(type_name)
    for index in range(orientation.COUNT):
        if part_type.is_catcher and orientation.rotate(index, part_type.mouth) != UP:
            continue
        if all(orientation.rotate(index, part_type.connectors[k]) == d for k, d in wanted.items()):
            return index
    raise ValueError(f"no orientation of {type_name} gives {wanted}")


def part(pid: int, type_name: str, cell, wanted: dict[int, tuple[int, int, int]] | None = None) -> PartSpec:
    return PartSpec(pid, type_name, tuple(cell), orientation_for(type_name, wanted or {}))


def links_by_rule(parts: list[PartSpec]) -> list[LinkSpec]:
    """The game's own link rule, from :class:`catchwater_game.world.World`."""
    placed = [PlacedPart(p.id, by_name(p.type), p.cell, p.orientation, owner=0) for p in parts]
    return [LinkSpec(*link) for link in World.from_parts(WORLD_SIZE_FOR_LINKS, placed).links()]


def build(parts: list[PartSpec], world_size=(4, 4, 3), zones=(), params=None) -> FlowNetwork:
    return FlowNetwork(parts, links_by_rule(parts), world_size, zones, params)


def assert_ledger(result: FlowResult, released: float = 0.0) -> None:
    """volume in = Δstored + delivered + emitted (+ what a rebuild released), to 1e-9 relative."""
    scale = max(result.volume_in, result.stored_before, result.stored_after, released)
    residual = result.ledger_residual - released
    assert abs(residual) <= LEDGER_TOLERANCE * scale + 1e-300, (residual, scale)


def run(net: FlowNetwork, steps: int, dt: float, transducers=None, mouths=None) -> FlowResult:
    result = None
    for _ in range(steps):
        result = net.step(dt, transducers, mouths)
        assert_ledger(result)
    return result


def emission_at(result: FlowResult, pid: int, connector: int):
    found = [e for e in result.emissions if e.part_id == pid and e.connector == connector]
    assert len(found) <= 1
    return found[0] if found else None


def close(a: float, b: float, rel: float = 1e-9) -> bool:
    return math.isclose(a, b, rel_tol=rel, abs_tol=1e-15)
