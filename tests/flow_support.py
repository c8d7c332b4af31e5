"""Helpers shared by the flow-network tests (no tests here): orientations by wanted directions, the link rule."""

from __future__ import annotations

import math

from catchwater_model import orientation
from catchwater_model.parts import by_name
from catchwater_model.world import Link, PlacedPart, World
from catchwater_sim.flow import FlowNetwork, FlowResult

#: Relative tolerance of the water ledger, per the flow network's contract.
LEDGER_TOLERANCE = 1e-9

#: Big enough for every test structure; links depend on the parts alone.
WORLD_SIZE_FOR_LINKS = (16, 16, 12)

#: Who placed the test parts (the network does not read it).
OWNER = 1

EAST, WEST, NORTH, SOUTH, UP, DOWN = (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)


def orientation_for(type_name: str, wanted: dict[int, tuple[int, int, int]]) -> int:
    """The first orientation that turns connector k of the part to ``wanted[k]`` (and a catcher's mouth up)."""
    return orientation.pointing(by_name(type_name), wanted)


def part(pid: int, type_name: str, cell, wanted: dict[int, tuple[int, int, int]] | None = None) -> PlacedPart:
    return PlacedPart(pid, by_name(type_name), tuple(cell), orientation_for(type_name, wanted or {}), owner=OWNER)


def links_by_rule(parts: list[PlacedPart]) -> list[Link]:
    """The game's own link rule, from :class:`catchwater_model.world.World`."""
    return World.from_parts(WORLD_SIZE_FOR_LINKS, parts).links()


def build(parts: list[PlacedPart], world_size=(4, 4, 3), zones=(), params=None) -> FlowNetwork:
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
