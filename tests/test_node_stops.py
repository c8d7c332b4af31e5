"""A node told to stop, stops: within seconds, whatever moment the signal comes, and never spins for ever.

The game, sim and viz nodes are stopped with SIGINT or SIGTERM at random moments of a real game under a
command flood, and started again (bench/bench_stop_in_game.py at smoke size, seeded, so a failure is
repeatable); each exit must take under :data:`STOP_S`. A node whose
shutdown hangs is ended by a second signal at once, and by the shutdown deadline without one.
The bench runs a hundred stops per node and prints the distribution; ``bench/bench_stop.py`` stops lone nodes.
"""

from __future__ import annotations

import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from launch_support import REDUCED, write_params
from ros_fixtures import python_module, wait_until

from catchwater_game.ops.launcher import entry_point, strays
from catchwater_msgs_py import node_main

pytestmark = pytest.mark.cpu_heavy

#: Seconds from the signal to the exit (issue: within 3 s every time).
STOP_S = 3.0
#: Stops of each node in the suite's run of bench_stop_in_game.py: one by default (a stop takes about 4 s,
#: so the issue's hundred of each node would take 20 minutes, the whole suite's budget); the full test is
#: ``CATCHWATER_STOPS_PER_NODE=100 make test ARGS="tests/test_node_stops.py -k random_moments -s"``.
STOPS_PER_NODE = int(os.environ.get("CATCHWATER_STOPS_PER_NODE", "1"))
IN_GAME_BENCH = Path(__file__).resolve().parents[1] / "bench" / "bench_stop_in_game.py"
SLOW = str(Path(__file__).parent / "peers" / "slow_to_stop.py")


def _node_argv(node: str, tmp_path: Path, k: int) -> list[str]:
    if node == "game":
        return python_module(
            "catchwater_game.server.node", "--ros-args", "-p", f"journal_path:={tmp_path / f'j{k}.sqlite'}"
        )
    if node == "sim":
        return python_module("catchwater_sim.node")
    return python_module("viz.node", "--ros-args", "-p", f"save:={tmp_path / f'v{k}.rrd'}")


@pytest.mark.timeout(300 * STOPS_PER_NODE + 60)
def test_nodes_stopped_at_random_moments_of_a_real_game_exit_within_seconds(ros_env):
    """bench/bench_stop_in_game.py: STOPS_PER_NODE stops of each node in a real game under a command flood (one
    in the suite; the issue's hundred with CATCHWATER_STOPS_PER_NODE=100), each within STOP_S."""
    args = ["--count", str(STOPS_PER_NODE), "--flood-every", "1", "--domain", ros_env["ROS_DOMAIN_ID"]]
    done = subprocess.run([sys.executable, str(IN_GAME_BENCH), *args], env=ros_env, capture_output=True, text=True,
                          timeout=300 * STOPS_PER_NODE)  # fmt: skip
    out = done.stdout + done.stderr
    assert done.returncode == 0, out[-4000:]
    print(out[-2000:])
    for node in ("game", "sim", "viz"):
        found = re.search(rf"^{node}: (\d+) stops, exit codes \[([^\]]*)\]; .* max ([0-9.]+) s;", out, re.M)
        assert found, out[-4000:]
        stops, codes, slowest = int(found.group(1)), found.group(2), float(found.group(3))
        assert stops == STOPS_PER_NODE and codes == "0", found.group(0)
        assert slowest < STOP_S, found.group(0)


def test_a_second_signal_ends_a_hanging_shutdown_at_once(spawn):
    proc = spawn([sys.executable, SLOW, "60", str(node_main.SHUTDOWN_DEADLINE_S)], name="slow")
    wait_until(lambda: "up" in proc.output(), 60, "the slow node to start")
    proc.kill(signal.SIGTERM)
    wait_until(lambda: "stopping slowly" in proc.output(), 30, "its shutdown to begin")  # 10 s was short under load
    sent = time.monotonic()
    proc.kill(signal.SIGTERM)
    assert proc.wait_exit(10) == -signal.SIGTERM  # the kernel's default action: no Python needed
    assert time.monotonic() - sent < 2.0


def test_a_shutdown_past_its_deadline_ends_the_process(spawn):
    deadline = 3.0  # the mechanism is the packaged one; only the number is shorter
    proc = spawn([sys.executable, SLOW, "120", str(deadline)], name="slow")
    wait_until(lambda: "up" in proc.output(), 60, "the slow node to start")
    sent = time.monotonic()
    proc.kill(signal.SIGINT)
    assert proc.wait_exit(deadline + 15) == node_main.EXIT_STUCK_SHUTDOWN
    assert deadline <= time.monotonic() - sent < deadline + 10
    assert f"shutdown still running after {deadline:g} s" in proc.output()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGKILL], ids=lambda s: s.name)
def test_catchwater_up_ended_at_a_random_moment_leaves_no_process_behind(sig, spawn, tmp_path, ros_env):

    params = write_params(tmp_path / "game.yaml", REDUCED)
    argv = ["up", "--params", str(params), "--runs-dir", str(tmp_path / "runs"), "--save", str(tmp_path / "g.rrd")]
    argv += ["--bot", "ann:greedy", "--bot", "ben:random", "--bot-rain-after", "3"]
    up = spawn(entry_point("catchwater", "catchwater_game.ops.cli", *argv), name="up")
    wait_until(lambda: "ann: joined as player" in up.output(), 90, "the bots to sit down")
    time.sleep(random.Random(sig.name).uniform(0.0, 8.0))  # the random moment: building, rain or the end
    domain = ros_env["ROS_DOMAIN_ID"]
    started = {pid for pid, _ in strays(domain, mine=0)}
    assert len(started) >= 5, started  # launcher, game, sim, viz, two bots (some may have ended already)
    os.kill(up.pid, sig)
    up.wait_exit(60)
    left = lambda: [p for p in strays(domain, mine=0) if p[0] in started]  # noqa: E731
    # Each one stops on its own (SIGKILL: the kernel's parent-death SIGTERM), within the shutdown deadline that
    # ends a stuck one; a busy machine can take most of it to finalise the recording.
    try:
        wait_until(lambda: not left(), node_main.SHUTDOWN_DEADLINE_S + 10, f"every process to be gone after {sig.name}")
    except AssertionError as exc:
        raise AssertionError(f"{exc}; still there: {left()}\n{up.output()[-3000:]}") from None
