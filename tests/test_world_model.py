"""The pipe world: placement legality, the paper's link rule, undo, zones, and graph invariants."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from catchwater_game import orientation as o
from catchwater_game.codes import ResultCode
from catchwater_game.parts import CATALOGUE
from catchwater_game.world import (
    GHOST_ID,
    Link,
    LinkEnd,
    OpenConnector,
    PlacementError,
    UnknownPartId,
    World,
    Zone,
    ground_zones,
)

DOWN = (0, 0, -1)
#: Half a turn about y: the elbow's +z arm points down, its +x arm points -x.
ELBOW_DOWN_AND_BACK = o.quarter_turn(1, 2)


def oracle_links(world: World) -> set[Link]:
    """Links by brute force over all pairs, straight from the link rule (docs/rules.md)."""
    parts = list(world.parts.values())
    found = set()
    for a in parts:
        for b in parts:
            if a.id >= b.id:
                continue
            for ca, va in enumerate(a.type.connectors):
                da = tuple(int(c) for c in o.matrix(a.orientation) @ np.array(va))
                for cb, vb in enumerate(b.type.connectors):
                    db = tuple(int(c) for c in o.matrix(b.orientation) @ np.array(vb))
                    faces = tuple(x + d for x, d in zip(a.cell, da, strict=True)) == b.cell
                    if faces and db == tuple(-c for c in da):
                        found.add(Link(a.id, ca, b.id, cb))
    return found


def check_graph(world: World) -> None:
    """Every link entry is mirrored by the neighbour's, geometrically facing, and each connector has at most one."""
    seen_ends = set()
    for part in world.parts.values():
        for c in range(len(part.type.connectors)):
            end = world.link_of(part.id, c)
            if end is None:
                continue
            other = world.parts[end.part]
            assert world.link_of(end.part, end.connector) == LinkEnd(part.id, c)
            assert other.directions[end.connector] == tuple(-x for x in part.directions[c])
            assert other.cell == tuple(x + d for x, d in zip(part.cell, part.directions[c], strict=True))
            assert end not in seen_ends
            seen_ends.add(end)
    assert set(world.links()) == oracle_links(world)
    rebuilt = World.from_parts(world.size, world.parts.values())
    assert rebuilt.links() == world.links()
    links = {(link.part_a, link.connector_a) for link in world.links()}
    links |= {(link.part_b, link.connector_b) for link in world.links()}
    opened = {(oc.part, oc.connector) for oc in world.open_connectors()}
    total = sum(len(p.type.connectors) for p in world.parts.values())
    assert not links & opened and len(links) + len(opened) == total


# --- hand-checked structures --------------------------------------------------


def test_catcher_elbow_straight_to_ground():
    # Horizontal catcher at (2,2,3), its +x connector facing (3,2,3). The elbow
    # there, turned half about y, has arm 0 (+z) pointing down and arm 1 (+x)
    # pointing -x, back at the catcher. A column of straights carries the water
    # from (3,2,2) down to (3,2,0), whose lower connector faces the ground.
    w = World((8, 8, 6))
    catcher = w.place("horizontal_catcher", (2, 2, 3), o.IDENTITY, owner=1)
    elbow = w.place("elbow", (3, 2, 3), ELBOW_DOWN_AND_BACK, owner=1)
    assert elbow.directions == ((0, 0, -1), (-1, 0, 0))
    column = [w.place("straight", (3, 2, k), o.IDENTITY, owner=2) for k in (2, 1, 0)]
    s2, s1, s0 = column
    assert w.links() == [
        Link(catcher.id, 0, elbow.id, 1),
        Link(elbow.id, 0, s2.id, 0),
        Link(s2.id, 1, s1.id, 0),
        Link(s1.id, 1, s0.id, 0),
    ]
    assert w.link_of(catcher.id, 0) == LinkEnd(elbow.id, 1)
    assert w.link_of(elbow.id, 1) == LinkEnd(catcher.id, 0)
    assert w.open_connectors() == [OpenConnector(s0.id, 1, (3, 2, 0), DOWN)]
    check_graph(w)

    w.remove(elbow.id)
    assert w.link_of(catcher.id, 0) is None and w.link_of(s2.id, 0) is None
    assert len(w.links()) == 2
    assert OpenConnector(catcher.id, 0, (2, 2, 3), (1, 0, 0)) in w.open_connectors()
    check_graph(w)


