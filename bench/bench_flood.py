"""Players through a keyless flood: are their commands answered, how fast, and what it costs the game node.

Starts the game node in its own process (temporary journal and keys, loopback DDS) and two players in
this process; times N placements (publishing the signed PLACE until the other player's World holds it)
first without and then during a flood of forged commands from another process
(tests/peers/flooder.py: random MACs for the first player's id, a tenth for unknown ids). Prints the
answered and dropped counts, latency median and p99 of both phases, and the game node's RSS before and
after the flood.

    .venv/bin/python bench/bench_flood.py [--rate 1000] [--count 40]
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

from game_bench import TARGET_MEDIAN_MS, game_with_players, isolated_run, place_all, summary

from catchwater_msgs_py import qos, topics

FLOODER = Path(__file__).resolve().parent.parent / "tests" / "peers" / "flooder.py"


def rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=1000.0, help="forged commands per second")
    parser.add_argument("--count", type=int, default=40, help="placements per phase")
    args = parser.parse_args()
    tmp = isolated_run("catchwater-bench-flood-")
    log = open(tmp / "game.log", "w")
    from catchwater_msgs.msg import CommandResult

    flood_answers = [0]
    with game_with_players(tmp, log) as (game, players):
        victim = players[0].seat.player_id
        lock = threading.Lock()

        def count(msg):
            if msg.code in (1, 2, 10):  # BAD_MAC, UNKNOWN_PLAYER, MALFORMED: answers to the flood
                with lock:
                    flood_answers[0] += 1

        players[1].node.create_subscription(
            CommandResult, topics.COMMAND_RESULT, count, qos.for_topic(topics.COMMAND_RESULT)
        )
        quiet, quiet_lost = place_all(players, args.count, 0)
        rss_before = rss_mib(game.pid)
        duration = max(10.0, args.count * 0.5)
        ready = tmp / "flooding"
        flooder = subprocess.Popen(
            [sys.executable, str(FLOODER), str(victim), str(args.rate), str(duration), str(ready)],
            stdout=subprocess.PIPE,
            text=True,
        )
        while not ready.exists():
            time.sleep(0.05)
        flood_start = time.monotonic()
        loud, loud_lost = place_all(players, args.count, args.count)
        in_flood = time.monotonic() - flood_start
        sent = json.loads(flooder.communicate(timeout=duration + 60)[0].strip().splitlines()[-1])
        rss_after = rss_mib(game.pid)
        time.sleep(5.5)  # the node reports its drop count at most every 5 s
        log.flush()
        drops = re.findall(r"dropping them unanswered \((\d+) so far", (tmp / "game.log").read_text())
        print(f"game node RSS: {rss_before:.1f} MiB before the flood, {rss_after:.1f} MiB after")
        print(f"without flood: {len(quiet)}/{args.count} placements answered; commit -> World {summary(quiet)}")
        print(
            f"during a {sent['rate_hz']:.0f} Hz flood ({sent['sent']} forged commands in {sent['elapsed_s']:.1f} s; "
            f"the placements took {in_flood:.1f} s of it):"
        )
        print(
            f"  {len(loud)}/{args.count} placements answered ({loud_lost} unanswered); commit -> World {summary(loud)}"
        )
        print(
            f"  forged commands answered {flood_answers[0]}, dropped unanswered {sent['sent'] - flood_answers[0]} "
            f"(the node's last report: {drops[-1] if drops else 0} so far)"
        )
        print(f"  target: every placement answered, median < {TARGET_MEDIAN_MS:.0f} ms")


if __name__ == "__main__":
    main()
