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
import os
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from catchwater_game.client import ClientError, GameClient
from catchwater_msgs_py import env, qos, topics

FLOODER = Path(__file__).resolve().parent.parent / "tests" / "peers" / "flooder.py"
TARGET_MEDIAN_MS = 50.0


def rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def place_all(players, count: int, first_cell: int) -> tuple[list[float], int]:
    """``count`` alternating placements; their commit → World latencies (ms) and how many got no answer."""
    watcher, latencies, unanswered = players[1], [], 0
    for n in range(count):
        who = players[n % 2]
        who.wait_for(who.is_my_turn, 10)
        revision = watcher.world.revision if watcher.world else 0
        cell = first_cell + n
        t0 = time.perf_counter()
        seq = who.place("straight", (cell % 20, (cell // 20) % 20, cell // 400), 0)
        try:
            who.wait_result(seq)
        except ClientError:
            unanswered += 1
            continue
        watcher.wait_for(lambda r=revision: watcher.world is not None and watcher.world.revision > r, 10)
        latencies.append((time.perf_counter() - t0) * 1e3)
        who.wait_for(lambda w=who, r=revision: w.game_state.world_revision > r, 10)
    return latencies, unanswered


def summary(latencies: list[float]) -> str:
    if not latencies:
        return "no placement answered"
    ordered = sorted(latencies)
    p99 = ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]
    return f"median {statistics.median(ordered):.1f} ms  p99 {p99:.1f} ms  max {ordered[-1]:.1f} ms"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=1000.0, help="forged commands per second")
    parser.add_argument("--count", type=int, default=40, help="placements per phase")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="catchwater-bench-flood-"))
    os.environ.setdefault("ROS_DOMAIN_ID", str(90 + os.getpid() % 10))
    os.environ["ROS_LOG_DIR"] = str(tmp / "log")
    os.environ["CATCHWATER_KEYS"] = str(tmp / "keys")
    env.apply()
    log = open(tmp / "game.log", "w")
    game = subprocess.Popen(
        [sys.executable, "-m", "catchwater_game.node", "--ros-args", "-p", f"journal_path:={tmp / 'j.sqlite'}"]
        + ["-p", "size:=[20,20,20]", "-p", "turn_timeout_s:=0.0", "-p", "command_rate_per_s:=1000.0"]
        + ["-p", "max_players:=2"],
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    from catchwater_msgs.msg import CommandResult

    flood_answers = [0]
    try:
        players = [GameClient(n, state_dir=tmp / "players") for n in ("alice", "bob")]
        for p in players:
            p.join()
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
        for p in players:
            p.close()
    finally:
        game.terminate()
        game.wait(10)


if __name__ == "__main__":
    main()
