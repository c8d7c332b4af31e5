"""Over an emulated internet: seat time, commit → World at the other players, bytes each home receives
in the rain, the rejoin after a 10 s cut.

The internet-play test's game (tests/wan_game.py): the game's host on the public side runs
``catchwater up --wan``; four homes each behind its own NAT router, 60 ± 20 ms each way and 1 % loss on
each home line (tests/wan_net.py, tests/wan_link.py; needs root and nftables); two people-paced players,
the product's bot and a recording spectator; p1's line cut for 10 s while it builds.

- seat: from a player's process starting to its seat (the join answered through the gateway);
- commit → World: a person's PLACE sent at home until the World holding it reaches the *other* person's
  home (home → game host → other home), all placements and those away from the cut;
- bytes: what each home's interface received during the rain, per second (the players' screens need
  World, GameState, Flows, Scores, SimStats and the answers; the spectator also gets particle clouds at
  the gateway's 2 a second). ``--particles N`` sets the simulation's particle budget (the test's 1 500,
  the default game's 10 000) to see what a spectator's line carries at the default resolution.

    .venv/bin/python bench/bench_wan.py [--particles 10000]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import lan_game  # noqa: E402
import machine  # noqa: E402
import ros_fixtures  # noqa: E402  (its import isolates this run: domain id, logs and keys in a temporary folder)
import wan_game  # noqa: E402
import wan_net  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=wan_game.SIM["particle_budget"], help="the sim's budget")
    args = parser.parse_args()
    if why := machine.missing("nat"):
        print(f"cannot run: {why}", file=sys.stderr)
        return 2
    tmp = Path(tempfile.mkdtemp(prefix="catchwater-bench-wan-"))
    procs: list[ros_fixtures.Proc] = []

    def start(argv: list[str], name: str, env: dict[str, str]) -> ros_fixtures.Proc:
        procs.append(ros_fixtures.Proc(argv, tmp / f"{name}.log", env))
        return procs[-1]

    print(f"start: {lan_game.env_report()}; particle budget {args.particles}", flush=True)
    with wan_net.Internet(["game"], wan_game.HOMES, report_dir=tmp) as net:
        try:
            played = wan_game.play(
                net, start, dict(os.environ), tmp, sim={**wan_game.SIM, "particle_budget": args.particles}
            )
        finally:
            for proc in reversed(procs):
                proc.stop()
            print(f"  logs, journal and recordings in {tmp}", flush=True)
    seat = {n: round(r["joined_at"] - played.started[n], 2) for n, r in played.reports.items()}
    everything = wan_game.seen_by_others_ms(played.reports)
    steady = wan_game.seen_by_others_ms(played.reports, skip=(played.cut.down_at - 1.0, played.cut.up_at + 3.0))
    rejoin = lan_game.rejoin_s(played.reports["p1"], played.cut)
    print(f"process start -> seat: {seat} s")
    for label, values in (("all", everything), ("away from the cut", steady)):
        print(f"commit -> World at the other person ({label}): p50 {lan_game.percentile(values, 50):.0f} ms, "
              f"p99 {lan_game.percentile(values, 99):.0f} ms ({len(values)} placements)")  # fmt: skip
    for home, received in played.rain_bytes.items():
        print(f"received at {home} during the {played.rain_s:.0f} s rain: {received / played.rain_s / 1e3:.1f} kB/s")
    print(f"p1's line cut {played.cut.up_at - played.cut.down_at:.1f} s: command link "
          + ("never unmatched (the 20 s lease outlasts it)" if rejoin is None else f"back {rejoin:.2f} s after"))  # fmt: skip
    print(f"the port's TLS: {played.tls[0]}; end: {lan_game.env_report()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
