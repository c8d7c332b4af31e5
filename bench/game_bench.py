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

from catchwater_game.players.client import ClientError, GameClient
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


#: The benchmarks' players, in seat order.
NAMES = ("alice", "bob", "carol", "dora")


def start_game(tmp: Path, output=subprocess.DEVNULL, seats: int = 2) -> subprocess.Popen:
    """The game node in its own process: ``seats`` seats (it starts once all are taken), no turn timeout, a
    command budget no player reaches."""
    params = {
        "journal_path": tmp / "j.sqlite",
        "size": f"[{WORLD_EDGE},{WORLD_EDGE},{WORLD_EDGE}]",
        "turn_timeout_s": 0.0,
        "command_rate_per_s": 1000.0,
        "min_players": seats,
        "max_players": seats,
        "start_delay_s": 0.0,
    }
    args = [item for key, value in params.items() for item in ("-p", f"{key}:={value}")]
    return subprocess.Popen(
        [sys.executable, "-m", "catchwater_game.server.node", "--ros-args", *args],
        stdout=output,
        stderr=subprocess.STDOUT,
    )


@contextmanager
def game_with_players(
    tmp: Path, output=subprocess.DEVNULL, seats: int = 2
) -> Iterator[tuple[subprocess.Popen, list[GameClient]]]:
    """The game node (:func:`start_game`) and ``seats`` players joined to it (alice, bob, ...); all closed at
    the end."""
    if not 2 <= seats <= len(NAMES):
        raise ValueError(f"seats must be 2..{len(NAMES)}, got {seats}")
    game = start_game(tmp, output, seats)
    players: list[GameClient] = []
    try:
        players = [GameClient(name, state_dir=tmp / "players") for name in NAMES[:seats]]
        for player in players:
            player.join()
        yield game, players
    finally:
        for player in players:
            player.close()
        game.terminate()
        game.wait(10)


def place_all(players, count: int, first_cell: int = 0) -> tuple[list[float], int]:
    """``count`` placements in turn order; their commit → World latencies (ms, publishing the signed PLACE until
    the next player's World holds it) and how many got no answer."""
    latencies, unanswered = [], 0
    for n in range(count):
        who, watcher = players[n % len(players)], players[(n + 1) % len(players)]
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
        watcher.wait_for(lambda w=watcher, r=revision: w.world is not None and w.world.revision > r, 10)
        latencies.append((time.perf_counter() - t0) * 1e3)
        who.wait_for(lambda w=who, r=revision: w.game_state.world_revision > r, 10)
    return latencies, unanswered


def summary(latencies: list[float]) -> str:
    if not latencies:
        return "no placement answered"
    ordered = sorted(latencies)
    p99 = ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]
    return f"median {statistics.median(ordered):.1f} ms  p99 {p99:.1f} ms  max {ordered[-1]:.1f} ms"
