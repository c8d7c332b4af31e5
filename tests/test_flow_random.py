"""The flow network on random structures the link rule allows: it ends, conserves water, obeys its rules."""

from __future__ import annotations

import math

import numpy as np
from flow_support import assert_ledger, links_by_rule
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from catchwater_model import orientation
from catchwater_model.parts import CATALOGUE
from catchwater_model.world import PlacedPart, Zone
from catchwater_sim.flow import RIM, FlowNetwork, FlowParams
from catchwater_sim.flow.topology import PortKind, Slope

SIZE = (3, 3, 3)
ZONES = (Zone(1, (0, 0), (2, 3)), Zone(2, (2, 0), (3, 2)))  # cells i = 2, j = 2 are nobody's
TYPES = tuple(CATALOGUE)
CELLS = [(i, j, k) for i in range(SIZE[0]) for j in range(SIZE[1]) for k in range(SIZE[2])]
#: Full-bore flow of a level part with the default drains.
CAPACITY = FlowParams().capacity_for(FlowParams().bore)
DTS = (1 / 30, 0.1, 1.0, 5.0)

placements = st.lists(
    st.tuples(st.sampled_from(CELLS), st.sampled_from(TYPES), st.integers(0, orientation.COUNT - 1)),
    min_size=1,
    max_size=27,
    unique_by=lambda p: p[0],
)


def _parts(placed) -> list[PlacedPart]:
    return [PlacedPart(10 + n, CATALOGUE[t], cell, o, owner=1) for n, (cell, t, o) in enumerate(placed)]


def _inflows(net: FlowNetwork, rng: np.random.Generator):
    catchers = [pid for pid, node in net.topology.nodes.items() if node.part_type.is_catcher]
    transducers = {pid: float(rng.choice([0.0, rng.uniform(0, 2 * CAPACITY)])) for pid in catchers}
    mouths = {(pid, con): float(rng.uniform(0, 0.5 * CAPACITY)) for pid, con, _ in net.topology.open_mouths()}
    return transducers, mouths


def _check_rules(net: FlowNetwork, result) -> None:
    nodes = net.topology.nodes
    for state in result.parts:
        node = nodes[state.part_id]
        assert 0.0 <= state.fill <= 1.0 and state.stored >= 0.0 and state.inflow >= 0.0
        has_down = any(p.slope is Slope.DOWN for p in node.ports)
        for port, rate in zip(node.ports, state.outflow, strict=True):
            assert rate >= 0.0
            if port.slope is Slope.UP or (has_down and port.slope is Slope.LEVEL):
                assert rate == 0.0, "water ran uphill or sideways past a downward connector"
            if rate > 0 and port.kind is PortKind.LINKED:
                back = result.part(port.neighbour).outflow[port.neighbour_connector]
                assert back == 0.0, "a link carried water both ways"
    for e in result.emissions:
        assert e.rate >= 0 and math.isclose(e.volume, e.rate * result.dt, rel_tol=1e-12)
        node = nodes[e.part_id]
        if e.connector == RIM:
            assert node.part_type.is_catcher and e.position == node.rim
        else:
            assert e.position == node.ports[e.connector].position


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(placed=placements, seed=st.integers(0, 2**32 - 1), keep=st.integers(0, 2**14 - 1))
def test_random_structures_conserve_water_and_obey_the_outlet_rules(placed, seed, keep):
    parts = _parts(placed)
    rng = np.random.default_rng(seed)
    net = FlowNetwork(parts, links_by_rule(parts), SIZE, ZONES)
    poured = out = 0.0
    for n in range(24):
        if n == 12:
            survivors = [p for b, p in enumerate(parts) if keep >> b & 1]
            released = math.fsum(r.volume for r in net.rebuild(survivors, links_by_rule(survivors)))
            out += released
        transducers, mouths = _inflows(net, rng)
        result = net.step(float(rng.choice(DTS)), transducers, mouths)
        assert_ledger(result)
        _check_rules(net, result)
        poured += result.volume_in
        out += result.volume_delivered + result.volume_emitted
    assert abs(poured - out - net.total_stored) <= 1e-9 * max(poured, 1e-300)


@settings(max_examples=25, deadline=None)
@given(placed=placements, seed=st.integers(0, 2**32 - 1))
def test_same_inputs_give_identical_results(placed, seed):
    parts = _parts(placed)
    nets = [FlowNetwork(parts, links_by_rule(parts), SIZE, ZONES) for _ in range(2)]
    reversed_input = FlowNetwork(list(reversed(parts)), list(reversed(links_by_rule(parts))), SIZE, ZONES)
    rng = np.random.default_rng(seed)
    for _ in range(10):
        transducers, mouths = _inflows(nets[0], rng)
        dt = float(rng.choice(DTS))
        results = [net.step(dt, transducers, mouths) for net in nets]
        shuffled = reversed_input.step(dt, dict(reversed(transducers.items())), dict(reversed(mouths.items())))
        assert results[0] == results[1] == shuffled


def test_a_full_world_of_random_parts_steps_to_the_end():
    rng = np.random.default_rng(7)
    size = (8, 8, 6)
    cells = [(i, j, k) for i in range(size[0]) for j in range(size[1]) for k in range(size[2])]
    parts = [
        PlacedPart(n, CATALOGUE[TYPES[rng.integers(len(TYPES))]], c, int(rng.integers(24)), owner=1)
        for n, c in enumerate(cells, 1)
    ]
    net = FlowNetwork(parts, links_by_rule(parts), size, [Zone(0, (0, 0), (8, 8))])
    for _ in range(30):
        transducers, mouths = _inflows(net, rng)
        result = net.step(1 / 30, transducers, mouths)
        assert_ledger(result)
        _check_rules(net, result)
