"""Bad input to the flow network is refused with a specific error, and a refused rebuild changes nothing."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from flow_support import EAST, OWNER, UP, links_by_rule, part

from catchwater_model.world import Link, Zone
from catchwater_sim.flow import FlowNetwork, FlowParams, InvalidInflow, InvalidNetwork

SIZE = (3, 3, 3)


def raw(pid, kind, cell, orient):
    """A part as untrusted input may give it, fields unchecked: a ``PlacedPart`` cannot hold these."""
    return SimpleNamespace(id=pid, type=kind, cell=cell, orientation=orient, owner=OWNER)


def _pair():
    return [part(1, "vertical_catcher", (0, 0, 2)), part(2, "elbow", (0, 0, 1), {0: UP, 1: EAST})]


@pytest.mark.parametrize(
    ("parts", "links", "match"),
    [
        ([raw(1, "sprinkler", (0, 0, 0), 0)], [], "unknown part"),
        ([raw(1, 99, (0, 0, 0), 0)], [], "unknown part type code"),
        ([raw(1, None, (0, 0, 0), 0)], [], "a part type is"),
        ([raw(1, "straight", (0, 0, 0), 24)], [], "orientation"),
        ([part(1, "straight", (3, 0, 0))], [], "outside the world"),
        ([part(1, "straight", (0, 0, 0)), part(2, "tee", (0, 0, 0))], [], "both in cell"),
        ([part(1, "straight", (0, 0, 0)), part(1, "tee", (1, 0, 0))], [], "used twice"),
        ([part(True, "straight", (0, 0, 0))], [], "integer"),
        (_pair(), [Link(1, 0, 3, 0)], "not in the world"),
        (_pair(), [Link(1, 0, 2, 5)], "no connector 5"),
        (_pair(), [Link(1, 0, 2, 1)], "do not face"),
        (_pair(), [Link(1, 0, 2, 0), Link(2, 0, 1, 0)], "linked twice"),
    ],
)
def test_invalid_structures_are_refused(parts, links, match):
    with pytest.raises(InvalidNetwork, match=match):
        FlowNetwork(parts, links, SIZE)


@pytest.mark.parametrize(
    ("size", "zones", "match"),
    [
        ((3, 0, 3), [], "positive"),
        ((3, 3), [], "three"),
        (SIZE, [Zone(1, (0, 0), (2, 3)), Zone(2, (1, 0), (3, 3))], "overlaps"),
        (SIZE, [Zone(1, (0, 0), (4, 3))], "rectangle"),
        (SIZE, [Zone(1, (1, 0), (1, 3))], "rectangle"),
        (SIZE, [Zone(-1, (0, 0), (1, 1))], "player id"),
    ],
)
def test_invalid_worlds_and_zones_are_refused(size, zones, match):
    with pytest.raises(InvalidNetwork, match=match):
        FlowNetwork([], [], size, zones)


@pytest.mark.parametrize(
    ("dt", "transducers", "mouths", "match"),
    [
        (0.0, {}, {}, "dt"),
        (math.nan, {}, {}, "dt"),
        (-0.1, {}, {}, "dt"),
        (0.1, {2: 0.1}, {}, "not a catcher"),
        (0.1, {9: 0.1}, {}, "not a catcher"),
        (0.1, {1: -0.1}, {}, ">= 0"),
        (0.1, {1: math.nan}, {}, "finite"),
        (0.1, {1: "lots"}, {}, "number"),
        (0.1, {}, {(2, 0): 0.1}, "open upward"),
        (0.1, {}, {(2, 1): 0.1}, "open upward"),
        (0.1, {}, {(2, 7): 0.1}, "open upward"),
        (0.1, {"1": 0.1}, {}, "keyed by catcher id"),
        (0.1, {}, {2: 0.1}, "keyed by \\(part id, connector\\)"),
        (0.1, {}, {(2, "0"): 0.1}, "keyed by"),
    ],
)
def test_invalid_step_inputs_are_refused(dt, transducers, mouths, match):
    net = FlowNetwork(_pair(), links_by_rule(_pair()), SIZE)
    with pytest.raises(InvalidInflow, match=match):
        net.step(dt, transducers, mouths)


def test_a_part_type_may_be_given_by_its_message_code():
    net = FlowNetwork([raw(1, 1, (0, 0, 0), 0)], [], SIZE)
    assert net.topology.nodes[1].part.type.name == "straight"


def test_a_refused_rebuild_leaves_the_network_as_it_was():
    net = FlowNetwork(_pair(), links_by_rule(_pair()), SIZE)
    for _ in range(20):
        net.step(0.1, {1: 0.05})
    stored, topology = net.stored, net.topology
    with pytest.raises(InvalidNetwork):
        net.rebuild(_pair(), [Link(1, 0, 2, 1)])
    assert net.stored == stored and net.topology is topology
    assert net.step(0.1, {1: 0.05}).part(1).stored > 0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"capacity": 0.0},
        {"capacity": math.inf},
        {"cell_size": -1.0},
        {"dry_fill": 1.0},
        {"dry_fill": math.nan},
        {"bore": 0.0},
        {"bore": math.nan},
        {"roughness": 0.0},
        {"fall": -0.01},
    ],
)
def test_invalid_params_are_refused(kwargs):
    with pytest.raises(ValueError):
        FlowParams(**kwargs)
