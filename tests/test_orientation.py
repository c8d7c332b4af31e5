"""The 24 grid rotations form the rotation group of the cube, and nothing else is accepted.

Checks are against facts known independently of the implementation: the
cube's rotation group has 24 elements with 1, 9, 8 and 6 elements of order
1, 2, 3 and 4; a quaternion rotates a vector by the Hamilton product q v q*
(computed here from scratch); a right-handed quarter turn about z takes x to
y, about x takes y to z, about y takes z to x.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from catchwater_model import orientation as o
from catchwater_model.parts import CATALOGUE

ALL = range(o.COUNT)
index = st.integers(min_value=0, max_value=o.COUNT - 1)
grid_vector = st.tuples(*(st.integers(-5, 5),) * 3)
AXES = ((1, 0, 0), (0, 1, 0), (0, 0, 1))
#: Timing on a shared 2-core machine is not what these tests check.
NO_DEADLINE = settings(deadline=None)


def hamilton(p, q):
    """Quaternion product, (x, y, z, w) order."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    return (
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
        pw * qw - px * qx - py * qy - pz * qz,
    )


def rotate_by_quaternion(q, v):
    x, y, z, _ = hamilton(hamilton(q, (*v, 0.0)), (-q[0], -q[1], -q[2], q[3]))
    return (x, y, z)


def axis_angle(axis, degrees):
    half = math.radians(degrees) / 2
    n = math.sqrt(sum(a * a for a in axis))
    return tuple(a / n * math.sin(half) for a in axis) + (math.cos(half),)


# --- the group -------------------------------------------------------------


def test_exactly_the_24_proper_signed_permutations():
    proper = set()
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            m = np.zeros((3, 3), dtype=np.int64)
            m[range(3), perm] = signs
            if round(np.linalg.det(m)) == 1:
                proper.add(m.tobytes())
    table = {o.matrix(i).astype(np.int64).tobytes() for i in ALL}
    assert len(proper) == 24
    assert table == proper


def test_identity_is_index_zero():
    assert np.array_equal(o.matrix(o.IDENTITY), np.eye(3))
    for a in ALL:
        assert o.compose(o.IDENTITY, a) == a == o.compose(a, o.IDENTITY)


def test_closure_and_composition_is_the_matrix_product():
    for a, b in itertools.product(ALL, ALL):
        c = o.compose(a, b)
        assert 0 <= c < o.COUNT
        assert np.array_equal(o.matrix(c), o.matrix(a) @ o.matrix(b))


def test_associativity_exhaustively():
    for a, b, c in itertools.product(ALL, ALL, ALL):
        assert o.compose(o.compose(a, b), c) == o.compose(a, o.compose(b, c))


def test_every_element_has_a_two_sided_inverse():
    for a in ALL:
        inv = o.inverse(a)
        assert o.compose(a, inv) == o.IDENTITY == o.compose(inv, a)


def test_element_orders_are_those_of_the_cube_group():
    def order(a):
        power, n = a, 1
        while power != o.IDENTITY:
            power, n = o.compose(a, power), n + 1
        return n

    assert Counter(order(a) for a in ALL) == {1: 1, 2: 9, 3: 8, 4: 6}


def test_six_faces_forward_times_four_up_name_each_orientation_once():
    # The 2006 paper §3.4: any of six faces may face you, then any of four may face up.
    pairs = {(o.rotate(i, (1, 0, 0)), o.rotate(i, (0, 0, 1))) for i in ALL}
    assert len(pairs) == 24
    for forward, up in pairs:
        assert sum(abs(c) for c in forward) == 1 and sum(abs(c) for c in up) == 1
        assert np.dot(forward, up) == 0


def test_quarter_turns_are_right_handed_about_world_axes():
    assert o.rotate(o.quarter_turn(2), (1, 0, 0)) == (0, 1, 0)
    assert o.rotate(o.quarter_turn(0), (0, 1, 0)) == (0, 0, 1)
    assert o.rotate(o.quarter_turn(1), (0, 0, 1)) == (1, 0, 0)
    assert o.rotate(o.quarter_turn(2, -1), (1, 0, 0)) == (0, -1, 0)
    for axis in range(3):
        assert o.quarter_turn(axis, 4) == o.IDENTITY
        assert o.quarter_turn(axis, -1) == o.inverse(o.quarter_turn(axis, 1))
        assert o.rotate(o.quarter_turn(axis), AXES[axis]) == AXES[axis]


