"""Across hosts, per discovery mode: commit → World latency p50/p99, cloud loss, time to rejoin after each fault.

Four hosts as network namespaces on a bridge of their own (tests/netns_support.py; needs root) play the
multi-host test's reduced game (tests/lan_game.py) once per discovery mode, each game with both link
faults (p1 down 5 s, then p2 down 12 s, both past the 4 s DDS lease) and the cloud check (30 Hz clouds
of 10 000 points from the game host during the rain, counted on the viz host).

- commit → World: a bot's PLACE sent on its host until the World holding the part arrives back there
  (player host → game host → player host), over every accepted placement of both bots;
- cloud loss: clouds published by the source and not received on the viz host (by header stamp);
- rejoin: from the link coming back until the bot's client is matched with the game server again.

    .venv/bin/python bench/bench_multihost.py [--modes multicast static_peers discovery_server]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import lan_game  # noqa: E402
import netns_support  # noqa: E402
import ros_fixtures  # noqa: E402  (its import isolates this run: domain id, logs and keys in a temporary folder)


def one_game(mode: str) -> lan_game.Played:
    tmp = Path(tempfile.mkdtemp(prefix=f"catchwater-bench-{mode}-"))
    procs: list[ros_fixtures.Proc] = []

    def start(argv: list[str], name: str, env: dict[str, str]) -> ros_fixtures.Proc:
        proc = ros_fixtures.Proc(argv, tmp / f"{name}.log", env)
        procs.append(proc)
        return proc

    with netns_support.Lan(lan_game.HOSTS) as lan:
        try:
            return lan_game.play(lan, start, dict(os.environ), tmp, mode, faults=True, clouds=True)
        finally:
            for proc in reversed(procs):
                proc.stop()
            print(f"  logs, journal and recording in {tmp}", flush=True)


def report(played: lan_game.Played) -> None:
    latencies = [ms for r in played.reports.values() for ms in lan_game.commit_to_world_ms(r)]
    published, received = lan_game.cloud_loss(played)
    sim = played.clouds_seen.get(lan_game.topics.PARTICLES, [])
    sim_hz = (len(sim) - 1) / ((max(sim) - min(sim)) * 1e-9) if len(sim) > 1 else 0.0
    print(f"{played.mode}: game of {played.wall_s:.0f} s, {lan_game.env_report()}")
    if latencies:
        print(
            f"  commit -> World across hosts: p50 {lan_game.percentile(latencies, 50):.1f} ms, "
            f"p99 {lan_game.percentile(latencies, 99):.1f} ms, mean {statistics.fmean(latencies):.1f} ms "
            f"({len(latencies)} placements)"
        )
    if published:
        print(
            f"  clouds of {lan_game.CLOUD_POINTS} points at {played.cloud_rate_hz:.1f} Hz: {received}/{published} "
            f"received on the viz host, {1 - received / published:.2%} lost; the simulation's own clouds "
            f"there: {len(sim)} at {sim_hz:.1f} Hz"
        )
    for fault in played.faults:
        rejoin = lan_game.rejoin_s(played.reports[fault.host], fault)
        what = "never unmatched" if rejoin is None else f"matched again {rejoin:.2f} s after the link came back"
        print(f"  {fault.host} link down {fault.up_at - fault.down_at:.1f} s: {what}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", nargs="+", choices=lan_game.MODES, default=list(lan_game.MODES))
    args = parser.parse_args()
    if why := netns_support.available():
        print(f"cannot run: {why}", file=sys.stderr)
        return 2
    print(f"start: {lan_game.env_report()} (figures on a shared 2-core machine are pessimistic)", flush=True)
    for mode in args.modes:
        report(one_game(mode))
    return 0


if __name__ == "__main__":
    sys.exit(main())
