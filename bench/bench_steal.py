"""A thief's catcher over a victim's, piped home: what it delivers, how soon, and what it does to the scores.

    .venv/bin/python bench/bench_steal.py [--world demo|default] [--rain-s 40] [--pipe 4|2|7] [--flow-only]

Victim V (zone x < half) has a vertical catcher on the ground; thief T puts a horizontal catcher right
above it and pipes it home (T's zone x >= half): ``--pipe 4`` an elbow and three straights down, 2 an
elbow and one straight, 7 a seven-part network counting the catcher, the long way round. The SPH and the flow network run as the sim node runs
them (default SimConfig, the demo's particle budget), no ROS. Prints, every few seconds, what T's
catcher has collected (released into the network) and what T's pipe has delivered, then the steady
fraction and both players' ratios at the end of the rain and at the tally (``Scores.rain_over``).
Uses only long-standing APIs (and ``orientation.pointing``), so it measures other versions that have them
with their checkout on PYTHONPATH.
"""

from __future__ import annotations

import argparse
import time

import numba

from catchwater_model import orientation
from catchwater_model.parts import by_name
from catchwater_model.world import World, ground_zones
from catchwater_sim.config import MM_PER_H_IN_M_PER_S, SimConfig
from catchwater_sim.flow import FlowNetwork, FlowParams, TransducerAverage
from catchwater_sim.water import Water
from catchwater_sim.world_spec import from_world

V, T = 1, 2
EAST, NORTH, UP, DOWN, WEST, SOUTH = (1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, -1), (-1, 0, 0), (0, -1, 0)
WORLDS = {"demo": ((4, 4, 4), 6000), "default": ((8, 8, 6), 10_000)}


def facing(type_name: str, wanted: dict[int, tuple[int, int, int]]) -> int:
    return orientation.pointing(by_name(type_name), wanted)


def steal_world(size, pipe: int):
    """The world and T's catcher id: V's catcher at (h-1, y, 0), T's right above it at the top."""
    world = World(size)
    h, y, top = size[0] // 2, 1, 3
    world.place("vertical_catcher", (h - 1, y, 0), 0, owner=V)
    catcher = world.place(
        "horizontal_catcher", (h - 1, y, top if pipe != 2 else 1), facing("horizontal_catcher", {0: EAST}), owner=T
    )
    if pipe == 2:
        world.place("elbow", (h, y, 1), facing("elbow", {1: WEST, 0: DOWN}), owner=T)
        world.place("straight", (h, y, 0), 0, owner=T)
    elif pipe == 4:
        world.place("elbow", (h, y, top), facing("elbow", {1: WEST, 0: DOWN}), owner=T)
        for k in range(top - 1, -1, -1):
            world.place("straight", (h, y, k), 0, owner=T)
    else:  # 7: east, north, then down
        world.place("straight", (h, y, top), facing("straight", {0: EAST}), owner=T)
        world.place("elbow", (h + 1, y, top), facing("elbow", {0: WEST, 1: NORTH}), owner=T)
        world.place("elbow", (h + 1, y + 1, top), facing("elbow", {1: SOUTH, 0: DOWN}), owner=T)
        for k in range(top - 1, -1, -1):
            world.place("straight", (h + 1, y + 1, k), 0, owner=T)
    return from_world(world, ground_zones(size, [V, T])), catcher.id


