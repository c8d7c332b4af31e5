"""Discovery across two 'hosts' (network namespaces on a switch of their own), for each discovery mode:
seconds from a player's process start to its seat, and the doctor's round-trip to the game.

Multicast runs on a switch that forwards multicast; static peers and the discovery server run on one
that drops it. Needs root and iproute2; everything is made and deleted by the script.

    sudo .venv/bin/python bench/bench_discovery.py [--runs 3]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from netns_support import Lan  # noqa: E402

from catchwater_game.ops import launcher  # noqa: E402
from catchwater_msgs_py import env as cw_env  # noqa: E402

PLAYER = Path(__file__).resolve().parent.parent / "tests" / "peers" / "scripted_player.py"
MODES = ("multicast", "static peers", "discovery server")


def _wait_line(proc: subprocess.Popen, pattern: str, timeout: float) -> float:
    """Seconds until ``proc`` prints a line matching ``pattern``."""
    started = time.monotonic()
    for line in proc.stdout:
        if re.search(pattern, line):
            return time.monotonic() - started
        if time.monotonic() - started > timeout:
            break
    raise RuntimeError(f"no line matching {pattern!r} within {timeout} s")


def one_run(mode: str, work: Path, domain: int) -> tuple[float, float]:
    procs: list[subprocess.Popen] = []
    with Lan(["game", "player"]) as lan:
        try:
            return _measure(mode, work, domain, lan, procs)
        finally:
            for proc in reversed(procs):
                proc.terminate()
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()


def _measure(mode: str, work: Path, domain: int, lan: Lan, procs: list[subprocess.Popen]) -> tuple[float, float]:
    """Seconds to the seat and the doctor's round trip (ms) for one mode on a fresh LAN."""
    game_host, player_host = "game", "player"
    if mode != "multicast":
        lan.block_multicast()
    base = {k: v for k, v in os.environ.items() if k not in cw_env.DISCOVERY_VARIABLES}
    base.update(ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=str(work / "log"), HOME=str(work / "home"))
    base.update(PYTHONUNBUFFERED="1")
    if mode == "multicast":
        game_env, player_env = (cw_env.ros_environment(base, multi_host=True),) * 2
    elif mode == "static peers":
        game_env = cw_env.ros_environment(base, peers=[lan.address(player_host)])
        player_env = cw_env.ros_environment(base, peers=[lan.address(game_host)])
    else:
        spec = launcher.discovery_server_spec(cw_env.DEFAULT_DISCOVERY_SERVER_PORT)
        server_env = {**base, **spec.extra_env}
        procs.append(
            subprocess.Popen(lan.run_in(game_host, list(spec.argv)), env=server_env, stdout=subprocess.DEVNULL)
        )
        game_env = cw_env.ros_environment(base, discovery_server=cw_env.LOCAL_SERVER_ADDRESS)
        player_env = cw_env.ros_environment(base, discovery_server=lan.address(game_host))
    journal = work / f"j-{time.monotonic_ns()}.sqlite"
    argv = [sys.executable, "-m", "catchwater_game.server.node", "--ros-args", "-p", f"journal_path:={journal}"]
    game = subprocess.Popen(
        lan.run_in(game_host, argv), env=game_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    procs.append(game)
    _wait_line(game, r"signing as game", 60)
    plan = '[["vertical_catcher", [1, 1, 3], 0]]'
    player = subprocess.Popen(
        lan.run_in(player_host, [sys.executable, str(PLAYER), f"p{domain}", str(work / "keys"), plan]),
        env=player_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    procs.append(player)
    seat_s = _wait_line(player, r'^\{"joined"', 90)
    doctor = subprocess.run(
        lan.run_in(player_host, [sys.executable, "-m", "catchwater_game.ops.cli", "doctor", "--wait", "30"]),
        env=player_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    found = re.search(r"Round trip to the game: ([0-9.]+) ms", doctor.stdout)
    if doctor.returncode != 0 or not found:
        raise RuntimeError(f"doctor did not see the game:\n{doctor.stdout}")
    return seat_s, float(found.group(1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="catchwater-bench-discovery-") as tmp:
        for index, mode in enumerate(MODES):
            seats, trips = [], []
            for run in range(args.runs):
                seat_s, trip_ms = one_run(mode, Path(tmp), 60 + index * args.runs + run)
                seats.append(seat_s)
                trips.append(trip_ms)
            print(
                f"{mode:<17} process start -> seat: median {statistics.median(seats):.2f} s "
                f"(min {min(seats):.2f}, max {max(seats):.2f}); doctor round-trip median "
                f"{statistics.median(trips):.1f} ms (runs: {args.runs})",
                flush=True,
            )


if __name__ == "__main__":
    main()
