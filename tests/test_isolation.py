"""Two runs with different ROS_DOMAIN_IDs do not see each other's messages."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from ros_fixtures import wait_until
from std_msgs.msg import String

PEER = str(Path(__file__).parent / "peers" / "interface_peer.py")


def test_other_domain_is_invisible(probe, spawn, ros_env):
    own = int(os.environ["ROS_DOMAIN_ID"])
    other = (own + 50) % 100 + 1
    topic = "/itest/chatter"
    heard = probe.subscribe(String, topic, 10)
    # A talker in another domain, started first, then one in ours: we must hear only ours.
    spawn([sys.executable, PEER, "talk", topic], name="foreign", env={**ros_env, "ROS_DOMAIN_ID": str(other)})
    spawn([sys.executable, PEER, "talk", topic], name="own")
    heard.wait_for(lambda m: m.data == f"domain {own}", what="our own domain's talker")
    # Keep listening until well after the foreign talker has had time to be discovered.
    wait_until(lambda: len(heard.messages) >= 40, what="40 messages from our own talker")
    assert {m.data for m in heard.messages} == {f"domain {own}"}


def test_a_concurrent_test_run_takes_another_domain_id():
    """Two test runs on one machine at once never share a domain: another run that starts its search at
    our id finds it locked and takes the next free one."""

    if "CATCHWATER_TEST_DOMAIN_ID" in os.environ:
        pytest.skip("this run's domain id was given, not picked (and locked)")
    own = int(os.environ["ROS_DOMAIN_ID"])
    here = str(Path(__file__).parent)
    code = f"import ros_fixtures; print(ros_fixtures._pick_domain_id(first={own}))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60, cwd=here)
    other = int(out.stdout.strip().splitlines()[-1])
    assert other != own, f"a concurrent run took our domain {own}"
    assert 1 <= other <= 100


def test_a_test_run_that_is_killed_takes_its_child_processes_with_it(tmp_path):
    """A run killed from outside (a CI time-out, kill -9) must not leave nodes running into a domain that a
    later run may take: the children a test spawns get a parent-death signal."""

    here = str(Path(__file__).parent)
    code = (
        "import os, signal; import ros_fixtures; "
        f"p = ros_fixtures.Proc(['sleep', '120'], __import__('pathlib').Path({str(tmp_path / 'log')!r}), dict(os.environ)); "
        "print(p.popen.pid, flush=True); os.kill(os.getpid(), signal.SIGKILL)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=here)
    assert out.returncode == -signal.SIGKILL, out.stderr
    child = int(out.stdout.split()[0])

    def gone() -> bool:
        try:
            with open(f"/proc/{child}/stat") as f:
                return f.read().split(")")[-1].split()[0] == "Z"  # a zombie waiting for init to reap it
        except FileNotFoundError:
            return True

    wait_until(gone, 10, "the killed run's child to stop")
