"""How long the game, sim and viz nodes take to exit when stopped at random moments of real games.

    .venv/bin/python bench/bench_stop_in_game.py [--count 100] [--seed 1] [--flood-every 3]

A small real game runs on a private ROS domain (loopback only): the game, sim and viz nodes and two bots,
each its own process (the node set ``catchwater up`` starts, but run here so that a stopped node can be
started again at once: each picks up its journal, state file or recording). Then, again and again: a
random node (of those still short of ``--count`` stops) is sent SIGINT or SIGTERM (random) a random 0-3 s
after it last came up, the time from the signal to its exit is taken, and it is started again. Games
follow one another, so the stops fall in the lobby (each game's first: the bots sit down after it), while
building, in the rain and after the game; every
``--flood-every``-th game a flooder sends 1 000 forged commands a second at the game node
(tests/peers/flooder.py). Prints each stop as it happens, then per node the exit codes, the slowest stop
and the median and p99, and the slowest stop in each phase. bench/bench_stop.py stops lone nodes.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

import rclpy
import yaml
from catchwater_msgs.msg import GameState
from rclpy.executors import SingleThreadedExecutor

from catchwater_msgs_py import env, qos, topics
from catchwater_msgs_py.codes import Phase

ROOT = Path(__file__).resolve().parent.parent
FLOODER = ROOT / "tests" / "peers" / "flooder.py"
#: What each node prints once it is up (as bench_stop.py).
READY = {"game": "journal ", "sim": "waiting for the world", "viz": "logging to Rerun"}
NODES = ("game", "sim", "viz")
#: A small, quick game: 4 × 4 × 3, 8 s of rain.
PARAMS = {
    "game": {"size": [4, 4, 3], "max_players": 2, "turn_timeout_s": 5.0, "rain_duration_s": 8.0,
             "score_wait_s": 30.0, "min_delivered_m3": 0.03, "start_delay_s": 0.0},
    "sim": {"particle_budget": 1500, "threads": 1},
}  # fmt: skip
#: A game over for this long is followed by a new one.
OVER_FOR_S = 6.0
UP_TIMEOUT_S = 60.0


class Table:
    """The processes of one game, started and restarted in ``work``."""

    def __init__(self, work: Path, game: int, environ: dict, params: Path):
        self.work, self.game, self.environ, self.params = work, game, environ, params
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}
        self.starts: dict[str, int] = defaultdict(int)

    def _argv(self, name: str) -> list[str]:
        files = {
            "game": f"journal_path:={self.work / f'journal{self.game}.sqlite'}",
            "sim": f"state_file:={self.work / f'sim{self.game}.json'}",
            "viz": f"save:={self.work / f'game{self.game}.rrd'}",
        }
        if name in files:
            module = {"game": "catchwater_game.server.node", "sim": "catchwater_sim.node", "viz": "viz.node"}[name]
            return [sys.executable, "-m", module, "--ros-args", "--params-file", str(self.params), "-p", files[name]]
        if name == "flood":
            return [sys.executable, str(FLOODER), "1", "1000", "600"]
        strategy = {"bot-a": "greedy", "bot-b": "random"}[name]
        state = self.work / f"bots{self.game}"
        return [str(Path(sys.executable).with_name("catchwater")), "bot", "--name", name, "--strategy", strategy,
                "--state-dir", str(state), "--rain-after", "4", "--think", "1.0"]  # fmt: skip

    def start(self, name: str) -> None:
        self.starts[name] += 1
        log = self.work / f"{name}-{self.game}-{self.starts[name]}.log"
        extra = {env.RESTARTED_VARIABLE: str(self.starts[name] - 1)} if self.starts[name] > 1 else {}
        with open(log, "wb") as out:
            self.procs[name] = subprocess.Popen(
                self._argv(name), stdout=out, stderr=subprocess.STDOUT, env={**self.environ, **extra}
            )
        self.logs[name] = log

    def wait_up(self, name: str) -> None:
        deadline = time.monotonic() + UP_TIMEOUT_S
        while READY[name] not in self.logs[name].read_text(errors="replace"):
            if time.monotonic() > deadline or self.procs[name].poll() is not None:
                raise SystemExit(f"{name} did not come up: {self.logs[name]}")
            time.sleep(0.02)

    def close(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs.values():
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


class Phases:
    """The game's phase, heard on GameState (and since when it is OVER)."""

    def __init__(self):
        self.node = rclpy.create_node("bench_stop_in_game")
        self.phase: Phase | None = None
        self.over_since: float | None = None
        self.node.create_subscription(GameState, topics.GAME_STATE, self._state, qos.reader(topics.GAME_STATE))
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        threading.Thread(target=self._spin, daemon=True).start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - the context shut down at the end of the bench
            pass

    def _state(self, msg) -> None:
        phase = Phase(msg.phase)
        if phase is Phase.OVER and self.phase is not Phase.OVER:
            self.over_since = time.monotonic()
        self.phase = phase

    def reset(self) -> None:
        self.phase, self.over_since = None, None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=100, help="stops per node")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--domain", type=int, default=171)
    parser.add_argument("--flood-every", type=int, default=3, help="every N-th game is played under a flood (0: none)")
    parser.add_argument("--keep", type=Path, help="keep the nodes' logs and files in this folder (made)")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    environ = env.ros_environment(dict(os.environ))
    environ["ROS_DOMAIN_ID"] = str(args.domain)
    os.environ.update(environ)
    results: dict[str, list[tuple[float, int, str, str]]] = defaultdict(list)
    with tempfile.TemporaryDirectory(prefix="bench-stop-game-") as tmp:
        work = Path(tmp) if args.keep is None else args.keep
        work.mkdir(parents=True, exist_ok=True)
        environ["ROS_LOG_DIR"] = str(work / "log")
        environ["CATCHWATER_KEYS"] = str(work / "keys")
        params = work / "params.yaml"
        params.write_text(yaml.safe_dump({n: {"ros__parameters": v} for n, v in PARAMS.items()}))
        rclpy.init()
        phases = Phases()
        game, table = 0, None
        try:
            while any(len(results[n]) < args.count for n in NODES):
                if table is None or (phases.over_since and time.monotonic() - phases.over_since > OVER_FOR_S):
                    if table is not None:
                        table.close()
                    game += 1
                    phases.reset()
                    table = Table(work, game, environ, params)
                    flooded = args.flood_every > 0 and game % args.flood_every == 0
                    for name in (*NODES, *(["flood"] if flooded else [])):
                        table.start(name)
                    for name in NODES:
                        table.wait_up(name)
                    seated = False  # the players sit down after the game's first stop: that one is in the lobby
                node = rng.choice([n for n in NODES if len(results[n]) < args.count])
                time.sleep(rng.uniform(0.0, 3.0))
                sig = rng.choice([signal.SIGINT, signal.SIGTERM])
                phase = phases.phase.name if phases.phase is not None else "LOBBY"
                where = phase + (" flood" if "flood" in table.procs else "")
                proc = table.procs[node]
                sent = time.monotonic()
                proc.send_signal(sig)
                try:
                    code = proc.wait(timeout=60)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    code = proc.wait()
                took = time.monotonic() - sent
                results[node].append((took, code, sig.name, where))
                print(f"game {game}: {node} {sig.name} in {where}: exit {code} after {took:.2f} s ({table.logs[node]})",
                      flush=True)  # fmt: skip
                table.start(node)
                table.wait_up(node)
                if not seated:
                    table.start("bot-a")
                    table.start("bot-b")
                    seated = True
        finally:
            if table is not None:
                table.close()
            phases.node.destroy_node()
            rclpy.shutdown()
    print(f"{game} games")
    for node in NODES:
        times = sorted(t for t, *_ in results[node])
        codes = sorted({code for _, code, _, _ in results[node]})
        p99 = times[min(len(times) - 1, round(0.99 * (len(times) - 1)))]
        by_phase: dict[str, list[float]] = defaultdict(list)
        for t, _, _, where in results[node]:
            by_phase[where].append(t)
        slowest = ", ".join(f"{w} {len(v)}× max {max(v):.2f} s" for w, v in sorted(by_phase.items()))
        print(f"{node}: {len(times)} stops, exit codes {codes}; median {statistics.median(times):.2f} s, "
              f"p99 {p99:.2f} s, max {times[-1]:.2f} s; by phase: {slowest}", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