def test_vertical_catcher_over_an_upright_elbow():
    w = World()
    catcher = w.place("vertical_catcher", (2, 2, 3), o.IDENTITY, owner=1)
    verdict = w.can_place("elbow", (2, 2, 2), o.IDENTITY)
    assert verdict.ok and verdict.links == (Link(GHOST_ID, 0, catcher.id, 0),)
    elbow = w.place("elbow", (2, 2, 2), o.IDENTITY, owner=1)
    assert w.links() == [Link(catcher.id, 0, elbow.id, 0)]
    assert w.open_connectors() == [OpenConnector(elbow.id, 1, (2, 2, 2), (1, 0, 0))]


def test_neighbours_that_do_not_face_back_stay_open():
    w = World()
    w.place("straight", (1, 1, 1), o.IDENTITY, owner=1)
    w.place("straight", (2, 1, 1), o.IDENTITY, owner=1)  # side by side, both vertical
    w.place("cross", (1, 1, 2), o.IDENTITY, owner=1)  # above, but its arms are horizontal
    assert w.links() == []
    assert len(w.open_connectors()) == 2 + 2 + 4


def test_a_cross_links_to_four_neighbours_at_once():
    w = World()
    arms = [w.place("straight", c, o.quarter_turn(1), owner=1) for c in ((0, 1, 0), (2, 1, 0))]
    arms += [w.place("straight", c, o.quarter_turn(0), owner=1) for c in ((1, 0, 0), (1, 2, 0))]
    cross = w.place("cross", (1, 1, 0), o.IDENTITY, owner=2)
    assert len(w.links()) == 4
    assert {w.link_of(cross.id, c).part for c in range(4)} == {a.id for a in arms}
    check_graph(w)


# --- placement legality -------------------------------------------------------


@pytest.mark.parametrize(
    ("part", "cell", "orient", "code"),
    [
        ("pipe", (0, 0, 0), 0, ResultCode.UNKNOWN_PART),
        (99, (0, 0, 0), 0, ResultCode.UNKNOWN_PART),
        (1.5, (0, 0, 0), 0, ResultCode.UNKNOWN_PART),
        ("straight", (0, 0, 0), 24, ResultCode.INVALID_ORIENTATION),
        ("straight", (0, 0, 0), -1, ResultCode.INVALID_ORIENTATION),
        ("straight", (0, 0, 0), 2.0, ResultCode.INVALID_ORIENTATION),
        ("straight", (0, 0), 0, ResultCode.MALFORMED),
        ("straight", (0.0, 0, 0), 0, ResultCode.MALFORMED),
        ("straight", "000", 0, ResultCode.MALFORMED),
        ("straight", (8, 0, 0), 0, ResultCode.OUT_OF_BOUNDS),
        ("straight", (0, -1, 0), 0, ResultCode.OUT_OF_BOUNDS),
        ("straight", (0, 0, 6), 0, ResultCode.OUT_OF_BOUNDS),
        ("straight", (4, 4, 4), 0, ResultCode.OCCUPIED),
    ],
)
def test_illegal_placements_have_a_specific_reason_and_change_nothing(part, cell, orient, code):
    w = World()
    w.place("tee", (4, 4, 4), o.IDENTITY, owner=1)
    before = w.to_dict()
    verdict = w.can_place(part, cell, orient)
    assert verdict.code is code and not verdict.ok and verdict.reason
    with pytest.raises(PlacementError) as err:
        w.place(part, cell, orient, owner=1)
    assert err.value.code is code
    assert w.to_dict() == before