def flow_only(spec, catcher: int, column: float, rain_s: float, tau_s: float, every: float) -> None:
    """The same structure without the SPH: T's catcher counts ``column`` m³/s for ``rain_s``, then nothing.

    Shows what the network alone does with the catch (the transducer average, then the pipe)."""

    config = SimConfig()
    dt = config.frame_period_s
    params = FlowParams(capacity=config.pipe_capacity_m3_s, cell_size=spec.cell_size)
    bore = getattr(config, "pipe_bore_m", None)
    if bore is not None:
        params = FlowParams(capacity=config.pipe_capacity_m3_s, cell_size=spec.cell_size, bore=bore)
    net = FlowNetwork(spec.parts, spec.links, spec.size, spec.zones, params)
    average = TransducerAverage(config.transducer_tau_s if tau_s < 0 else tau_s)
    counted = delivered = 0.0
    first = None
    marks = {round(x / dt) for x in (rain_s / 2, rain_s)}
    at = {}
    for n in range(1, round((rain_s + 60) / dt) + 1):
        t = n * dt
        catch = column * dt if t <= rain_s + 1e-9 else 0.0
        counted += catch
        result = net.step(dt, average.step(dt, {catcher: catch}))
        delivered += result.delivered.get(T, 0.0)
        if first is None and delivered > 0:
            first = t
        if n in marks:
            at[n] = (counted, delivered)
        if n % round(every / dt) == 0 and t <= rain_s + 10:
            print(f"  t {t:6.1f} s  T caught {counted * 1e3:7.1f} L  T's pipe delivered {delivered * 1e3:7.1f} L")
    (c0, d0), (c1, d1) = (at[k] for k in sorted(at))
    print(f"first delivery {first:.2f} s after the catch began")
    print(
        f"steady ({rain_s / 2:.0f}-{rain_s:.0f} s): caught {(c1 - c0) / (rain_s / 2) * 1e3:.2f} L/s, "
        f"delivered {(d1 - d0) / (rain_s / 2) * 1e3:.2f} L/s = {(d1 - d0) / (c1 - c0):.1%}"
    )
    print(f"by the rain's end {d1 / c1:.1%} of the catch delivered; 60 s later {delivered / counted:.1%}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", choices=sorted(WORLDS), default="demo")
    parser.add_argument("--rain-s", type=float, default=40.0)
    parser.add_argument("--pipe", type=int, choices=(2, 4, 7), default=4)
    parser.add_argument("--every", type=float, default=2.0, help="print every this many simulated s")
    parser.add_argument("--flow-only", action="store_true", help="no SPH: feed T's catcher its column's rain")
    parser.add_argument("--tau", type=float, default=-1.0, help="--flow-only: transducer τ, s (<0: the default)")
    args = parser.parse_args()
    size, budget = WORLDS[args.world]
    config = SimConfig(particle_budget=budget)

    numba.set_num_threads(max(1, config.threads))  # as the sim node does: one thread on a shared machine
    spec, catcher = steal_world(size, args.pipe)
    if args.flow_only:
        column = config.rain_intensity_mm_h * MM_PER_H_IN_M_PER_S * 1.0
        print(f"flow only: {column * 1e3:.2f} L/s into T's catcher for {args.rain_s:.0f} s, pipe of {args.pipe} parts")
        flow_only(spec, catcher, column, args.rain_s, args.tau, args.every)
        return
    water = Water(config, spec)
    water.set_rain(True, duration_s=args.rain_s)
    column = config.rain_intensity_mm_h * MM_PER_H_IN_M_PER_S * 1.0
    print(
        f"world {size}, rain {config.rain_intensity_mm_h:.0f} mm/h for {args.rain_s:.0f} s "
        f"({column * 1e3:.2f} L/s on T's 1 m² catcher), pipe of {args.pipe} parts"
    )
    collected = 0.0
    rows = []
    every = round(args.every / water.frame_dt)
    clock = time.perf_counter()
    at_rain_end = None
    while True:
        water.step_frame()
        flow = water.last_flow
        collected += flow.part(catcher).transducer_rate * flow.dt
        piped = water.delivered_by_pipes().get(T, 0.0)
        rows.append((water.sim_time, collected, piped))
        sheet = water.scores()
        if water.frame % every == 0:
            print(
                f"  t {water.sim_time:6.1f} s  T collected {collected * 1e3:7.1f} L  T piped {piped * 1e3:7.1f} L  "
                f"V piped {water.delivered_by_pipes().get(V, 0.0) * 1e3:6.1f} L"
            )
        if at_rain_end is None and water.rain.over:
            at_rain_end, piped_at_rain_end = sheet, piped
        if sheet.rain_over or water.sim_time > args.rain_s + 60:
            break
    first = next((t for t, _, p in rows if p > 0), None)
    start = next((t for t, c, _ in rows if c > 0), None)
    # Steady: the second half of the rain.
    t0 = args.rain_s / 2
    a = next(r for r in rows if r[0] >= t0)
    b = next(r for r in rows if r[0] >= args.rain_s)
    steady = (b[2] - a[2]) / (b[1] - a[1]) if b[1] > a[1] else float("nan")
    print(
        f"T's catcher first releases at {start:.2f} s; T's pipe first delivers at {first:.2f} s "
        f"({first - start:.2f} s later)"
    )
    print(
        f"steady ({t0:.0f}-{args.rain_s:.0f} s): T collects {(b[1] - a[1]) / (b[0] - a[0]) * 1e3:.2f} L/s, "
        f"delivers {(b[2] - a[2]) / (b[0] - a[0]) * 1e3:.2f} L/s = {steady:.1%}"
    )
    for name, s in (("rain end", at_rain_end), ("tally", sheet)):
        print(
            f"{name:>8} t {s.sim_time:6.1f} s: V {s.player(V).volume:.3f} m³ ratio {s.player(V).ratio:.3f}, "
            f"T {s.player(T).volume:.3f} m³ ratio {s.player(T).ratio:.3f}; "
            f"T's pipe {water.delivered_by_pipes().get(T, 0.0) if s is sheet else piped_at_rain_end:.3f} m³, "
            f"in pipes {s.in_pipes * 1e3:.1f} L, rain_over {s.rain_over}"
        )
    print(f"wall {time.perf_counter() - clock:.0f} s")


if __name__ == "__main__":
    main()
