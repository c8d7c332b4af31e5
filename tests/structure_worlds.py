"""The world of issue 32 and the structures built on it: what a structure costs (or steals for) its builder.

A 4 × 8 × 4 world of two zones (V: x 0-1, T: x 2-3) under the default rain; V has one vertical straight at
(0, 0, 0). T builds, one structure per run, either inside its own zone (which should change neither
player's volume) or over V's catchers (a steal). Each structure is a list of ``(part, cell, orientation)``
owned by T. :func:`play` rains on one as the sim node would (default SimConfig, no ROS) and returns the
tally and what each of T's catchers caught. Shared by ``tests/test_structure_cost.py`` and
``bench/bench_structure_cost.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba

from catchwater_model import orientation
from catchwater_model.parts import by_name
from catchwater_model.world import World, Zone
from catchwater_sim.config import SimConfig
from catchwater_sim.policy import StatusClock
from catchwater_sim.scoring import ScoreSheet
from catchwater_sim.water import Water
from catchwater_sim.world_spec import from_world

V, T = 1, 2
SIZE = (4, 8, 4)
ZONES = [Zone(V, (0, 0), (2, 8)), Zone(T, (2, 0), (4, 8))]
EAST, NORTH, UP, DOWN, WEST, SOUTH = (1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, -1), (-1, 0, 0), (0, -1, 0)
#: What V builds in every run.
V_PARTS = [("straight", (0, 0, 0), 0)]


def facing(type_name: str, wanted: dict[int, tuple[int, int, int]]) -> int:
    return orientation.pointing(by_name(type_name), wanted)


def network(x: int, y: int = 0, down_to_ground: bool = False) -> list:
    """The issue's catcher network at column x: a horizontal catcher at (x, y, 1) facing +y, two level
    straights, an elbow at (x, y + 3, 1) down to an open mouth 1 m above the ground (or a straight onto it)."""
    parts = [
        ("horizontal_catcher", (x, y, 1), facing("horizontal_catcher", {0: NORTH})),
        ("straight", (x, y + 1, 1), facing("straight", {0: NORTH})),
        ("straight", (x, y + 2, 1), facing("straight", {0: NORTH})),
        ("elbow", (x, y + 3, 1), facing("elbow", {1: SOUTH, 0: DOWN})),
    ]
    return [*parts, ("straight", (x, y + 3, 0), 0)] if down_to_ground else parts


CONTROL = "control: one straight"
#: The issue's table: T's structures inside T's own zone.
TABLE = {
    CONTROL: [("straight", (3, 0, 0), 0)],
    "network at x 3": network(3),
    "network at x 3 onto the ground": network(3, down_to_ground=True),
    "network at x 2 (by the boundary)": network(2),
    "three networks": [*network(3), *network(3, 4), *network(2, 4)],
}
#: A structure of every other part type inside T's zone, at the world's edge and by the zone boundary.
EVERY_PART = {
    "vertical catcher over a straight": [("vertical_catcher", (3, 5, 1), 0), ("straight", (3, 5, 0), 0)],
    "tee, both arms down": [
        ("vertical_catcher", (3, 5, 2), 0),
        ("tee", (3, 5, 1), facing("tee", {0: UP, 1: SOUTH, 2: NORTH})),
        ("elbow", (3, 4, 1), facing("elbow", {0: NORTH, 1: DOWN})),
        ("elbow", (3, 6, 1), facing("elbow", {0: SOUTH, 1: DOWN})),
    ],
    "catcher in the world's corner": [("vertical_catcher", (3, 7, 1), 0), ("straight", (3, 7, 0), 0)],
    "cross, open three ways": [
        ("vertical_catcher", (3, 6, 2), 0),
        ("cross", (3, 6, 1), facing("cross", {0: UP, 1: NORTH, 2: DOWN, 3: SOUTH})),
    ],
    "five-way by the boundary": [  # its arms stay in T's zone: none points -x
        ("vertical_catcher", (2, 5, 2), 0),
        ("five_way", (2, 5, 1), facing("five_way", {0: UP, 1: SOUTH, 2: DOWN, 3: NORTH, 4: EAST})),
    ],
}
STRUCTURES = {**TABLE, **EVERY_PART}

#: V's two catchers on its ground, the columns T steals.
STOLEN_COLUMNS = (1, 5)
V_CATCHERS = [("vertical_catcher", (1, y, 0), 0) for y in STOLEN_COLUMNS]


def steal(y: int) -> list:
    """T's horizontal catcher right over V's catcher at (1, y), east into T's zone and down to T's ground."""
    return [
        ("horizontal_catcher", (1, y, 3), facing("horizontal_catcher", {0: EAST})),
        ("elbow", (2, y, 3), facing("elbow", {1: WEST, 0: DOWN})),
        *[("straight", (2, y, k), 0) for k in (2, 1, 0)],
    ]


STEAL = [part for y in STOLEN_COLUMNS for part in steal(y)]


@dataclass(frozen=True)
class Outcome:
    sheet: ScoreSheet  # the tally (Scores.rain_over)
    caught: float  # m³ that T's catchers released into T's pipes


def world(t_parts: list, v_parts: list = V_PARTS) -> World:
    built = World(SIZE)
    for owner, parts in ((V, v_parts), (T, t_parts)):
        for type_name, cell, orient in parts:
            built.place(type_name, cell, orient, owner=owner)
    return built


def play(t_parts: list, rain_s: float = 30.0, seed: int = 1, v_parts: list = V_PARTS) -> Outcome:
    """Rain ``rain_s`` s of the default rain on the world with V's and T's parts, to the tally: the first
    Scores the sim node would publish (on its status frames) with the water settled. One numba thread, as
    the node runs (two workers of two threads each on two cores ran ten times slower)."""
    numba.set_num_threads(1)
    built = world(t_parts, v_parts)
    catchers = [p.id for p in built.parts.values() if p.owner == T and p.type.name.endswith("catcher")]
    config = SimConfig(seed=seed)
    water = Water(config, from_world(built, ZONES))
    water.set_rain(True, duration_s=rain_s)
    clock = StatusClock(config.frame_rate_hz, config.status_rate_hz)
    caught = 0.0
    while True:
        water.step_frame()
        flow = water.last_flow
        caught += sum(flow.part(c).transducer_rate for c in catchers) * flow.dt
        if clock.due(water.rain, water.frame, water.frame_dt) and (sheet := water.scores()).rain_over:
            return Outcome(sheet, caught)
