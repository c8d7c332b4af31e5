"""Where a catcher's water goes, told before the rain (flow.destinations), against the flow network itself.

The network is stepped with a steady trickle into the catcher's transducer until the flow is steady; the
share each way out takes of what it delivered, spilled and stored over the last stretch must be the share
``ways_out`` told. Water is only ever routed, never made up, so the comparison holds on any structure the
link rule allows (hypothesis draws them), and on the steal a player builds.
"""

from __future__ import annotations

import math

from flow_support import links_by_rule
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from catchwater_model import orientation
from catchwater_model.parts import CATALOGUE
from catchwater_model.world import PlacedPart, World, Zone
from catchwater_sim.flow import RIM, FlowNetwork, FlowParams
from catchwater_sim.flow.destinations import GROUND, HELD, SPILL, ways_out

SIZE = (4, 4, 4)
ZONES = (Zone(1, (0, 0), (2, 4)), Zone(2, (2, 0), (4, 3)))  # cells i = 2..3, j = 3 are nobody's
#: A trickle (m³/s): far below any part's capacity, so nothing backs up within the run.
TRICKLE = 2e-6
DT, STEPS, MEASURED = 0.1, 900, 300


def _measured_shares(net: FlowNetwork, source: int) -> dict[tuple, float]:
    """Share of what the last MEASURED steps moved, per way out keyed as ways_out keys them."""
    totals: dict[tuple, float] = {}
    stored_before = None
    for n in range(STEPS):
        result = net.step(DT, {source: TRICKLE})
        if n == STEPS - MEASURED:
            stored_before = dict(net.stored)
        if n < STEPS - MEASURED:
            continue
        for owner, volume in result.delivered.items():
            totals[("ground", owner)] = totals.get(("ground", owner), 0.0) + volume
        if result.delivered_unowned:
            totals[("ground", None)] = totals.get(("ground", None), 0.0) + result.delivered_unowned
        for e in result.emissions:
            assert e.connector != RIM, "the trickle overflowed a rim: the run is not the steady flow it means to be"
            cell = tuple(int(math.floor(p + 0.5 * d)) for p, d in zip(e.position, e.direction, strict=True))
            totals[("spill", cell)] = totals.get(("spill", cell), 0.0) + e.volume
    for pid, stored in net.stored.items():
        if stored - stored_before[pid] > 1e-15:
            cell = tuple(net.topology.nodes[pid].part.cell)
            totals[("held", cell)] = totals.get(("held", cell), 0.0) + stored - stored_before[pid]
    moved = math.fsum(totals.values())
    return {key: volume / moved for key, volume in totals.items()}


def _told_shares(net: FlowNetwork, source: int) -> dict[tuple, float]:
    told: dict[tuple, float] = {}
    for way in ways_out(net.topology, source):
        key = {GROUND: ("ground", way.owner), SPILL: ("spill", way.cell), HELD: ("held", way.cell)}[way.kind]
        told[key] = told.get(key, 0.0) + way.share
    return told


def _assert_told_as_run(parts: list[PlacedPart], source: int) -> None:
    net = FlowNetwork(parts, links_by_rule(parts), SIZE, ZONES, FlowParams())
    told, ran = _told_shares(net, source), _measured_shares(net, source)
    assert math.isclose(sum(told.values()), 1.0, rel_tol=1e-12)
    # A part still filling towards its steady depth holds a little of the measured water: 2 % slack.
    assert set(told) >= {key for key, share in ran.items() if share > 0.02}, (told, ran)
    for key, share in told.items():
        assert abs(ran.get(key, 0.0) - share) < 0.02, (key, told, ran)


def _placed(world: World, name: str, cell, wanted=None, owner: int = 1) -> PlacedPart:
    part = CATALOGUE[name]
    turn = orientation.pointing(part, wanted or {})
    return world.place(part, cell, turn, owner=owner)


def test_a_catcher_over_the_rivals_ground_piped_home_is_told_as_reaching_ones_own_ground():
    world = World(SIZE)
    thief = _placed(world, "vertical_catcher", (2, 1, 2))  # above player 2's ground
    _placed(world, "elbow", (2, 1, 1), {0: (0, 0, 1), 1: (-1, 0, 0)})
    _placed(world, "elbow", (1, 1, 1), {0: (1, 0, 0), 1: (0, 0, -1)})
    _placed(world, "straight", (1, 1, 0))  # down onto player 1's ground
    topology = FlowNetwork(list(world.parts.values()), world.links(), SIZE, ZONES).topology
    (way,) = ways_out(topology, thief.id)
    assert (way.kind, way.owner, way.share, way.parts) == (GROUND, 1, 1.0, 4)
    _assert_told_as_run(list(world.parts.values()), thief.id)


def test_a_tee_splits_evenly_and_an_open_end_spills_onto_the_part_below():
    world = World(SIZE)
    source = _placed(world, "vertical_catcher", (1, 1, 3))
    _placed(world, "tee", (1, 1, 2), {0: (0, 0, 1), 1: (1, 0, 0), 2: (-1, 0, 0)})  # in from above, out both ways
    _placed(world, "elbow", (2, 1, 2), {0: (-1, 0, 0), 1: (0, 0, -1)})  # east, then down: open below
    below = _placed(world, "vertical_catcher", (2, 1, 0), owner=2)  # the rival's catcher under that mouth
    ways = {(w.kind, w.cell): w for w in ways_out(FlowNetwork(list(world.parts.values()), world.links(), SIZE,
                                                              ZONES).topology, source.id)}  # fmt: skip
    assert ways[(SPILL, (2, 1, 1))].onto == below.id and ways[(SPILL, (2, 1, 1))].share == 0.5
    assert ways[(SPILL, (0, 1, 2))].onto == 0 and ways[(SPILL, (0, 1, 2))].owner == 1
    _assert_told_as_run(list(world.parts.values()), source.id)


placements = st.lists(
    st.tuples(
        st.sampled_from([(i, j, k) for i in range(SIZE[0]) for j in range(SIZE[1]) for k in range(SIZE[2])]),
        st.sampled_from(tuple(CATALOGUE)),
        st.integers(0, orientation.COUNT - 1),
    ),
    min_size=1,
    max_size=14,
    unique_by=lambda p: p[0],
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(placements, st.data())
def test_on_any_structure_the_told_shares_are_the_networks(placed, data):
    parts = [PlacedPart(10 + n, CATALOGUE[t], cell, o, owner=1) for n, (cell, t, o) in enumerate(placed)]
    catchers = [p.id for p in parts if p.type.is_catcher]
    if not catchers:
        parts.append(PlacedPart(99, CATALOGUE["vertical_catcher"], (3, 3, 3), 0, owner=1))
        catchers = [99] if not any(p.cell == (3, 3, 3) for p in parts[:-1]) else []
    if not catchers:
        return
    _assert_told_as_run(parts, data.draw(st.sampled_from(catchers)))
