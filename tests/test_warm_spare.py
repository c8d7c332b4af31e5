"""A warm spare (catchwater_msgs_py.node_main, started by the launcher beside a node it may restart) waits
with its imports done and its participant on the domain, makes no node until woken, and goes when its
input ends.

Real game nodes in their own processes: one woken (it opens its journal and takes the variables it was
given), one whose input is closed (it exits 0 and never opens its journal).
"""

from __future__ import annotations

import json
import os
import subprocess

from ros_fixtures import python_module, wait_until

from catchwater_msgs_py import env as cw_env
from catchwater_msgs_py.node_main import SPARE_NAME


def _spare(tmp_path, ros_env, k: int) -> tuple[subprocess.Popen, object]:
    journal = tmp_path / f"j{k}.sqlite"
    argv = python_module("catchwater_game.server.node", "--ros-args", "-p", f"journal_path:={journal}")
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
    proc.stdin.close()  # as when the launcher goes, whatever way
    assert proc.wait(30) == 0, (tmp_path / "spare1.log").read_text()
    assert not journal.exists()
    assert "Traceback" not in (tmp_path / "spare1.log").read_text()
    assert not os.path.exists(f"/proc/{proc.pid}")
