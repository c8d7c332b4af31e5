"""What a structure built inside its owner's own zone costs the owner: the final volumes against a control.

    .venv/bin/python bench/bench_structure_cost.py [--rain-s 30] [--seed 1] [--only NAME ...]

The world of issue 32: 4 × 8 × 4 cells, two zones (V: x 0-1, T: x 2-3), the default rain for
``--rain-s`` s of simulated time, V's one vertical straight at (0, 0, 0). T builds, inside T's own zone,
one structure per run: the control (one straight), the catcher networks of the issue's table, and a
structure of each other part type (tee, cross, five-way, a vertical catcher, parts at the world's edge
and next to the zone boundary). The SPH and the flow network run as the sim node runs them (default
SimConfig), no ROS. A structure that only moves T's own rain within T's zone should change neither
player's volume: each row prints T's and V's final volume against the control (%), what came by pipe,
what was still on its way at the tally, and the water lost, by cause, in litres.
"""

from __future__ import annotations

import argparse
import time

import numba

from catchwater_model import orientation
from catchwater_model.parts import by_name
from catchwater_model.world import World, Zone
from catchwater_sim.config import SimConfig
from catchwater_sim.water import Water
from catchwater_sim.world_spec import from_world

V, T = 1, 2
SIZE = (4, 8, 4)
ZONES = [Zone(V, (0, 0), (2, 8)), Zone(T, (2, 0), (4, 8))]
EAST, NORTH, UP, DOWN, WEST, SOUTH = (1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, -1), (-1, 0, 0), (0, -1, 0)
LITRES = 1000.0


def facing(type_name: str, wanted: dict[int, tuple[int, int, int]]) -> int:
    return orientation.pointing(by_name(type_name), wanted)


def network(x: int, down_to_ground: bool = False) -> list:
    """The issue's catcher network at column x: a horizontal catcher at (x, 0, 1) facing +y, two level
    straights, an elbow at (x, 3, 1) down to an open mouth 1 m above the ground (or a straight onto it)."""
    parts = [
        ("horizontal_catcher", (x, 0, 1), facing("horizontal_catcher", {0: NORTH})),
        ("straight", (x, 1, 1), facing("straight", {0: NORTH})),
        ("straight", (x, 2, 1), facing("straight", {0: NORTH})),
        ("elbow", (x, 3, 1), facing("elbow", {1: SOUTH, 0: DOWN})),
    ]
    return [*parts, ("straight", (x, 3, 0), 0)] if down_to_ground else parts


STRUCTURES = {
    "control: one straight": [("straight", (3, 0, 0), 0)],
    "network at x 3": network(3),
    "network at x 3 onto the ground": network(3, down_to_ground=True),
    "network at x 2 (by the boundary)": network(2),
    "three networks": [
        *network(3),
        *[(t, (c[0], c[1] + 4, c[2]), o) for t, c, o in network(3)],
        *[(t, (2, c[1] + 4, c[2]), o) for t, c, o in network(2)],
    ],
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


def play(parts: list, rain_s: float, seed: int):
    world = World(SIZE)
    world.place("straight", (0, 0, 0), 0, owner=V)
    for type_name, cell, orient in parts:
        world.place(type_name, cell, orient, owner=T)
    water = Water(SimConfig(seed=seed), from_world(world, ZONES))
    water.set_rain(True, duration_s=rain_s)
    sheet = water.scores()
    while not sheet.rain_over:
        water.step_frame()
        sheet = water.scores()
    return sheet


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rain-s", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--only", nargs="*", help="structure names (substrings) to run besides the control")
    args = parser.parse_args()

    numba.set_num_threads(1)  # as the sim node does on a shared machine
    names = [n for n in STRUCTURES if n.startswith("control") or not args.only or any(o in n for o in args.only)]
    print(f"{SIZE} world, zones V x 0-1 / T x 2-3, {args.rain_s:g} s of the default rain, seed {args.seed}")
    print(
        f"{'T builds':34} {'V (L)':>8} {'T (L)':>8} {'dV':>7} {'dT':>7} {'T piped':>8} {'on its way':>10}"
        f" {'lost (L): box/budget':>21}"
    )
    control = None
    for name in names:
        start = time.perf_counter()
        sheet = play(STRUCTURES[name], args.rain_s, args.seed)
        v, t = sheet.player(V), sheet.player(T)
        control = control or (v.volume, t.volume)
        dv, dt = (100 * (x / c - 1) for x, c in zip((v.volume, t.volume), control, strict=True))
        on_its_way = sheet.in_flight + sheet.in_catchers + sheet.in_pipes  # at the tally (Scores.rain_over)
        lost = f"{sheet.lost * LITRES:.1f}: {sheet.lost_out_of_bounds * LITRES:.1f}/{sheet.lost_refused * LITRES:.1f}"
        print(
            f"{name:34} {v.volume * LITRES:8.1f} {t.volume * LITRES:8.1f} {dv:+6.2f}% {dt:+6.2f}% "
            f"{t.by_pipe * LITRES:8.1f} {on_its_way * LITRES:10.1f} {lost:>21}"
            f"   ({time.perf_counter() - start:.0f} s; fallen {sheet.fallen * LITRES:.0f} L)"
        )


if __name__ == "__main__":
    main()
