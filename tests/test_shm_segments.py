"""A killed node's Fast DDS shared memory: left behind by the kill, removed by the launcher.

Each participant of the project's profile maps a 32 MiB segment in /dev/shm; a SIGKILL leaves it there,
holding its memory (catchwater_msgs_py.shm_segments). A segment is told apart from other runs' by the
process that holds its lock file, read from /proc/locks, so a run beside this one changes nothing here.
"""

from __future__ import annotations

import io
import os
import re
import signal
import sys
import textwrap
import threading
from pathlib import Path

from ros_fixtures import wait_until

from catchwater_game.ops.launcher import Launcher, ProcessSpec
from catchwater_msgs_py import shm_segments

PEERS = Path(__file__).parent / "peers"
#: Where Fast DDS keeps its shared memory on Linux, and the name of a segment there (not a port's).
SHM_DIR = Path("/dev/shm")
SEGMENT = re.compile(r"^fastrtps_[0-9a-z]{16}$")

# A bare rclpy node that writes its pid to a ready file once its participant (and segment) exists.
NODE = textwrap.dedent(
    """
    import os, sys
    import rclpy
    rclpy.init()
    node = rclpy.create_node("shm_holder")
    with open(sys.argv[1] + ".tmp", "w") as f:
        f.write(str(os.getpid()))
    os.replace(sys.argv[1] + ".tmp", sys.argv[1])
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    """
)


def held_segments(pid: int) -> set[str]:
    """The Fast DDS segments whose lock file ``pid`` holds (its own: a participant locks its segment's name)."""
    locked = set()
    for line in Path("/proc/locks").read_text().splitlines():
        fields = line.split()
        if "FLOCK" in fields and str(pid) in fields:
            locked.add(int(fields[fields.index(str(pid)) + 1].rsplit(":", 1)[1]))
    held = set()
    for name in (p.name for p in SHM_DIR.iterdir() if SEGMENT.match(p.name)):
        try:
            if os.stat(SHM_DIR / f"{name}_el").st_ino in locked:
                held.add(name)
        except FileNotFoundError:
            continue
    return held


def _exists(names: set[str]) -> set[str]:
    return {n for n in names if (SHM_DIR / n).exists()}


def _start_node(spawn, tmp_path: Path, label: str):
    """A started node (its Proc) and the segments it holds."""
    ready = tmp_path / f"{label}.pid"
    proc = spawn([sys.executable, "-c", NODE, str(ready)], name=label)
    wait_until(ready.exists, what=f"node {label} up")
    return proc, wait_until(lambda: held_segments(proc.pid), what=f"the segment of node {label}")


def test_a_killed_node_leaves_its_segment_and_the_clean_up_removes_only_the_dead_ones(spawn, tmp_path):
    node, killed = _start_node(spawn, tmp_path, "killed")
    _, alive = _start_node(spawn, tmp_path, "alive")
    assert killed and alive and not killed & alive
    sizes = [(SHM_DIR / name).stat().st_size for name in killed]
    assert max(sizes) >= 32 * 2**20, sizes  # the profile's 32 MiB segment

    node.kill(signal.SIGKILL)
    assert node.wait_exit() == -signal.SIGKILL
    assert _exists(killed) == killed  # the kill left it: nothing else removes it

    found = shm_segments.clean_zombies()
    assert isinstance(found, shm_segments.Cleaned), found
    assert found.zombie_segments >= len(killed) and found.segments_in_use >= 1
    assert _exists(killed) == set()
    assert _exists(alive) == alive  # a living participant's segment is kept


def test_the_launcher_removes_a_restarted_nodes_segment_and_its_killed_spares_at_the_stop(tmp_path, ros_env):
    ready = tmp_path / "node.pid"
    out = io.StringIO()
    launcher = Launcher(env=ros_env, out=out)
    spec = ProcessSpec("slow", [sys.executable, str(PEERS / "slow_to_stop.py"), "0", "10"], restart=True, spare=True)
    launcher.start(ProcessSpec("holder", [sys.executable, "-c", NODE, str(ready)], restart=True))
    launcher.start(spec)
    first = int(wait_until(lambda: ready.exists() and ready.read_text(), what="the node up"))
    first_segments = wait_until(lambda: held_segments(first), what="the first node's segment")
    ready.unlink()
    os.kill(first, signal.SIGKILL)

    spare_segments: set[str] = set()

    def restarted_cleaned_and_spare_up() -> bool:
        if not ready.exists() or _exists(first_segments) or "slow" not in launcher._spares:
            return False
        spare_segments.update(held_segments(launcher._spares["slow"].popen.pid))
        return bool(spare_segments)

    stop_anyway = threading.Timer(60.0, launcher.stopping.set)  # a deadline: run() returns, the asserts fail
    stop_anyway.start()
    try:
        # run() restarts the node and cleans after it; it returns (stopping everyone) once the old
        # segment is gone and the warm spare of "slow" (its placeholder node) holds a segment.
        assert launcher.run(until=restarted_cleaned_and_spare_up) == 0
    finally:
        stop_anyway.cancel()
    assert "holder was killed by SIGKILL; restarting it" in out.getvalue()
    assert _exists(first_segments) == set()
    assert spare_segments, "the warm spare never held a segment"
    # The stop killed the spare with SIGKILL and then cleaned up.
    assert _exists(spare_segments) == set()
