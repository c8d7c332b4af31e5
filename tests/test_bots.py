"""Bot strategies, without ROS: only legal placements, and greedy plays to win (catch rivals' rain, pipe it home)."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from catchwater_game.players.bots import STRATEGIES, greedy_strategy, random_strategy
from catchwater_model import orientation
from catchwater_model.parts import CATALOGUE
from catchwater_model.world import World, ground_zones

UP, DOWN = (0, 0, 1), (0, 0, -1)


def _world_dirs(placement) -> set[tuple[int, int, int]]:
    kind = CATALOGUE[placement.part]
    return {orientation.rotate(placement.orientation, c) for c in kind.connectors}


def _play(world, zones, strategies, turns, seed):
    """Alternate the players' strategies for ``turns`` turns (None: a pass; a round of passes ends it);
    every placement must be legal."""
    rng = random.Random(seed)
    passes = 0
    for turn in range(turns):
        mine = zones[turn % len(zones)]
        rivals = [z for z in zones if z is not mine]
        placement = strategies[turn % len(zones)](world, mine, rivals, rng)
        if placement is None:
            passes += 1
            if passes == len(zones):
                return
            continue
        passes = 0
        verdict = world.can_place(placement.part, placement.cell, placement.orientation)
        assert verdict.ok, (placement, verdict.reason)
        world.place(placement.part, placement.cell, placement.orientation, owner=mine.owner)


@pytest.mark.parametrize("name", sorted(STRATEGIES))
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), size=st.tuples(st.integers(2, 5), st.integers(1, 4), st.integers(1, 4)))
def test_every_strategy_only_places_legally_until_the_world_is_full(name, seed, size):
    world = World(size)
    zones = ground_zones(size, [1, 2])
    cells = size[0] * size[1] * size[2]
    _play(world, zones, [STRATEGIES[name], random_strategy], 2 * cells + 2, seed)
    assert len(world.parts) == cells, "the random player gave up while free cells were left"
    assert STRATEGIES[name](world, zones[0], zones[1:], random.Random(seed)) is None


def test_greedy_passes_when_nothing_useful_is_left_though_cells_are_free():
    world = World((4, 1, 2))
    zones = ground_zones((4, 1, 2), [1, 2])
    for i in (2, 3):  # the rival's columns are full: no rain there to catch or steal
        for k in (0, 1):
            world.place("straight", (i, 0, k), 0, owner=2)
    assert greedy_strategy(world, zones[0], zones[1:], random.Random(1)) is None
    assert random_strategy(world, zones[0], zones[1:], random.Random(1)) is not None


def test_greedy_covers_a_rival_catcher_and_pipes_it_home_by_the_shortest_way():
    # 4 x 2 x 3 world: my zone (owner 1) is i in [0, 2), the rival's (owner 2) i in [2, 4).
    world = World((4, 2, 3))
    mine, rival = ground_zones(world.size, [1, 2])
    world.place("vertical_catcher", (2, 0, 0), 0, owner=2)
    rng = random.Random(7)

    cover = greedy_strategy(world, mine, [rival], rng)
    # Right above the rival's catcher, mouth up; the side connector toward my zone is the only 2-part way home.
    assert (cover.part, cover.cell) == ("horizontal_catcher", (2, 0, 1))
    assert orientation.rotate(cover.orientation, CATALOGUE["horizontal_catcher"].mouth) == UP
    assert _world_dirs(cover) == {(-1, 0, 0)}
    world.place(cover.part, cover.cell, cover.orientation, owner=1)

    elbow = greedy_strategy(world, mine, [rival], rng)
    assert (elbow.part, elbow.cell) == ("elbow", (1, 0, 1))
    assert _world_dirs(elbow) == {(1, 0, 0), DOWN}
    world.place(elbow.part, elbow.cell, elbow.orientation, owner=1)

    drain = greedy_strategy(world, mine, [rival], rng)
    assert (drain.part, drain.cell) == ("straight", (1, 0, 0))
    assert _world_dirs(drain) == {UP, DOWN}
    placed = world.place(drain.part, drain.cell, drain.orientation, owner=1)
    # The three are linked in a chain, and the last one's down connector at z = 0 is open, over my ground.
    assert len(world.links()) == 2
    assert world.link_of(placed.id, placed.connector_facing(DOWN)) is None


def _chain_end(world, catcher):
    """Walk the pipe from a catcher's connector to its open end: (part, direction of the open connector)."""
    part, connector, seen = catcher, 0, set()
    while part.id not in seen:
        seen.add(part.id)
        direction = part.directions[connector]
        assert direction != UP, "water would have to climb"
        end = world.link_of(part.id, connector)
        if end is None:
            return part, direction
        nxt = world.parts[end.part]
        outs = [c for c in range(len(nxt.directions)) if c != end.connector]
        assert len(outs) == 1, "a greedy pipe has exactly one way on"
        part, connector = nxt, outs[0]
    raise AssertionError("the pipe runs in a loop")


@pytest.mark.parametrize("seed", range(4))
def test_greedy_against_random_drains_its_catchers_into_its_own_zone(seed):
    world = World((6, 6, 4))
    zones = ground_zones(world.size, [1, 2])
    _play(world, zones, [greedy_strategy, random_strategy], 24, seed)
    mine = zones[0]
    catchers = [p for p in world.owned_by(1) if p.type.is_catcher]
    assert catchers, "greedy built no catcher"
    delivering = 0
    for catcher in catchers:
        part, direction = _chain_end(world, catcher)
        i, j, k = part.cell
        if direction == DOWN and k == 0:
            assert mine.min_cell[0] <= i < mine.max_cell[0] and mine.min_cell[1] <= j < mine.max_cell[1]
            delivering += 1
            continue
        # Not home yet: either the pipe is the one in the making or a rival's part blocks its open end.
        ahead = world.part_at(tuple(a + d for a, d in zip(part.cell, direction, strict=True)))
        in_making = catcher is catchers[-1]
        assert in_making or (ahead is not None and ahead.owner != 1), (catcher, part, direction)
    assert delivering >= 1
    # It catches rain over the rival's ground, or right above a rival's catcher, never on its own ground.
    for c in catchers:
        assert not (mine.min_cell[0] <= c.cell[0] < mine.max_cell[0]) or c.cell[2] > 0
