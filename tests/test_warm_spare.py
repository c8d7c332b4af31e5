"""A warm spare (catchwater_msgs_py.node_main, started by the launcher beside a node it may restart) waits
with its imports done and its participant on the domain, makes no node until woken, and goes when its
input ends.

Real game nodes in their own processes: one woken (it opens its journal and takes the variables it was
given), one whose input is closed (it exits 0 and never opens its journal). A real sim spare: it hears the
game's signed World while it waits, and its node starts its water on it even when nobody publishes the
World any more (a forged World after it changes nothing).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import sim_worlds
from catchwater_msgs.msg import World
from rclpy.duration import Duration
from ros_fixtures import Probe, python_module, signed, wait_until

from catchwater_msgs_py import env as cw_env
from catchwater_msgs_py import node_main, topics
from catchwater_msgs_py.node_main import SPARE_NAME


def _spare(tmp_path, ros_env, k: int, sim: bool = False) -> tuple[subprocess.Popen, object]:
    """A warm spare of the game node (on its own journal), or of the sim node."""
    journal = tmp_path / f"j{k}.sqlite"
    game_args = ("catchwater_game.server.node", "--ros-args", "-p", f"journal_path:={journal}")
    argv = python_module("catchwater_sim.node") if sim else python_module(*game_args)
    with open(tmp_path / f"spare{k}.log", "wb") as log:
        proc = subprocess.Popen(
            argv,
            stdin=subprocess.PIPE,
            stdout=log,
            stderr=subprocess.STDOUT,
            env={**ros_env, cw_env.STANDBY_VARIABLE: "1"},
        )
    return proc, journal


def _name(pid: int) -> str:
    with open(f"/proc/{pid}/comm") as f:
        return f.read().strip()


def test_a_woken_spare_makes_its_node_with_the_variables_it_was_given(tmp_path, ros_env):
    proc, journal = _spare(tmp_path, ros_env, 0)
    try:
        wait_until(lambda: _name(proc.pid) == SPARE_NAME.decode(), 60, "the spare to say it is one")
        assert not journal.exists()  # waiting: no node yet
        proc.stdin.write(json.dumps({cw_env.RESTARTED_VARIABLE: "1"}).encode() + b"\n")
        proc.stdin.close()
        log = tmp_path / "spare0.log"
        wait_until(lambda: "journal " in log.read_text(), 60, "the woken spare's game node to open its journal")
        wait_until(lambda: _name(proc.pid) != SPARE_NAME.decode(), 10, "its own name back")
        with open(f"/proc/{proc.pid}/environ", "rb") as f:
            assert f"{cw_env.STANDBY_VARIABLE}=1".encode() in f.read().split(b"\0")  # what it was started with
    finally:
        proc.terminate()
        assert proc.wait(30) == 0, (tmp_path / "spare0.log").read_text()


def test_a_spare_whose_input_ends_exits_without_a_node(tmp_path, ros_env):
    proc, journal = _spare(tmp_path, ros_env, 1)
    wait_until(lambda: _name(proc.pid) == SPARE_NAME.decode(), 60, "the spare to say it is one")
    assert proc.poll() is None and not journal.exists()
    # On the domain while it waits: its DDS participant comes with a node of its own (not with rclpy.init).
    probe = Probe("spare_watcher")
    try:
        probe.wait_for_node(f"cw_spare_{proc.pid}", 30)
    finally:
        probe.close()
    proc.stdin.close()  # as when the launcher goes, whatever way
    assert proc.wait(30) == 0, (tmp_path / "spare1.log").read_text()
    assert not journal.exists()
    assert "Traceback" not in (tmp_path / "spare1.log").read_text()
    assert not os.path.exists(f"/proc/{proc.pid}")


def test_a_spare_whose_launcher_is_killed_exits_at_once_whenever_it_happens(tmp_path, ros_env):
    """A SIGKILLed launcher ends its spares' input and the kernel sends them SIGTERM (parent death) at the same
    moment, which can come while a spare is still making its own node: each exits 0, promptly, no traceback.
    Before, a spare signalled while making its node died of a traceback (exit 1), and one whose teardown met
    the signal spun in Fast DDS for good (a fresh clone's run of test_node_stops)."""
    for k, delay in enumerate((0.0, 0.05, 0.2, 0.5, 1.0)):
        proc, journal = _spare(tmp_path, ros_env, 10 + k)
        wait_until(lambda p=proc: _name(p.pid) == SPARE_NAME.decode(), 60, "the spare to say it is one")
        time.sleep(delay)  # the moment, from making its node to waiting with it
        proc.stdin.close()
        proc.send_signal(signal.SIGTERM)
        sent = time.monotonic()
        log = (tmp_path / f"spare{10 + k}.log").read_text
        try:
            code = proc.wait(node_main.SPARE_EXIT_DEADLINE_S + 10)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise AssertionError(f"the spare is still there {time.monotonic() - sent:.0f} s on:\n{log()}") from None
        assert code == 0 and "Traceback" not in log(), (delay, code, log())
        assert not journal.exists()


def test_a_sim_spare_hands_its_node_the_world_it_heard_while_waiting(tmp_path, ros_env, probe):
    proc, _ = _spare(tmp_path, ros_env, 2, sim=True)
    log = tmp_path / "spare2.log"
    try:
        wait_until(lambda: _name(proc.pid) == SPARE_NAME.decode(), 90, "the sim spare to say it is one")
        probe.wait_for_node("sim_standby", 30)
        spec = sim_worlds.catcher_over_pipe()
        world_pub = probe.publisher(World, topics.WORLD)
        wait_until(lambda: world_pub.get_subscription_count() >= 1, 30, "the standby's World reader")
        world_pub.publish(signed(sim_worlds.world_msg(spec), topics.WORLD))
        forged = sim_worlds.world_msg(sim_worlds.catcher_over_pipe(), revision=spec.revision + 1)
        forged.signature = [0] * 64
        world_pub.publish(forged)
        # Both acknowledged by the standby; then no latched World is left for the woken node's own reader.
        assert world_pub.wait_for_all_acked(Duration(seconds=10))
        probe.node.destroy_publisher(world_pub)
        proc.stdin.write(b"{}\n")
        proc.stdin.close()
        wait_until(lambda: f"world revision {spec.revision}: " in log.read_text(), 60, f"the water started (log {log})")
        assert f"world revision {spec.revision + 1}" not in log.read_text()
    finally:
        proc.terminate()
        assert proc.wait(30) == 0, log.read_text()
