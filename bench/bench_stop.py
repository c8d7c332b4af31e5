"""How long the game, sim and viz nodes take to exit after SIGINT or SIGTERM, stopped at random moments.

    .venv/bin/python bench/bench_stop.py [--count 100] [--nodes game sim viz] [--seed 1]

Each node is started alone on a private ROS domain (loopback only), left to run for a random 0-3 s after
it said it is up, then sent SIGINT or SIGTERM (random); the time from the signal to its exit is taken.
Prints per node the exit codes seen, and the min / median / p99 / max stop time. tests/test_node_stops.py
runs a few of the same stops as a test.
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
import time
from pathlib import Path

from catchwater_msgs_py import env

#: What each node prints once it is up.
READY = {"game": "journal ", "sim": "waiting for the world", "viz": "logging to Rerun"}


def argv(node: str, work: Path, k: int) -> list[str]:
    module = {"game": "catchwater_game.server.node", "sim": "catchwater_sim.node", "viz": "viz.node"}[node]
    params = {"game": f"journal_path:={work / f'j{k}.sqlite'}", "viz": f"save:={work / f'v{k}.rrd'}"}.get(node)
    return [sys.executable, "-m", module, *(["--ros-args", "-p", params] if params else [])]


def stop_once(node: str, work: Path, k: int, rng: random.Random, environ: dict) -> tuple[float, int, str]:
    log = work / f"{node}{k}.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen(argv(node, work, k), stdout=out, stderr=subprocess.STDOUT, env=environ)
        deadline = time.monotonic() + 60
        while READY[node] not in log.read_text(errors="replace"):
            if time.monotonic() > deadline or proc.poll() is not None:
                proc.kill()
                raise SystemExit(f"{node} did not come up: {log}")
            time.sleep(0.02)
        time.sleep(rng.uniform(0.0, 3.0))
        sig = rng.choice([signal.SIGINT, signal.SIGTERM])
        sent = time.monotonic()
        proc.send_signal(sig)
        try:
            code = proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            code = proc.wait()
        return time.monotonic() - sent, code, sig.name


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=100)
    parser.add_argument("--nodes", nargs="+", default=["game", "sim", "viz"], choices=sorted(READY))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--domain", type=int, default=170)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    environ = env.ros_environment(dict(os.environ))
    environ["ROS_DOMAIN_ID"] = str(args.domain)
    with tempfile.TemporaryDirectory(prefix="bench-stop-") as tmp:
        environ["ROS_LOG_DIR"] = tmp
        environ["CATCHWATER_KEYS"] = str(Path(tmp) / "keys")
        for node in args.nodes:
            results = [stop_once(node, Path(tmp), k, rng, environ) for k in range(args.count)]
            times = sorted(t for t, _, _ in results)
            codes = sorted({code for _, code, _ in results})
            p99 = times[min(len(times) - 1, round(0.99 * (len(times) - 1)))]
            print(
                f"{node}: {len(times)} stops, exit codes {codes}; stop time min {times[0]:.2f} s, "
                f"median {statistics.median(times):.2f} s, p99 {p99:.2f} s, max {times[-1]:.2f} s",
                flush=True,
            )


if __name__ == "__main__":
    main()