def test_quarter_turns_generate_all_24():
    reached, frontier = {o.IDENTITY}, [o.IDENTITY]
    while frontier:
        a = frontier.pop()
        for axis in range(3):
            b = o.turn(a, axis, 1)
            if b not in reached:
                reached.add(b)
                frontier.append(b)
    assert reached == set(ALL)


@NO_DEADLINE
@given(index, st.integers(0, 2), st.sampled_from((-1, 1)), grid_vector)
def test_turn_applies_the_quarter_turn_after_the_placed_orientation(a, axis, turns, v):
    assert o.rotate(o.turn(a, axis, turns), v) == o.rotate(o.quarter_turn(axis, turns), o.rotate(a, v))


@NO_DEADLINE
@given(index, index, grid_vector)
def test_compose_means_first_b_then_a(a, b, v):
    assert o.rotate(o.compose(a, b), v) == o.rotate(a, o.rotate(b, v))


# --- index <-> quaternion <-> matrix ----------------------------------------


@pytest.mark.parametrize("i", ALL)
def test_round_trips(i):
    q = o.quaternion(i)
    assert math.isclose(math.sqrt(sum(c * c for c in q)), 1.0, abs_tol=1e-12)
    assert o.from_quaternion(q) == i
    assert o.from_quaternion(tuple(-c for c in q)) == i
    assert o.from_quaternion(np.array(q, dtype=np.float32)) == i
    assert o.from_matrix(o.matrix(i)) == i
    assert o.from_matrix(o.matrix(i).astype(float).tolist()) == i
    first_nonzero = next(c for c in (q[3], q[0], q[1], q[2]) if abs(c) > 1e-12)
    assert first_nonzero > 0


@pytest.mark.parametrize("i", ALL)
def test_quaternion_rotates_like_the_matrix(i):
    for axis in AXES:
        expected = o.rotate(i, axis)
        assert np.allclose(rotate_by_quaternion(o.quaternion(i), axis), expected, atol=1e-12)


def test_hand_checked_quaternions():
    assert o.from_quaternion((0, 0, 0, 1)) == o.IDENTITY
    assert o.from_quaternion(axis_angle((0, 0, 1), 90)) == o.quarter_turn(2)
    assert o.from_quaternion(axis_angle((1, 0, 0), -90)) == o.quarter_turn(0, -1)
    assert o.from_quaternion(axis_angle((0, 1, 0), 180)) == o.quarter_turn(1, 2)
    third = o.from_quaternion(axis_angle((1, 1, 1), 120))
    assert o.rotate(third, (1, 0, 0)) == (0, 1, 0)
    assert o.rotate(third, (0, 1, 0)) == (0, 0, 1)


@NO_DEADLINE
@given(index, st.floats(-4e-7, 4e-7))
def test_a_grid_quaternion_within_tolerance_of_unit_length_is_accepted(i, eps):
    assert o.from_quaternion(tuple(c * (1 + eps) for c in o.quaternion(i))) == i


# --- rejections ---------------------------------------------------------------


@pytest.mark.parametrize(
    "q",
    [
        (math.nan, 0, 0, 1),
        (0, 0, 0, math.inf),
        (0, -math.inf, 0, 0),
        (0, 0, 0, 0),
        (0, 0, 0, 1.001),
        (0, 0, 0, 0.999),
        (1, 1, 0, 0),
        axis_angle((0, 0, 1), 89),
        axis_angle((0, 0, 1), 90.01),
        axis_angle((1, 0, 0), 45),
        axis_angle((0, 1, 0), 179),
        axis_angle((1, 1, 1), 119),
        axis_angle((1, 1, 0), 90),
        (0, 0, 1),
        (0, 0, 0, 1, 0),
        (),
        1.0,
        None,
        "abcd",
        ((0, 0), (0, 1)),
    ],
)
def test_not_one_of_the_24_quaternions_is_rejected(q):
    with pytest.raises(o.InvalidOrientation):
        o.from_quaternion(q)


@NO_DEADLINE
@given(index, st.integers(0, 2), st.floats(1e-3, 89.999), st.sampled_from((-1, 1)))
def test_any_rotation_off_the_grid_is_rejected(i, axis, degrees, sign):
    off = hamilton(axis_angle(AXES[axis], sign * degrees), o.quaternion(i))
    with pytest.raises(o.InvalidOrientation):
        o.from_quaternion(off)


