"""The launcher: prefixed logs, a dying child ends the launch loudly, and everything stops together."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import textwrap

from catchwater_game.launcher import EXIT_CHILD_DIED, Launcher, ProcessSpec
from catchwater_msgs_py.testing import wait_until

# A child that runs until SIGINT (then says so and exits 0), after writing its pid to a ready file.
STEADY = textwrap.dedent(
    """
    import os, signal, sys
    def stop(signum, frame):
        print("steady: interrupted", flush=True)
        sys.exit(0)
    signal.signal(signal.SIGINT, stop)
    with open(sys.argv[1] + ".tmp", "w") as f:
        f.write(str(os.getpid()))
    os.replace(sys.argv[1] + ".tmp", sys.argv[1])
    print("steady: up", flush=True)
    while True:
        signal.pause()
    """
)
# A child that waits for the steady one to be up, then dies with status 3.
CRASHER = textwrap.dedent(
    """
    import os, sys, time
    deadline = time.monotonic() + 30
    while not os.path.exists(sys.argv[1]) and time.monotonic() < deadline:
        time.sleep(0.02)
    print("crasher: giving up", flush=True)
    sys.exit(3)
    """
)
# A child that ignores SIGINT and only stops on SIGTERM.
STUBBORN = textwrap.dedent(
    """
    import signal, sys
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    def stop(signum, frame):
        print("stubborn: terminated", flush=True)
        sys.exit(0)
    signal.signal(signal.SIGTERM, stop)
    print("stubborn: up", flush=True)
    while True:
        signal.pause()
    """
)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_a_dying_child_ends_the_launch_non_zero_naming_it_and_stops_the_others(tmp_path, ros_env):
    ready = tmp_path / "steady.pid"
    out = io.StringIO()
    launcher = Launcher(env=ros_env, out=out)
    launcher.start(ProcessSpec("steady", [sys.executable, "-c", STEADY, str(ready)]))
    launcher.start(ProcessSpec("crasher", [sys.executable, "-c", CRASHER, str(ready)]))

    assert launcher.run() == EXIT_CHILD_DIED
    log = out.getvalue()
    assert "[crasher] crasher: giving up" in log
    assert "[catchwater] error: crasher exited with status 3; stopped the others" in log
    assert "[steady] steady: up" in log and "[steady] steady: interrupted" in log
    assert not _alive(int(ready.read_text()))


def test_a_child_that_ignores_sigint_is_terminated(ros_env):
    out = io.StringIO()
    launcher = Launcher(env=ros_env, out=out, interrupt_grace_s=0.5)
    launcher.start(ProcessSpec("stubborn", [sys.executable, "-c", STUBBORN]))
    assert wait_until(lambda: "[stubborn] stubborn: up" in out.getvalue(), what="the stubborn child to start")
    launcher.stop()
    log = out.getvalue()
    assert "stubborn ignored SIGINT" in log and "[stubborn] stubborn: terminated" in log
    assert not launcher.running("stubborn")


def test_a_child_allowed_to_finish_does_not_end_the_launch(tmp_path, ros_env):
    ready = tmp_path / "server.pid"
    launcher = Launcher(env=ros_env, out=io.StringIO())
    launcher.start(ProcessSpec("bot", [sys.executable, "-c", "print('bot: done')"], may_exit=True))
    launcher.start(ProcessSpec("server", [sys.executable, "-c", STEADY, str(ready)]))
    wait_until(lambda: not launcher.running("bot") and ready.exists(), what="the bot to finish")
    assert launcher.check() is None
    launcher.stop()
    assert launcher.check() == "server exited with status 0"


def test_sigterm_to_the_launcher_stops_every_child_and_exits_cleanly(tmp_path, ros_env):
    ready = tmp_path / "steady.pid"
    script = textwrap.dedent(
        f"""
        import sys
        from catchwater_game.launcher import Launcher, ProcessSpec
        launcher = Launcher()
        launcher.start(ProcessSpec("steady", [sys.executable, "-c", {STEADY!r}, {str(ready)!r}]))
        sys.exit(launcher.run())
        """
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script], env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    try:
        wait_until(ready.exists, what="the launched child to be up")
        proc.send_signal(signal.SIGTERM)
        output, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, output
    assert "[catchwater] SIGTERM: stopping" in output and "[steady] steady: interrupted" in output
    assert not _alive(int(ready.read_text()))


def _descendants(pid: int) -> dict[str, int]:
    """Processes below ``pid`` whose command line runs one of our console scripts: script name -> pid.

    From /proc; a venv Python may re-execute itself once at start, so this looks below children too.
    """
    parent_of, argv_of = {}, {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                parent_of[int(entry)] = int(f.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                argv_of[int(entry)] = [os.path.basename(a.decode()) for a in f.read().split(b"\0")[:2]]
        except (OSError, ValueError, IndexError):
            continue
    below, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, parent in parent_of.items() if parent in frontier} - below
        below |= frontier
    return {name: p for p in below for name in argv_of.get(p, []) if name.startswith("catchwater-")}


def test_catchwater_up_names_the_real_node_that_died_and_stops_the_others(probe, spawn, tmp_path):
    from catchwater_game.launcher import entry_point

    rrd = tmp_path / "up.rrd"
    up = spawn(entry_point("catchwater", "catchwater_game.cli", "up", "--save", str(rrd)), name="up")
    for node in ("game", "sim", "viz"):
        probe.wait_for_node(node, timeout=60)
    # The viz node joins the graph before it opens its outputs; a stop in between leaves no recording.
    wait_until(lambda: "logging to Rerun" in up.output(), 60, "the viz bridge to open its recording")
    children = _descendants(up.pid)
    assert {"catchwater-game", "catchwater-sim", "catchwater-viz"} <= set(children), children

    os.kill(children["catchwater-sim"], signal.SIGKILL)
    assert up.wait_exit(60) == EXIT_CHILD_DIED
    log = up.output()
    assert "[catchwater] error: sim was killed by SIGKILL; stopped the others" in log
    assert not _alive(children["catchwater-game"]) and not _alive(children["catchwater-viz"])
    assert "[viz]" in log and rrd.is_file()  # the bridge closed its recording on the way out


def test_view_hands_the_file_and_its_flags_to_the_viz_view_command(tmp_path, ros_env):
    from catchwater_game.launcher import entry_point

    missing = tmp_path / "missing.rrd"
    argv = entry_point("catchwater", "catchwater_game.cli", "view", str(missing), "--web")
    done = subprocess.run(argv, env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and f"no recording at '{missing}'" in done.stderr
    bad = subprocess.run(
        entry_point("catchwater", "catchwater_game.cli", "up", "--bogus"), env=ros_env, capture_output=True, text=True
    )
    assert bad.returncode == 2 and "unrecognized arguments: --bogus" in bad.stderr
