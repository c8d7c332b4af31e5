"""Commit → World latency: a player's PLACE until the new part is in World, seen by another process.

Starts the game node in its own process (temporary journal, loopback DDS),
two players in this process, and times N placements from publishing the
signed command to receiving the World whose revision includes it.

    .venv/bin/python bench/bench_commit_latency.py [--count 200] [--players 4]
"""

from __future__ import annotations

import argparse

from game_bench import TARGET_MEDIAN_MS, game_with_players, isolated_run, place_all, summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=200)
    parser.add_argument("--players", type=int, default=2, help="seated players, 2-4 (each places in turn)")
    args = parser.parse_args()
    with game_with_players(isolated_run("catchwater-bench-"), seats=args.players) as (_, players):
        latencies, unanswered = place_all(players, args.count)
    print(f"commit → World latency over {len(latencies)} placements, {args.players} players (loopback, Fast DDS):")
    print(f"  {summary(latencies)}   ({unanswered} unanswered; target median < {TARGET_MEDIAN_MS:.0f} ms)")


if __name__ == "__main__":
    main()
