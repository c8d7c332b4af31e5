"""How long water takes to run through the flow network: per level part, per vertical part, and a long chain.

    .venv/bin/python bench/bench_flow_transit.py [--capacity 0.01] [--rate 0.00278] [--dt 0.0333]

A catcher fed a steady rate (one 1 m² catcher's rain at 10 000 mm/h by default) drains through n
straight parts, level (a horizontal catcher, open far end) or vertical (a vertical catcher, down to the
ground). For each n it prints when the first water and 95 % of the steady flow come out, counted from
the start of the feed; the slope over n is the time per part. Uses only the network's public API and
``orientation.pointing``, so it measures other versions that have them (their checkout on PYTHONPATH).
"""

from __future__ import annotations

import argparse

from catchwater_model import orientation
from catchwater_model.parts import by_name
from catchwater_model.world import World
from catchwater_sim.flow import FlowNetwork, FlowParams

EAST, UP, DOWN = (1, 0, 0), (0, 0, 1), (0, 0, -1)


def _orientation(type_name: str, wanted: dict[int, tuple[int, int, int]]) -> int:
    return orientation.pointing(by_name(type_name), wanted)


def chain(n: int, level: bool) -> World:
    world = World((n + 2, 1, n + 2))
    if level:
        world.place("horizontal_catcher", (0, 0, 1), _orientation("horizontal_catcher", {0: EAST}), owner=1)
        for i in range(n):
            world.place("straight", (1 + i, 0, 1), _orientation("straight", {0: EAST}), owner=1)
    else:
        world.place("vertical_catcher", (0, 0, n), 0, owner=1)
        for k in range(n):
            world.place("straight", (0, 0, n - 1 - k), 0, owner=1)
    return world


def response(world: World, params: FlowParams, rate: float, dt: float, horizon: float) -> tuple[float, float]:
    """Seconds from the feed's start to the first water out and to 95 % of ``rate`` out."""
    net = FlowNetwork(world.parts.values(), world.links(), world.size, (), params)
    first = ninety_five = None
    for step in range(int(horizon / dt)):
        result = net.step(dt, {1: rate})
        out = (result.volume_delivered + result.volume_emitted) / dt
        t = (step + 1) * dt
        if first is None and out > 1e-6 * rate:
            first = t
        if out >= 0.95 * rate:
            ninety_five = t
            break
    return first, ninety_five


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--capacity", type=float, default=0.01, help="FlowParams.capacity, m³/s (the game's)")
    parser.add_argument("--rate", type=float, default=10_000 * 1e-3 / 3600, help="feed, m³/s")
    parser.add_argument("--dt", type=float, default=1 / 30, help="step, s (the sim's frame)")
    parser.add_argument("--horizon", type=float, default=600.0, help="give up after this many simulated s")
    args = parser.parse_args()
    params = FlowParams(capacity=args.capacity)
    print(f"feed {args.rate * 1e3:.2f} L/s, capacity {args.capacity * 1e3:.2f} L/s, dt {args.dt:.4f} s")
    for level in (True, False):
        rows = []
        for n in (1, 2, 3, 8):
            first, full = response(chain(n, level), params, args.rate, args.dt, args.horizon)
            rows.append((n, first, full))
            print(
                f"  {'level' if level else 'vertical'} catcher + {n} straight: first out {first:7.2f} s, 95 % {full:7.2f} s"
            )
        (n0, f0, t0), (n1, f1, t1) = rows[0], rows[2]
        print(
            f"  {'level' if level else 'vertical'} per part: first water {(f1 - f0) / (n1 - n0):.2f} s, "
            f"95 % {(t1 - t0) / (n1 - n0):.2f} s"
        )


if __name__ == "__main__":
    main()