def test_ids_are_never_reused_and_revision_counts_changes():
    w = World()
    a = w.place("straight", (0, 0, 0), 0, owner=1)
    b = w.place("straight", (0, 0, 1), 0, owner=1)
    w.remove(b.id)
    c = w.place("straight", (0, 0, 1), 0, owner=1)
    assert (a.id, b.id, c.id) == (1, 2, 3)
    assert w.revision == 4
    with pytest.raises(UnknownPartId):
        w.remove(b.id)
    assert w.revision == 4


def test_parts_accept_a_name_a_code_or_a_type():
    w = World()
    assert w.place(CATALOGUE["tee"], (0, 0, 0), 0, owner=1).type.name == "tee"
    assert w.place(CATALOGUE["cross"].code, (1, 0, 0), 0, owner=1).type.name == "cross"


def test_bad_world_sizes_are_refused():
    for size in [(0, 8, 6), (8, 8), (8.0, 8, 6), "886", None]:
        with pytest.raises(ValueError, match="world size"):
            World(size)


# --- zones ----------------------------------------------------------------------


def test_two_players_on_eight_by_eight_get_halves():
    assert ground_zones((8, 8, 6), [7, 9]) == [Zone(7, (0, 0), (4, 8)), Zone(9, (4, 0), (8, 8))]


@pytest.mark.parametrize(("nx", "ny", "count"), [(8, 8, 1), (8, 8, 3), (8, 5, 4), (7, 3, 7)])
def test_strips_tile_the_ground(nx, ny, count):
    zones = ground_zones((nx, ny, 2), list(range(1, count + 1)))
    covered = np.zeros((nx, ny), dtype=int)
    for z in zones:
        covered[z.min_cell[0] : z.max_cell[0], z.min_cell[1] : z.max_cell[1]] += 1
    assert np.all(covered == 1)
    areas = [z.area_cells for z in zones]
    assert max(areas) - min(areas) <= ny


def test_more_zones_than_columns_is_refused():
    with pytest.raises(ValueError, match="do not fit"):
        ground_zones((2, 8, 6), [1, 2, 3])


# --- random sequences of placements and undos ----------------------------------

SMALL = (3, 3, 3)
ops = st.lists(
    st.one_of(
        st.tuples(
            st.just("place"),
            st.sampled_from(sorted(CATALOGUE)),
            st.tuples(st.integers(0, 2), st.integers(0, 2), st.integers(0, 2)),
            st.integers(0, o.COUNT - 1),
        ),
        st.tuples(st.just("undo"), st.integers(0, 30)),
    ),
    max_size=40,
)


@settings(max_examples=150, deadline=None)
@given(ops)
def test_random_placements_and_undos_keep_the_graph_consistent(sequence):
    w = World(SMALL)
    issued = []
    changes = 0
    for op in sequence:
        if op[0] == "place":
            _, name, cell, orient = op
            verdict = w.can_place(name, cell, orient)
            if verdict.ok:
                part = w.place(name, cell, orient, owner=1)
                assert {(link.connector_b, link.part_b) for link in verdict.links} == {
                    (end.connector, end.part)
                    for end in (w.link_of(part.id, c) for c in range(len(part.directions)))
                    if end is not None
                }
                issued.append(part.id)
                changes += 1
            else:
                assert verdict.code is ResultCode.OCCUPIED
        elif w.parts:
            ids = list(w.parts)
            w.remove(ids[op[1] % len(ids)])
            changes += 1
        assert w.revision == changes
    check_graph(w)
    assert issued == sorted(set(issued))
    restored = World.from_dict(json.loads(json.dumps(w.to_dict())))
    assert restored == w and restored.links() == w.links()


def test_from_dict_refuses_inconsistent_data():
    w = World()
    w.place("straight", (0, 0, 0), 0, owner=1)
    data = w.to_dict()
    twice = dict(data, parts=data["parts"] * 2)
    with pytest.raises(ValueError):
        World.from_dict(twice)
    reused = dict(data, next_part_id=1)
    with pytest.raises(ValueError):
        World.from_dict(reused)
    with pytest.raises(ValueError):
        World.from_dict({"size": [8, 8, 6]})
