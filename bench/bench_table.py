"""A full table at the default settings: ``catchwater up`` with N bots (default four), headless, recorded to a bag.

Prints the game's wall time (start of ``up`` to its exit), the live particles at their peak, and the sim's
real-time factor over the rain (simulated rain seconds over the wall seconds they took, from the bag's
Scores), so that what a four-player game costs can be read next to a two-player one.

    .venv/bin/python bench/bench_table.py [--bots 4] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from catchwater_bag import bag
from catchwater_game.ops.launcher import entry_point
from catchwater_msgs_py import topics

STRATEGIES = ("greedy", "greedy", "random", "random")
NAMES = ("a", "b", "c", "d")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bots", type=int, default=4, choices=(2, 3, 4))
    parser.add_argument("--out", type=Path, default=None, help="folder for the run (default: a temporary one)")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="catchwater-table-"))
    env = {**os.environ, "ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", str(80 + os.getpid() % 10))}
    env["ROS_LOG_DIR"] = str(out / "log")
    argv = ["up", "--no-viz", "--record", "--runs-dir", str(out / "runs")]
    for name, strategy in zip(NAMES[: args.bots], STRATEGIES, strict=False):
        argv += ["--bot", f"{name}:{strategy}"]
    started = time.monotonic()
    done = subprocess.run(entry_point("catchwater", "catchwater_game.ops.cli", *argv), env=env, capture_output=True,
                          text=True)  # fmt: skip
    wall = time.monotonic() - started
    if done.returncode != 0:
        print(done.stdout[-3000:], done.stderr[-3000:], sep="\n")
        return done.returncode
    (run_dir,) = (out / "runs").iterdir()
    peak, raining = 0, []
    for item, msg in bag.decoded(run_dir / "bag", {topics.SIM_STATS, topics.SCORES}):
        if item.topic == topics.SIM_STATS:
            peak = max(peak, int(msg.particles))
        elif msg.rain_time > 0.0:
            raining.append((item.log_time_ns * 1e-9, float(msg.rain_time)))
    (t0, r0), (t1, r1) = raining[0], raining[-1]
    table = done.stdout[done.stdout.find("Final scores") :].splitlines()
    print(f"{args.bots} bots, default parameters: {wall:.0f} s wall from `up` to its exit")
    print(f"live particles at peak: {peak}")
    print(
        f"sim real-time factor over the rain: {(r1 - r0) / (t1 - t0):.2f} ({r1 - r0:.1f} s of rain in {t1 - t0:.1f} s)"
    )
    print(*table[: 3 + args.bots], sep="\n")
    print(f"the run is in {run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
