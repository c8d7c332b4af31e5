"""The flow network on hand-built structures, against hand-computed rates, positions and steady states."""

from __future__ import annotations

import numpy as np
import pytest
from flow_support import (
    DOWN,
    EAST,
    NORTH,
    SOUTH,
    UP,
    WEST,
    assert_ledger,
    build,
    close,
    emission_at,
    links_by_rule,
    part,
    run,
)

from catchwater_model import orientation
from catchwater_model.geometry import placed_mesh
from catchwater_model.world import World, Zone, ground_zones
from catchwater_sim.flow import RIM, FlowNetwork, FlowParams, full_bore_velocity, manning_capacity
from catchwater_sim.flow.routing import upstream_first
from catchwater_sim.flow.topology import PortKind
from catchwater_sim.world_spec import from_world

#: Cross-section of the default 0.106 m drains, m²: π × 0.106² / 4.
AREA = 0.00882473
#: Their full-bore flow by Manning, worked by hand: (1 / 0.011) × 0.00882473 m² × (0.0265 m)^(2/3) × √0.02
#: = 90.909 × 0.00882473 × 0.0888850 × 0.141421 m³/s.
CAPACITY = 0.0100845
#: Seconds to fall from rest through a catcher's arm (0.5 m) and through a 1 m part: √(2 L / 9.81).
FALL_CATCHER, FALL_PART = 0.319275, 0.451524
#: Enough steps of 0.1 s for every part here (transit at most a few seconds) to settle exactly.
SETTLE = 600
DT = 0.1


def test_default_capacity_is_mannings_full_bore_flow_of_the_drain():
    assert manning_capacity(0.106) == pytest.approx(CAPACITY, rel=1e-5)
    assert FlowParams().capacity_for(FlowParams().bore) == manning_capacity(0.106)
    assert full_bore_velocity(0.2) == pytest.approx(1.980909, rel=1e-6)


def test_catcher_straight_down_to_ground_delivers_to_the_owner_of_that_cell():
    zones = [Zone(10, (0, 0), (2, 4)), Zone(20, (2, 0), (4, 4))]
    parts = [part(1, "vertical_catcher", (3, 1, 2)), part(2, "straight", (3, 1, 1)), part(3, "straight", (3, 1, 0))]
    net = build(parts, zones=zones)
    q = 0.5 * CAPACITY
    result = run(net, SETTLE, DT, {1: q})
    assert set(result.delivered) == {20}
    assert close(result.delivered[20], q * DT)
    assert result.emissions == ()
    # Water falls through a drop: a steady flow Q holds Q × (time to fall through it).
    for pid, fall, length in ((1, FALL_CATCHER, 0.5), (2, FALL_PART, 1.0), (3, FALL_PART, 1.0)):
        assert close(result.part(pid).fill, q * fall / (AREA * length), rel=1e-5)
    assert close(net.total_stored, q * (FALL_CATCHER + 2 * FALL_PART), rel=1e-5)


def test_a_game_world_and_its_zones_feed_the_network_directly():
    world = World((4, 1, 3))
    catcher = world.place("vertical_catcher", (3, 0, 2), 0, owner=1)
    world.place("straight", (3, 0, 1), 0, owner=1)
    world.place("straight", (3, 0, 0), 0, owner=1)
    zones = ground_zones(world.size, [7, 8])  # i in [0, 2) is 7's, [2, 4) is 8's
    net = FlowNetwork(world.parts.values(), world.links(), world.size, zones)
    result = run(net, SETTLE, DT, {catcher.id: 0.005})
    assert set(result.delivered) == {8}
    assert close(result.delivered[8], 0.005 * DT)


def test_tee_under_a_catcher_splits_exactly_in_halves_every_step():
    net = build([part(1, "vertical_catcher", (1, 1, 2)), part(2, "tee", (1, 1, 1), {0: UP, 1: EAST, 2: WEST})])
    q = 0.008
    for _ in range(SETTLE):
        result = net.step(DT, {1: q})
        assert_ledger(result)
        east, west = emission_at(result, 2, 1), emission_at(result, 2, 2)
        assert (east is None) == (west is None)
        assert east is None or east.rate == west.rate
    assert east.position == (2.0, 1.5, 1.5) and east.direction == (1.0, 0.0, 0.0)
    assert west.position == (1.0, 1.5, 1.5) and west.direction == (-1.0, 0.0, 0.0)
    assert close(east.rate, q / 2)


def test_five_way_under_a_catcher_splits_four_ways():
    net = build([part(1, "vertical_catcher", (1, 1, 2)), part(2, "five_way", (1, 1, 1), {4: UP})])
    q = 0.009
    result = run(net, SETTLE, DT, {1: q})
    rates = [emission_at(result, 2, c).rate for c in range(4)]
    assert len(set(rates)) == 1
    assert close(rates[0], q / 4)
    assert result.part(2).outflow[4] == 0.0


