"""What the game benchmarks share: an isolated run of the real game node, alternating placements, latencies.

Not a benchmark itself; ``bench_commit_latency.py`` and ``bench_flood.py`` import it (run from the repo root,
``bench/`` is on the path as the script's folder).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from catchwater_game.client import ClientError, GameClient
from catchwater_msgs_py import env

#: Edge of the benchmarks' cubic world, cells: room for 8000 placements.
WORLD_EDGE = 20
#: Median commit → World latency the game aims at, ms.
TARGET_MEDIAN_MS = 50.0


def isolated_run(prefix: str) -> Path:
    """A fresh temporary folder for this run's logs, journal and keys, and this process's ROS environment."""
    tmp = Path(tempfile.mkdtemp(prefix=prefix))
    os.environ.setdefault("ROS_DOMAIN_ID", str(90 + os.getpid() % 10))
    os.environ["ROS_LOG_DIR"] = str(tmp / "log")
    os.environ["CATCHWATER_KEYS"] = str(tmp / "keys")  # this run's signing keys, not the user's
    env.apply()
    return tmp


def start_game(tmp: Path, output=subprocess.DEVNULL) -> subprocess.Popen:
    """The game node in its own process: two seats, no turn timeout, a command budget no player reaches."""
    params = {
        "journal_path": tmp / "j.sqlite",
        "size": f"[{WORLD_EDGE},{WORLD_EDGE},{WORLD_EDGE}]",
        "turn_timeout_s": 0.0,
        "command_rate_per_s": 1000.0,
        "max_players": 2,
    }
    args = [item for key, value in params.items() for item in ("-p", f"{key}:={value}")]
    return subprocess.Popen(
        [sys.executable, "-m", "catchwater_game.node", "--ros-args", *args], stdout=output, stderr=subprocess.STDOUT
    )


@contextmanager
def game_with_two_players(tmp: Path, output=subprocess.DEVNULL) -> Iterator[tuple[subprocess.Popen, list[GameClient]]]:
    """The game node (:func:`start_game`) and two players joined to it, alice and bob; all closed at the end."""
    game = start_game(tmp, output)
    players: list[GameClient] = []
    try:
        players = [GameClient(name, state_dir=tmp / "players") for name in ("alice", "bob")]
        for player in players:
            player.join()
        yield game, players
    finally:
        for player in players:
            player.close()
        game.terminate()
        game.wait(10)


def place_all(players, count: int, first_cell: int = 0) -> tuple[list[float], int]:
    """``count`` alternating placements; their commit → World latencies (ms, publishing the signed PLACE until
    the other player's World holds it) and how many got no answer."""
    watcher, latencies, unanswered = players[1], [], 0
    for n in range(count):
        who = players[n % 2]
        who.wait_for(who.is_my_turn, 10)
        revision = watcher.world.revision if watcher.world else 0
        cell = first_cell + n
        t0 = time.perf_counter()
        seq = who.place("straight", (cell % WORLD_EDGE, (cell // WORLD_EDGE) % WORLD_EDGE, cell // WORLD_EDGE**2), 0)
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
