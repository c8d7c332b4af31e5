"""Benchmark of the SPH step (a script, not a test): throughput, stage shares and JIT cost.

For each N it builds a dam break of about N particles (catchwater_sim.sph.scenes.dam_break), lets it
run until the surge is under way, then times whole steps with 1 and with 2 threads and prints
ms/step, million particle-steps per second, the mean neighbour count and each stage's share. The
largest N is then timed once more later in the collapse, at about the reference's neighbour count.
Finally it times the first step of a fresh process twice with one numba cache directory: the
first process compiles (cold cache), the second only loads (warm cache).

Reference point (the issue): a tuned numba SPH reaches ~1.7 M particle-steps/s on one thread and
~3.4 M on two at N = 100 000 with ~36 neighbours. The machine is shared by several engineers, so
numbers taken while others run are pessimistic; the script prints the load average next to them.

    .venv/bin/python bench/bench_sph.py                 # N = 5 000, 20 000, 100 000
    .venv/bin/python bench/bench_sph.py --sizes 2000 --steps 3 --repeats 1 --warmup 0.01 --no-jit   # toy run
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba

from catchwater_sim.sph import SPHParams
from catchwater_sim.sph.fluid import STAGES
from catchwater_sim.sph.scenes import dam_break

DEFAULT_SIZES = (5_000, 20_000, 100_000)
#: Warm-up (simulated s) after which the largest dam break has spread flat on the floor with ~34
#: neighbours, near the reference's ~36; the default warm-up times the column at ~27.
REFERENCE_STATE_WARMUP = 0.5
#: The issue's reference throughput at N = 100 000 (million particle-steps per second).
REFERENCE = {1: 1.7, 2: 3.4}

FIRST_STEP_SNIPPET = """
import time
t0 = time.perf_counter()
from catchwater_sim.sph.scenes import dam_break
fluid = dam_break(0.2)
t1 = time.perf_counter()
fluid.step_frame(fluid.params.max_time_step)
t2 = time.perf_counter()
fluid.step_frame(fluid.params.max_time_step)
t3 = time.perf_counter()
print(f"{t1 - t0:.3f} {t2 - t1:.3f} {t3 - t2:.4f}")
"""


def column_for(count: int, spacing: float) -> float:
    """Edge (m) of the cubic dam-break column holding about ``count`` particles."""
    return round(count ** (1.0 / 3.0)) * spacing


def time_steps(fluid, steps: int) -> tuple[float, dict[str, float], int]:
    """(ms per step, ms per stage per step, substeps) over ``steps`` single-substep frames."""
    dt = fluid.params.max_time_step
    stage_totals = dict.fromkeys(STAGES, 0.0)
    substeps = 0
    start = time.perf_counter()
    for _ in range(steps):
        stats = fluid.step_frame(dt)
        substeps += stats.substeps
        for stage, ms in stats.stage_ms.items():
            stage_totals[stage] += ms
    elapsed = time.perf_counter() - start
    return 1e3 * elapsed / substeps, {k: v / substeps for k, v in stage_totals.items()}, substeps


def bench_size(count: int, steps: int, warmup: float, threads: list[int], repeats: int) -> None:
    params = SPHParams()
    column = column_for(count, params.spacing)
    fluid = dam_break(column, params)
    big_t = warmup * math.sqrt(2.0 * params.gravity / column)
    while warmup > 0.0:
        frame = min(warmup, 1.0 / 30.0)
        fluid.step_frame(frame)
        warmup -= frame
    stats = fluid.step_frame(params.max_time_step)
    # Every thread count and repeat starts from this same state: the collapsing column grows more
    # neighbours every step (27 -> 33 in 0.15 s), so timing one after another would not compare alike.
    snapshot = copy.deepcopy(fluid)
    print(f"\nN = {fluid.count} (column {column:.2f} m, warmed up to T = {big_t:.2f}), "
          f"mean neighbours {stats.mean_neighbours:.1f} (+ self), load average {os.getloadavg()[0]:.1f}")  # fmt: skip
    print(f"median (and best) of {repeats} runs of {steps} steps from that state; the best is what the code can do")
    print("when no other tenant of the machine interferes (timings here vary by 10-30 % between identical runs)")
    print("threads  ms/step  M particle-steps/s  (best)  vs reference   " + "  ".join(f"{s:>9}" for s in STAGES))
    for thread_count in threads:
        numba.set_num_threads(thread_count)
        runs = []
        for _ in range(repeats):
            run = copy.deepcopy(snapshot)
            time_steps(run, 1)
            runs.append(time_steps(run, steps))
        ordered = sorted(runs, key=lambda r: r[0])
        ms, stages, _ = ordered[len(runs) // 2]
        rate, best = fluid.count / ms / 1e3, fluid.count / ordered[0][0] / 1e3
        versus = f"{rate / REFERENCE[thread_count]:6.2f}x" if thread_count in REFERENCE else "      "
        shares = "  ".join(f"{100.0 * stages[s] / ms:8.1f}%" for s in STAGES)
        print(f"{thread_count:7d}  {ms:7.2f}  {rate:18.2f}  {best:6.2f}  {versus}       {shares}")
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def bench_first_step() -> None:
    """Time the first step of two fresh processes sharing a new numba cache: compile, then load."""
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory(prefix="sph-bench-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(root))
        print("\nfirst step in a fresh process (numba cache in a new directory):")
        print("process  cache  import+setup (s)  first step (s)  second step (s)")
        for label in ("1st", "2nd"):
            out = subprocess.run([sys.executable, "-c", FIRST_STEP_SNIPPET], env=env, capture_output=True,
                                 text=True, check=True, cwd=root)  # fmt: skip
            setup, first, second = out.stdout.split()
            print(f"{label:>7}  {'cold' if label == '1st' else 'warm':>5}  {setup:>16}  {first:>14}  {second:>15}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=list(DEFAULT_SIZES), help="particle counts")
    parser.add_argument("--steps", type=int, default=5, help="timed steps per run")
    parser.add_argument("--repeats", type=int, default=5, help="runs per size and thread count (the median is shown)")
    parser.add_argument("--warmup", type=float, default=0.15, help="simulated seconds before timing (s)")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="thread counts to time")
    parser.add_argument("--no-jit", action="store_true", help="skip the fresh-process first-step timing")
    parser.add_argument(
        "--no-reference-state",
        action="store_true",
        help=f"skip the extra run of the largest size after {REFERENCE_STATE_WARMUP} s (~34 neighbours, like the reference)",
    )
    args = parser.parse_args(argv)
    threads = [t for t in args.threads if 1 <= t <= numba.config.NUMBA_NUM_THREADS]
    print(f"numba {numba.__version__}, threading layer {numba.config.THREADING_LAYER}, "
          f"{numba.config.NUMBA_NUM_THREADS} threads available; shared machine: figures are pessimistic")  # fmt: skip
    for count in args.sizes:
        bench_size(count, args.steps, args.warmup, threads, args.repeats)
    if not args.no_reference_state and args.warmup < REFERENCE_STATE_WARMUP:
        print(f"\nthe largest size again, later in the collapse (warm-up {REFERENCE_STATE_WARMUP} s): at N = 100 000 "
              "about 34 neighbours, near the reference's ~36")  # fmt: skip
        bench_size(max(args.sizes), args.steps, REFERENCE_STATE_WARMUP, threads, args.repeats)
    if not args.no_jit:
        bench_first_step()


if __name__ == "__main__":
    main()