def test_cross_fed_from_one_arm_splits_among_the_other_three():
    parts = [
        part(1, "vertical_catcher", (1, 1, 2)),
        part(2, "elbow", (1, 1, 1), {0: UP, 1: EAST}),
        part(3, "cross", (2, 1, 1), {0: EAST, 1: NORTH}),
    ]
    net = build(parts)
    q = 0.009
    result = run(net, SETTLE, DT, {1: q})
    outflow = result.part(3).outflow
    assert outflow[2] == 0.0  # the arm it is fed through
    assert outflow[0] == outflow[1] == outflow[3]
    assert close(outflow[0], q / 3)


def test_a_downward_connector_takes_all_the_flow():
    parts = [part(1, "vertical_catcher", (1, 1, 2)), part(2, "cross", (1, 1, 1), {0: EAST, 1: UP})]
    net = build(parts)
    q = 0.007
    result = run(net, SETTLE, DT, {1: q})
    (only,) = result.emissions
    assert (only.part_id, only.connector) == (2, 3)
    assert only.position == (1.5, 1.5, 1.0) and only.direction == (0.0, 0.0, -1.0)
    assert close(only.rate, q)


def test_open_elbow_emits_at_its_mouth_along_its_direction():
    parts = [part(1, "vertical_catcher", (2, 3, 2)), part(2, "elbow", (2, 3, 1), {0: UP, 1: NORTH})]
    net = build(parts, world_size=(4, 5, 3))
    q = 0.006
    result = run(net, SETTLE, DT, {1: q})
    (only,) = result.emissions
    assert (only.part_id, only.connector) == (2, 1)
    assert only.position == (2.5, 4.0, 1.5)
    assert only.direction == (0.0, 1.0, 0.0)
    assert close(only.rate, q) and close(only.volume, q * DT)


@pytest.mark.parametrize("capacity", [None, 0.005])
def test_flow_beyond_capacity_overflows_the_catcher_rim(capacity):
    cap = CAPACITY if capacity is None else capacity
    parts = [part(1, "vertical_catcher", (2, 3, 2)), part(2, "elbow", (2, 3, 1), {0: UP, 1: NORTH})]
    net = build(parts, world_size=(4, 5, 3), params=FlowParams(capacity=capacity))
    q = 3 * cap  # the level elbow passes its capacity; the rest backs up into the catcher and over its rim
    result = run(net, SETTLE, DT, {1: q})
    rim, mouth = emission_at(result, 1, RIM), emission_at(result, 2, 1)
    assert rim.position == (2.5, 3.5, 3.0) and rim.direction == (0.0, 0.0, 1.0)
    assert close(rim.rate, 2 * cap, rel=1e-4)
    assert close(mouth.rate, cap, rel=1e-4)
    assert result.part(1).fill == 1.0
    assert close(result.part(1).inflow, cap, rel=1e-4)


def _merge_net():
    """Two catchers feeding one level tee, which runs out of its third (open) arm."""
    parts = [
        part(1, "horizontal_catcher", (0, 0, 1), {0: EAST}),
        part(2, "tee", (1, 0, 1), {0: NORTH, 1: EAST, 2: WEST}),
        part(3, "horizontal_catcher", (2, 0, 1), {0: WEST}),
    ]
    return build(parts, world_size=(3, 1, 2))


def test_two_catchers_within_capacity_all_goes_down_the_tee():
    result = run(_merge_net(), SETTLE, DT, {1: 0.5 * CAPACITY, 3: 0.3 * CAPACITY})
    (only,) = result.emissions
    assert (only.part_id, only.connector) == (2, 0)
    assert close(only.rate, 0.8 * CAPACITY, rel=1e-5)


def test_merge_beyond_capacity_backs_up_to_both_catchers():
    result = run(_merge_net(), SETTLE, DT, {1: 0.75 * CAPACITY, 3: 0.75 * CAPACITY})
    bottom = emission_at(result, 2, 0)
    assert close(bottom.rate, CAPACITY, rel=1e-5)
    for pid in (1, 3):
        assert close(emission_at(result, pid, RIM).rate, 0.25 * CAPACITY, rel=1e-5)
        assert result.part(pid).fill == 1.0
    uneven = run(_merge_net(), SETTLE, DT, {1: 0.9 * CAPACITY, 3: 0.4 * CAPACITY})
    assert close(emission_at(uneven, 2, 0).rate, CAPACITY, rel=1e-5)
    rims = {pid: emission_at(uneven, pid, RIM) for pid in (1, 3)}
    assert close(sum(e.rate for e in rims.values() if e), 0.3 * CAPACITY, rel=1e-5)
    assert rims[1].rate > (rims[3].rate if rims[3] else 0.0)