@settings(max_examples=200, deadline=None)
@given(st.tuples(*(st.floats(-1, 1),) * 4).filter(lambda q: sum(c * c for c in q) > 1e-6))
def test_random_unit_quaternions_are_rejected_unless_on_the_grid(raw):
    n = math.sqrt(sum(c * c for c in raw))
    q = tuple(c / n for c in raw)
    try:
        i = o.from_quaternion(q)
    except o.InvalidOrientation:
        return
    assert np.allclose(np.abs(np.dot(q, o.quaternion(i))), 1.0, atol=1e-6)


@pytest.mark.parametrize("i", [-1, 24, 255, 1.0, True, "3", None, np.int64(24), (0,)])
def test_bad_indices_are_rejected(i):
    for f in (o.check_index, o.matrix, o.quaternion, o.inverse, lambda x: o.compose(x, 0), lambda x: o.turn(x, 0)):
        with pytest.raises(o.InvalidOrientation):
            f(i)


@pytest.mark.parametrize(
    "m",
    [
        -np.eye(3),
        np.diag([1, 1, -1]),
        2 * np.eye(3),
        np.full((3, 3), 0.5),
        np.array([[1, 0, 0], [0, 1, 0], [0, 0, math.nan]]),
        np.eye(2),
        np.eye(4),
        [[1, 0], [0, 1, 0], [0, 0, 1]],
        np.eye(3) * (1 + 0j),
        "abc",
        None,
    ],
)
def test_bad_matrices_are_rejected(m):
    with pytest.raises(o.InvalidOrientation):
        o.from_matrix(m)


@pytest.mark.parametrize(("axis", "turns"), [(3, 1), (-1, 1), (1.0, 1), (True, 1), (None, 1), (0, 1.5), (0, None)])
def test_bad_quarter_turns_are_rejected(axis, turns):
    with pytest.raises(o.InvalidOrientation):
        o.quarter_turn(axis, turns)


@pytest.mark.parametrize("v", [(0.5, 0, 0), (1, 0), (1, 0, 0, 0), "xyz", 3, None])
def test_rotate_refuses_a_vector_that_is_not_three_integers(v):
    with pytest.raises(ValueError, match="three integers"):
        o.rotate(0, v)


def test_indices_are_plain_ints_so_they_serialise():
    for value in (o.compose(3, 5), o.inverse(7), o.turn(2, 1, -1), o.quarter_turn(0), o.from_quaternion((0, 0, 0, 1))):
        assert type(value) is int


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_pointing_finds_an_orientation_for_every_reachable_set_of_directions(name):
    part = CATALOGUE[name]
    for i in ALL:
        if part.mouth is not None and o.rotate(i, part.mouth) != (0, 0, 1):
            continue
        wanted = {k: o.rotate(i, c) for k, c in enumerate(part.connectors)}
        j = o.pointing(part, wanted)
        assert [o.rotate(j, c) for c in part.connectors] == list(wanted.values())
        if part.mouth is not None:
            assert o.rotate(j, part.mouth) == (0, 0, 1)


def test_pointing_turns_the_named_connectors_and_keeps_a_catchers_mouth_up():
    east, west, down = (1, 0, 0), (-1, 0, 0), (0, 0, -1)
    assert o.rotate(o.pointing(CATALOGUE["straight"], {0: east}), (0, 0, 1)) == east
    elbow = o.pointing(CATALOGUE["elbow"], {1: west, 0: down})
    assert (o.rotate(elbow, (0, 0, 1)), o.rotate(elbow, (1, 0, 0))) == (down, west)
    catcher = o.pointing(CATALOGUE["horizontal_catcher"], {0: west})
    assert (o.rotate(catcher, (1, 0, 0)), o.rotate(catcher, (0, 0, 1))) == (west, (0, 0, 1))
    assert o.pointing(CATALOGUE["tee"], {}) == o.IDENTITY


@pytest.mark.parametrize(
    ("name", "wanted"),
    [
        ("straight", {0: (1, 0, 0), 1: (0, 1, 0)}),  # a straight's ends are opposite
        ("vertical_catcher", {0: (1, 0, 0)}),  # its outlet is under its mouth, which stays up
        ("elbow", {0: (1, 0, 0), 1: (1, 0, 0)}),
    ],
)
def test_pointing_refuses_directions_no_orientation_gives(name, wanted):
    with pytest.raises(o.InvalidOrientation, match="no orientation"):
        o.pointing(CATALOGUE[name], wanted)
