"""Players through a flood: are their commands answered, how fast, and what it costs the game node.

Starts the game node in its own process (temporary journal and keys, loopback DDS) and two players in
this process; times N placements (publishing the signed PLACE until the other player's World holds it)
first without and then during a flood from other processes (tests/peers/flooder.py), one per ``--mode``:
``forged`` random MACs for the first player's id (a tenth for unknown ids), ``replay`` the first player's
first command again and again, ``spectator`` a joined spectator's own signed commands, each refused.
Prints the answered and dropped counts, latency median and p99 of both phases, and the game node's RSS
and CPU time over the flood.

    .venv/bin/python bench/bench_flood.py [--rate 1000] [--count 40] [--mode forged] [--mode replay ...]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

from catchwater_msgs.msg import CommandResult
from game_bench import TARGET_MEDIAN_MS, game_with_players, isolated_run, place_all, summary

from catchwater_msgs_py import qos, topics
from catchwater_msgs_py.codes import CommandKind

FLOODER = Path(__file__).resolve().parent.parent / "tests" / "peers" / "flooder.py"


def rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


#: Answer codes by flood: what the game says to each kind.
FLOOD_CODES = {"forged": (1, 2, 10), "replay": (9,), "spectator": None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=1000.0, help="forged commands per second")
    parser.add_argument("--count", type=int, default=40, help="placements per phase")
    parser.add_argument("--mode", action="append", choices=sorted(FLOOD_CODES), help="flood kind (repeatable)")
    args = parser.parse_args()
    modes = args.mode or ["forged"]
    tmp = isolated_run("catchwater-bench-flood-")
    log = open(tmp / "game.log", "w")

    flood_answers = dict.fromkeys(modes, 0)
    with game_with_players(tmp, log) as (game, players):
        victim = players[0].seat.player_id
        seated = {p.seat.player_id for p in players}
        lock = threading.Lock()

        def count(msg):
            for mode in modes:
                codes = FLOOD_CODES[mode]
                if (msg.player not in seated) if codes is None else (msg.code in codes):
                    with lock:
                        flood_answers[mode] += 1

        players[1].node.create_subscription(
            CommandResult, topics.COMMAND_RESULT, count, qos.for_topic(topics.COMMAND_RESULT)
        )
        quiet, quiet_lost = place_all(players, args.count, 0)
        rss_before = rss_mib(game.pid)
        duration = max(10.0, args.count * 0.5)
        flooders = {}
        for mode in modes:
            ready = tmp / f"flooding-{mode}"
            argv = [sys.executable, str(FLOODER), str(victim), str(args.rate), str(duration), str(ready)]
            argv += ["--mode", mode, "--state", str(tmp / "flood-keys")]
            flooders[mode] = (subprocess.Popen(argv, stdout=subprocess.PIPE, text=True), ready)
        for mode, (_proc, ready) in flooders.items():
            step = 1
            while not ready.exists():
                if mode == "replay":  # the replayer waits for a command of the victim's to capture
                    players[0].request(CommandKind.MOVE, delta=(step, 0, 0))
                    step = -step
                time.sleep(0.2)
        flood_start, cpu_before = time.monotonic(), cpu_s(game.pid)
        loud, loud_lost = place_all(players, args.count, args.count)
        in_flood = time.monotonic() - flood_start
        sent = {
            m: json.loads(p.communicate(timeout=duration + 60)[0].strip().splitlines()[-1])
            for m, (p, _r) in flooders.items()
        }
        flood_s = time.monotonic() - flood_start
        rss_after, cpu = rss_mib(game.pid), (cpu_s(game.pid) - cpu_before) / flood_s
        time.sleep(5.5)  # the node reports its drop count at most every 5 s
        log.flush()
        drops = re.findall(r"dropping them unanswered \((\d+) so far", (tmp / "game.log").read_text())
        print(
            f"game node RSS: {rss_before:.1f} MiB before the flood, {rss_after:.1f} MiB after; CPU {cpu:.0%} of a core in it"
        )
        print(f"without flood: {len(quiet)}/{args.count} placements answered; commit -> World {summary(quiet)}")
        print(f"during the floods (the placements took {in_flood:.1f} s of them):")
        print(
            f"  {len(loud)}/{args.count} placements answered ({loud_lost} unanswered); commit -> World {summary(loud)}"
        )
        for mode, figures in sent.items():
            print(
                f"  {mode}: {figures['sent']} commands at {figures['rate_hz']:.0f} Hz in {figures['elapsed_s']:.1f} s, "
                f"answered {flood_answers[mode]}, unanswered {figures['sent'] - flood_answers[mode]}"
            )
        print(f"  the node's last report of unauthenticated commands dropped: {drops[-1] if drops else 0}")
        print(f"  target: every placement answered, median < {TARGET_MEDIAN_MS:.0f} ms")


if __name__ == "__main__":
    main()