def _dead_end_parts():
    return [
        part(1, "vertical_catcher", (0, 0, 2)),
        part(2, "elbow", (0, 0, 1), {0: UP, 1: EAST}),
        part(3, "elbow", (1, 0, 1), {1: WEST, 0: UP}),
    ]


def test_fill_rises_behind_a_dead_end_then_falls_when_it_is_removed():
    net = build(_dead_end_parts(), world_size=(2, 1, 3))
    q = 0.005
    last = dict.fromkeys((1, 2, 3), 0.0)
    for _ in range(400):
        result = net.step(DT, {1: q})
        assert_ledger(result)
        for pid in last:
            # The first, partial step of the front runs a little slower than the flow behind it and
            # lingers one step: a dip of a few hundredths, then the fill only rises.
            assert result.part(pid).fill >= last[pid] - 0.02
            last[pid] = max(last[pid], result.part(pid).fill)
    assert all(close(f, 1.0) for f in last.values())
    assert close(emission_at(result, 1, RIM).rate, q)
    # Removing the dead end frees the elbow's mouth: its water is released, the network drains.
    first_two = _dead_end_parts()[:2]
    (release,) = net.rebuild(first_two, links_by_rule(first_two))
    assert release.part_id == 3 and release.position == (1.5, 0.5, 1.5)
    assert close(release.volume, AREA * 1.0, rel=1e-5)
    for _ in range(3):
        result = net.step(DT, {1: q})
        assert_ledger(result)
    assert emission_at(result, 2, 1).position == (1.0, 0.5, 1.5)
    assert emission_at(result, 1, RIM) is None
    fills = [result.part(2).fill]
    for _ in range(300):
        result = net.step(DT)
        assert_ledger(result)
        fills.append(result.part(2).fill)
    assert all(b <= a for a, b in zip(fills, fills[1:], strict=False))
    assert fills[-1] < 1e-3


def test_once_a_dead_end_branch_is_full_the_tee_sends_everything_to_its_open_arm():
    parts = [
        part(1, "vertical_catcher", (1, 0, 2)),
        part(2, "tee", (1, 0, 1), {0: UP, 1: EAST, 2: WEST}),
        part(3, "elbow", (2, 0, 1), {1: WEST, 0: UP}),  # dead end: its other arm points up
    ]
    net = build(parts, world_size=(3, 1, 3))
    q = 0.8 * CAPACITY  # more than an even half-split (capacity / 2) could pass
    result = run(net, SETTLE, DT, {1: q})
    assert result.part(3).fill == 1.0
    assert [(e.part_id, e.connector) for e in result.emissions] == [(2, 2)]
    assert close(result.emissions[0].rate, q, rel=1e-6)


def test_water_draining_from_level_pipes_keeps_its_direction():
    parts = [
        part(1, "vertical_catcher", (0, 0, 2)),
        part(2, "elbow", (0, 0, 1), {0: UP, 1: EAST}),
        part(3, "straight", (1, 0, 1), {0: EAST}),
        part(4, "straight", (2, 0, 1), {0: EAST}),
    ]
    net = build(parts, world_size=(3, 1, 3))
    poured = emitted = 0.0
    for n in range(2100):
        result = net.step(0.05, {1: 0.008 if n < 100 else 0.0})
        assert_ledger(result)
        poured += result.volume_in
        emitted += result.volume_emitted
        assert {(e.part_id, e.connector) for e in result.emissions} <= {(4, 0)}
    assert emitted >= (1 - 1e-5) * poured


def _loop_parts(meeting_part):
    return [
        part(1, "vertical_catcher", (1, 0, 2)),
        part(2, "tee", (1, 0, 1), {0: UP, 1: EAST, 2: WEST}),
        part(3, "elbow", (0, 0, 1), {0: EAST, 1: NORTH}),
        part(4, "elbow", (2, 0, 1), {0: WEST, 1: NORTH}),
        part(5, "elbow", (0, 1, 1), {0: SOUTH, 1: EAST}),
        part(6, "elbow", (2, 1, 1), {0: SOUTH, 1: WEST}),
        meeting_part,
    ]


def test_a_closed_loop_of_level_pipes_fills_and_overflows_at_the_rim():
    parts = _loop_parts(part(7, "straight", (1, 1, 1), {0: EAST}))
    net = build(parts, world_size=(3, 2, 3))
    assert len(net.topology.links) == 2 * 7  # every connector linked: no outlet anywhere
    q = 0.005
    for _ in range(1500):
        result = net.step(DT, {1: q})
        assert_ledger(result)
        assert result.part(2).outflow[1] == result.part(2).outflow[2]
        assert result.part(7).outflow == (0.0, 0.0)
        assert result.delivered == {}
    assert [(e.part_id, e.connector) for e in result.emissions] == [(1, RIM)]
    assert close(result.emissions[0].rate, q)
    assert all(close(s.fill, 1.0) for s in result.parts)


