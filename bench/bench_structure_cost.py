"""What a structure built inside its owner's own zone costs the owner: the final volumes against a control.

    .venv/bin/python bench/bench_structure_cost.py [--rain-s 30] [--seed 1] [--only NAME ...]

The world of issue 32: 4 × 8 × 4 cells, two zones (V: x 0-1, T: x 2-3), the default rain for
``--rain-s`` s of simulated time, V's one vertical straight at (0, 0, 0). T builds, inside T's own zone,
one structure per run: the control (one straight), the catcher networks of the issue's table, and a
structure of each other part type (tee, cross, five-way, a vertical catcher, parts at the world's edge
and next to the zone boundary). The SPH and the flow network run as the sim node runs them (default
SimConfig), no ROS. A structure that only moves T's own rain within T's zone should change neither
player's volume: each row prints T's and V's final volume against the control (%), what came by pipe,
what was still on its way at the tally, and the water lost, by cause, in litres. Last, the steal: V with
two catchers on its ground, T with a catcher over each piped home, against V's catchers alone (what T's
catchers caught and what T gained). The worlds are tests/structure_worlds.py's (shared with
tests/test_structure_cost.py).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import structure_worlds as sw  # noqa: E402

LITRES = 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rain-s", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--only", nargs="*", help="structure names (substrings) to run besides the control")
    args = parser.parse_args()

    numba.set_num_threads(1)  # as the sim node does on a shared machine
    names = [n for n in sw.STRUCTURES if n == sw.CONTROL or not args.only or any(o in n for o in args.only)]
    print(f"{sw.SIZE} world, zones V x 0-1 / T x 2-3, {args.rain_s:g} s of the default rain, seed {args.seed}")
    print(
        f"{'T builds':34} {'V (L)':>8} {'T (L)':>8} {'dV':>7} {'dT':>7} {'T piped':>8} {'on its way':>10}"
        f" {'lost (L): box/budget':>21}"
    )
    control = None
    for name in names:
        start = time.perf_counter()
        sheet = sw.play(sw.STRUCTURES[name], args.rain_s, args.seed).sheet
        v, t = sheet.player(sw.V), sheet.player(sw.T)
        control = control or (v.volume, t.volume)
        dv, dt = (100 * (x / c - 1) for x, c in zip((v.volume, t.volume), control, strict=True))
        on_its_way = sheet.in_flight + sheet.in_catchers + sheet.in_pipes  # at the tally (Scores.rain_over)
        lost = f"{sheet.lost * LITRES:.1f}: {sheet.lost_out_of_bounds * LITRES:.1f}/{sheet.lost_refused * LITRES:.1f}"
        print(
            f"{name:34} {v.volume * LITRES:8.1f} {t.volume * LITRES:8.1f} {dv:+6.2f}% {dt:+6.2f}% "
            f"{t.by_pipe * LITRES:8.1f} {on_its_way * LITRES:10.1f} {lost:>21}"
            f"   ({time.perf_counter() - start:.0f} s; fallen {sheet.fallen * LITRES:.0f} L; tally at {sheet.sim_time:.1f} s)"
        )
    v_parts = [*sw.V_PARTS, *sw.V_CATCHERS]
    alone = sw.play(sw.TABLE[sw.CONTROL], args.rain_s, args.seed, v_parts).sheet
    stolen = sw.play([*sw.TABLE[sw.CONTROL], *sw.STEAL], args.rain_s, args.seed, v_parts)
    gain = stolen.sheet.player(sw.T).volume - alone.player(sw.T).volume
    loss = alone.player(sw.V).volume - stolen.sheet.player(sw.V).volume
    print(
        f"steal of two columns: T's catchers caught {stolen.caught * LITRES:.1f} L; T gained {gain * LITRES:.1f} L "
        f"({gain / stolen.caught:.1%} of the catch), V lost {loss * LITRES:.1f} L; tally at {stolen.sheet.sim_time:.1f} s"
    )


if __name__ == "__main__":
    main()
