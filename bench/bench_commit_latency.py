"""Commit → World latency: a player's PLACE until the new part is in World, seen by another process.

Starts the game node in its own process (temporary journal, loopback DDS),
two players in this process, and times N placements from publishing the
signed command to receiving the World whose revision includes it.

    .venv/bin/python bench/bench_commit_latency.py [--count 200]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from catchwater_game.client import GameClient
from catchwater_msgs_py import env

TARGET_MEDIAN_MS = 50.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=200)
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="catchwater-bench-"))
    os.environ.setdefault("ROS_DOMAIN_ID", str(90 + os.getpid() % 10))
    os.environ["ROS_LOG_DIR"] = str(tmp / "log")
    os.environ["CATCHWATER_KEYS"] = str(tmp / "keys")  # this run's signing keys, not the user's
    env.apply()
    game = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "catchwater_game.node",
            "--ros-args",
            "-p",
            f"journal_path:={tmp / 'j.sqlite'}",
            "-p",
            "size:=[20,20,20]",
            "-p",
            "turn_timeout_s:=0.0",
            "-p",
            "command_rate_per_s:=1000.0",
            "-p",
            "max_players:=2",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        players = [GameClient(n, state_dir=tmp / "keys") for n in ("alice", "bob")]
        for p in players:
            p.join()
        watcher = players[1]
        cells = [(i, j, k) for k in range(20) for j in range(20) for i in range(20)]
        latencies = []
        for n in range(args.count):
            who = players[n % 2]
            who.wait_for(who.is_my_turn, 10)
            revision = watcher.world.revision if watcher.world else 0
            t0 = time.perf_counter()
            who.place("straight", cells[n], 0)
            watcher.wait_for(lambda r=revision: watcher.world is not None and watcher.world.revision > r, 10)
            latencies.append((time.perf_counter() - t0) * 1e3)
            who.wait_for(lambda w=who, r=revision: w.game_state.world_revision > r, 10)
        latencies.sort()
        p99 = latencies[min(len(latencies) - 1, int(0.99 * len(latencies)))]
        print(f"commit → World latency over {len(latencies)} placements (loopback, Fast DDS profile):")
        print(
            f"  median {statistics.median(latencies):.2f} ms   p99 {p99:.2f} ms   max {latencies[-1]:.2f} ms"
            f"   (target median < {TARGET_MEDIAN_MS:.0f} ms)"
        )
        for p in players:
            p.close()
    finally:
        game.terminate()
        game.wait(10)


if __name__ == "__main__":
    main()