def test_a_loop_whose_branches_meet_at_a_drain_empties_through_it():
    parts = _loop_parts(part(7, "tee", (1, 1, 1), {0: DOWN, 1: EAST, 2: WEST}))
    net = build(parts, world_size=(3, 2, 3))
    q = 0.005
    result = run(net, 1500, DT, {1: q})
    (only,) = result.emissions
    assert (only.part_id, only.connector) == (7, 0)
    assert close(only.rate, q)
    assert result.part(7).outflow[1:] == (0.0, 0.0)


def test_flows_meeting_head_on_in_a_level_pipe_fill_it_and_back_up_evenly():
    parts = [
        part(1, "horizontal_catcher", (0, 0, 1), {0: EAST}),
        part(2, "straight", (1, 0, 1), {0: EAST}),
        part(3, "horizontal_catcher", (2, 0, 1), {0: WEST}),
    ]
    q = 0.004
    result = run(build(parts, world_size=(3, 1, 2)), 800, DT, {1: q, 3: q})
    assert result.part(2).fill == 1.0 and result.part(2).outflow == (0.0, 0.0)
    assert emission_at(result, 1, RIM).rate == emission_at(result, 3, RIM).rate
    assert close(emission_at(result, 1, RIM).rate, q)


def test_rain_into_an_open_upward_mouth_runs_to_the_ground():
    net = build([part(1, "straight", (0, 0, 0))], world_size=(1, 1, 1), zones=[Zone(5, (0, 0), (1, 1))])
    assert net.topology.open_mouths() == ((1, 0, (0.5, 0.5, 1.0)),)
    result = run(net, SETTLE, DT, mouths={(1, 0): 0.002})
    assert close(result.delivered[5], 0.002 * DT)
    assert result.part(1).outflow[0] == 0.0


def test_an_open_mouth_that_is_full_spills_the_rain_back_out_of_it():
    net = build([part(1, "straight", (0, 0, 0))], world_size=(1, 1, 1), params=FlowParams(capacity=0.01))
    result = run(net, SETTLE, DT, mouths={(1, 0): 0.03})
    spill = emission_at(result, 1, 0)
    assert spill.position == (0.5, 0.5, 1.0) and spill.direction == (0.0, 0.0, 1.0)
    assert close(spill.rate, 0.02, rel=1e-6)
    assert close(result.delivered_unowned, 0.01 * DT, rel=1e-6)


def test_rebuild_keeps_water_of_surviving_parts_and_releases_changed_ones():
    parts = [part(1, "vertical_catcher", (0, 0, 2)), part(2, "elbow", (0, 0, 1), {0: UP, 1: EAST})]
    net = build(parts, world_size=(2, 1, 3))
    run(net, 50, DT, {1: 0.005})
    before = net.stored
    turned = part(2, "elbow", (0, 0, 1), {0: UP, 1: WEST})
    releases = net.rebuild([parts[0], turned], links_by_rule([parts[0], turned]))
    assert [(r.part_id, r.volume) for r in releases] == [(2, before[2])]
    assert net.stored == {1: before[1], 2: 0.0}


def test_upstream_first_breaks_a_cycle_at_the_smallest_id():
    edges = [(1, 2, (1, 0)), (2, 3, (2, 0)), (3, 1, (3, 0)), (4, 2, (4, 0))]
    order, dropped = upstream_first([1, 2, 3, 4], edges)
    assert order == [4, 1, 2, 3]
    assert dropped == {(3, 0)}


def test_open_ports_sit_where_the_geometry_draws_the_mouths():
    """The network's connectors (one computation of the open mouths) agree with the drawn part meshes."""
    size = 0.5
    world = World(size=(4, 4, 3))
    world.place("tee", (1, 1, 1), orientation.quarter_turn(0), owner=1)
    along_x = next(o for o in range(orientation.COUNT) if world.can_place("straight", (2, 1, 1), o).links)
    world.place("straight", (2, 1, 1), along_x, owner=1)
    spec = from_world(world, cell_size=size)
    net = FlowNetwork(spec.parts, spec.links, spec.size, params=FlowParams(cell_size=size))
    linked = 0
    for p in world.parts.values():
        mouths = placed_mesh(p.type, p.cell, p.orientation, size).mouths
        ports = net.topology.nodes[p.id].ports
        assert [m.connector for m in mouths] == [port.connector for port in ports]
        for port, mouth in zip(ports, mouths, strict=True):
            assert np.allclose(port.position, mouth.centre) and np.allclose(port.direction, mouth.direction)
            assert (port.kind is PortKind.LINKED) == (world.link_of(p.id, port.connector) is not None)
            linked += port.kind is PortKind.LINKED
    assert linked == 2  # the one link, seen from both ends
