"""What decides the default game: the rain's noise, one stolen column, and a long network against a short one.

    .venv/bin/python bench/bench_verdict.py [--scene empty|steal|networks] [--seeds 1 2 3] [--rain-s 60]

Runs the SPH and the flow network as the sim node does (default SimConfig: the default world's budget,
one thread), no ROS, on the default 8 × 8 × 6 world split between two players (V: x < 4, T: x >= 4), for
each seed, until the sim's tally (``Scores.rain_over``: the rain over and the water on its way landed).
Prints each player's ratio at the end of the rain and at the tally, and the spread over the seeds:

- ``empty``: nothing built; the ratios' spread is the rain's noise alone;
- ``steal``: V has a catcher on its ground with a two-part pipe home; T a catcher right above it and a
  six-part network to T's ground (one column stolen, the thief's network the longer);
- ``networks``: each player catches one of its own columns, V through a 2-part network and T through an
  8-part one.

docs/rules.md quotes these figures for the choice of margin.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numba

from catchwater_model import orientation
from catchwater_model.parts import by_name
from catchwater_model.world import World, ground_zones
from catchwater_sim.config import SimConfig
from catchwater_sim.water import Water
from catchwater_sim.world_spec import from_world

V, T = 1, 2
SIZE = (8, 8, 6)
EAST, NORTH, UP, DOWN, WEST, SOUTH = (1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, -1), (-1, 0, 0), (0, -1, 0)


def facing(type_name: str, wanted: dict[int, tuple[int, int, int]]) -> int:
    return orientation.pointing(by_name(type_name), wanted)


def place_steal(world: World) -> None:
    """V: a catcher at (3, 1, 1) over an elbow-free straight down (2 parts); T: a catcher above it at
    (3, 1, 3) facing east, then east, north and down to T's ground (6 parts)."""
    world.place("vertical_catcher", (3, 1, 1), 0, owner=V)
    world.place("straight", (3, 1, 0), 0, owner=V)
    world.place("horizontal_catcher", (3, 1, 3), facing("horizontal_catcher", {0: EAST}), owner=T)
    world.place("elbow", (4, 1, 3), facing("elbow", {1: WEST, 0: NORTH}), owner=T)
    world.place("elbow", (4, 2, 3), facing("elbow", {1: SOUTH, 0: DOWN}), owner=T)
    for k in (2, 1, 0):
        world.place("straight", (4, 2, k), 0, owner=T)


def place_networks(world: World) -> None:
    """V: a catcher at (1, 1, 1) and a straight down (2 parts). T: a catcher at (6, 1, 3) facing north,
    three level straights, an elbow down and three straights to the ground (8 parts), all in T's zone."""
    world.place("vertical_catcher", (1, 1, 1), 0, owner=V)
    world.place("straight", (1, 1, 0), 0, owner=V)
    world.place("horizontal_catcher", (6, 1, 3), facing("horizontal_catcher", {0: NORTH}), owner=T)
    for j in (2, 3, 4):
        world.place("straight", (6, j, 3), facing("straight", {0: NORTH}), owner=T)
    world.place("elbow", (6, 5, 3), facing("elbow", {1: SOUTH, 0: DOWN}), owner=T)
    for k in (2, 1, 0):
        world.place("straight", (6, 5, k), 0, owner=T)


SCENES = {"empty": lambda world: None, "steal": place_steal, "networks": place_networks}


def run(scene: str, seed: int, rain_s: float) -> tuple[tuple[float, float], tuple[float, float], float]:
    world = World(SIZE)
    SCENES[scene](world)
    water = Water(SimConfig(), from_world(world, ground_zones(SIZE, [V, T])))
    water.set_rain(True, duration_s=rain_s, seed=seed)
    at_rain_end = None
    while True:
        water.step_frame()
        sheet = water.scores()
        if at_rain_end is None and water.rain.over:
            at_rain_end = sheet
        if sheet.rain_over or water.sim_time > rain_s + 60:
            break
    ratios = [(s.player(V).ratio, s.player(T).ratio) for s in (at_rain_end, sheet)]
    return ratios[0], ratios[1], sheet.sim_time - rain_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", choices=sorted(SCENES), default="empty")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--rain-s", type=float, default=60.0)
    args = parser.parse_args()
    numba.set_num_threads(max(1, SimConfig().threads))
    tallies = []
    for seed in args.seeds:
        clock = time.perf_counter()
        (v0, t0), (v1, t1), settle = run(args.scene, seed, args.rain_s)
        tallies.append((v1, t1))
        print(
            f"{args.scene} seed {seed}: rain end V {v0:.4f} T {t0:.4f}; tally ({settle:.1f} s later) "
            f"V {v1:.4f} T {t1:.4f}; wall {time.perf_counter() - clock:.0f} s",
            flush=True,
        )
    spread = [abs(t - 1.0) for _, t in tallies]
    print(
        f"{args.scene}: T's tally ratio mean {statistics.fmean(t for _, t in tallies):.4f}, "
        f"largest |ratio - 1| {max(spread):.4f} over {len(tallies)} seeds"
    )


if __name__ == "__main__":
    main()
