"""The launcher: prefixed logs, a dying child ends the launch loudly, and everything stops together."""

from __future__ import annotations

import io
import os
import re
import signal
import socket
import sqlite3
import subprocess
import sys
import textwrap
import time
from contextlib import closing
from pathlib import Path

import pytest
import rerun as rr
from catchwater_msgs.msg import SimStats
from launch_support import below, free_ports, pid_alive, processes, reduced, scripts_below, write_params
from ros_fixtures import wait_until

from catchwater_game.ops.launcher import (
    EXIT_CHILD_DIED,
    INTERRUPT_GRACE_S,
    RESTART_WINDOW_S,
    RESTARTS_ALLOWED,
    TERMINATE_GRACE_S,
    Launcher,
    ProcessSpec,
    entry_point,
    strays,
)
from catchwater_game.ops.session import LINGER_NOTE
from catchwater_game.server.journal import Journal
from catchwater_msgs_py.node_main import SPARE_NAME

pytestmark = pytest.mark.cpu_heavy

# A child that runs until SIGINT (then says so and exits 0), after writing its pid to a ready file.
STEADY = textwrap.dedent(
    """
    import os, signal, sys
    def stop(signum, frame):
        print("steady: interrupted", flush=True)
        sys.exit(0)
    signal.signal(signal.SIGINT, stop)
    print("steady: up", flush=True)  # before the ready file: a stop signal must not cut this line in two
    with open(sys.argv[1] + ".tmp", "w") as f:
        f.write(str(os.getpid()))
    os.replace(sys.argv[1] + ".tmp", sys.argv[1])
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
    assert not pid_alive(int(ready.read_text()))


def test_a_restartable_child_that_dies_comes_back_and_one_that_always_dies_is_given_up(tmp_path, ros_env):

    ready = tmp_path / "steady.pid"
    out = io.StringIO()
    launcher = Launcher(env=ros_env, out=out)
    launcher.start(ProcessSpec("steady", [sys.executable, "-c", STEADY, str(ready)], restart=True))
    wait_until(ready.exists, what="the steady child to start")
    first = int(ready.read_text())
    ready.unlink()
    os.kill(first, signal.SIGKILL)
    wait_until(lambda: launcher.check() is None and ready.exists(), what="the steady child to come back")
    assert int(ready.read_text()) != first and launcher.restarts == {"steady": 1}
    assert "[catchwater] steady was killed by SIGKILL; restarting it (1 of 3 in 30 s)" in out.getvalue()

    boom = [sys.executable, "-c", "import sys; print('boom: no config'); sys.exit(3)"]
    launcher.start(ProcessSpec("boom", boom, restart=True))
    assert launcher.run() == EXIT_CHILD_DIED
    log = out.getvalue()
    assert log.count("[boom] boom: no config") == RESTARTS_ALLOWED + 1  # its last error is on the console
    given_up = f"boom exited with status 3, {RESTARTS_ALLOWED} times within {RESTART_WINDOW_S:g} s; given up"
    assert f"[catchwater] error: {given_up}; stopped the others" in log
    assert not pid_alive(int(ready.read_text()))


def test_an_optional_child_that_dies_is_left_out_and_the_launch_goes_on(tmp_path, ros_env):
    ready = tmp_path / "steady.pid"
    out = io.StringIO()
    launcher = Launcher(env=ros_env, out=out)
    launcher.start(ProcessSpec("steady", [sys.executable, "-c", STEADY, str(ready)]))
    launcher.start(ProcessSpec("viewer", [sys.executable, "-c", "raise SystemExit(1)"], optional=True))
    wait_until(lambda: not launcher.running("viewer"), what="the viewer to exit")
    assert launcher.check() is None and launcher.check() is None  # reported once, then left out
    assert out.getvalue().count("viewer exited with status 1; the others go on without it") == 1
    launcher.stop()


def test_a_child_that_ignores_sigint_is_terminated(ros_env):
    out = io.StringIO()
    launcher = Launcher(env=ros_env, out=out, interrupt_grace_s=0.5)
    launcher.start(ProcessSpec("stubborn", [sys.executable, "-c", STUBBORN]))
    assert wait_until(lambda: "[stubborn] stubborn: up" in out.getvalue(), what="the stubborn child to start")
    launcher.stop()
    log = out.getvalue()
    assert "stubborn ignored SIGINT" in log and "[stubborn] stubborn: terminated" in log
    assert not launcher.running("stubborn")


# A producer that takes a while to stop and says when it is done (its last words, as a node's last message).
SLOW_TO_STOP = textwrap.dedent(
    """
    import signal, sys, time
    def stop(signum, frame):
        time.sleep(0.5)
        print(f"producer: last words at {time.monotonic():.6f}", flush=True)
        sys.exit(0)
    signal.signal(signal.SIGINT, stop)
    print("producer: up", flush=True)
    while True:
        signal.pause()
    """
)
# A listener that says when it was told to stop.
LISTENER = textwrap.dedent(
    """
    import signal, sys, time
    def stop(signum, frame):
        print(f"listener: told to stop at {time.monotonic():.6f}", flush=True)
        sys.exit(0)
    signal.signal(signal.SIGINT, stop)
    print("listener: up", flush=True)
    while True:
        signal.pause()
    """
)


def test_the_listeners_are_stopped_only_once_the_others_have_exited(ros_env):
    out = io.StringIO()
    launcher = Launcher(env=ros_env, out=out)
    launcher.start(ProcessSpec("listener", [sys.executable, "-c", LISTENER], stop_stage=1))
    launcher.start(ProcessSpec("producer", [sys.executable, "-c", SLOW_TO_STOP]))
    up = ("[producer] producer: up", "[listener] listener: up")
    wait_until(lambda: all(line in out.getvalue() for line in up), what="both up")
    launcher.stop()
    log = out.getvalue()
    last = float(re.search(r"last words at ([0-9.]+)", log).group(1))
    told = float(re.search(r"told to stop at ([0-9.]+)", log).group(1))
    assert told > last, log  # the listener heard the producer to its end


def test_a_child_allowed_to_finish_does_not_end_the_launch(tmp_path, ros_env):
    ready = tmp_path / "server.pid"
    launcher = Launcher(env=ros_env, out=io.StringIO())
    launcher.start(ProcessSpec("bot", [sys.executable, "-c", "print('bot: done')"], may_exit=True))
    launcher.start(ProcessSpec("server", [sys.executable, "-c", STEADY, str(ready)]))
    wait_until(lambda: not launcher.running("bot") and ready.exists(), what="the bot to finish")
    assert launcher.check() is None
    launcher.stop()
    assert launcher.check() == "server exited with status 0"


def _launching_steady(ready: Path) -> str:
    """A Python program that launches one steady child (which writes its pid to ``ready``) and runs the launch."""
    return textwrap.dedent(
        f"""
        import sys
        from catchwater_game.ops.launcher import Launcher, ProcessSpec
        launcher = Launcher()
        launcher.start(ProcessSpec("steady", [sys.executable, "-c", {STEADY!r}, {str(ready)!r}]))
        sys.exit(launcher.run())
        """
    )


def test_sigterm_to_the_launcher_stops_every_child_and_exits_cleanly(tmp_path, ros_env):
    ready = tmp_path / "steady.pid"
    script = _launching_steady(ready)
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
    assert not pid_alive(int(ready.read_text()))


def test_a_launcher_killed_outright_takes_its_children_with_it(tmp_path, ros_env):
    """SIGKILL leaves the launcher no chance to stop anyone: the parent-death signal does it."""
    ready = tmp_path / "steady.pid"
    script = _launching_steady(ready)
    proc = subprocess.Popen([sys.executable, "-c", script], env=ros_env, stdout=subprocess.DEVNULL)
    try:
        wait_until(ready.exists, what="the launched child to be up")
        child = int(ready.read_text())
        proc.kill()
        proc.wait(timeout=30)
        wait_until(lambda: not pid_alive(child) or _zombie(child), 5, "the child to stop with its launcher")
    finally:
        if proc.poll() is None:
            proc.kill()
        if ready.exists() and pid_alive(int(ready.read_text())):
            os.kill(int(ready.read_text()), signal.SIGKILL)


def _zombie(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


def test_catchwater_up_restarts_a_node_that_was_killed_and_goes_on_without_a_viewer_that_keeps_dying(
    probe, spawn, tmp_path
):

    rrd = tmp_path / "up.rrd"
    argv = ["up", "--save", str(rrd), "--runs-dir", str(tmp_path / "runs")]
    up = spawn(entry_point("catchwater", "catchwater_game.ops.cli", *argv), name="up")
    stats = probe.subscribe(SimStats, "/catchwater/sim_stats")
    for node in ("game", "sim", "viz"):
        probe.wait_for_node(node, timeout=60)
    wait_until(lambda: "logging to Rerun" in up.output(), 60, "the viz bridge to open its recording")
    children = scripts_below(up.pid)
    assert {"catchwater-game", "catchwater-sim", "catchwater-viz"} <= set(children), children

    stats.wait_for(lambda m: True, 60, "the sim's first SimStats")
    os.kill(children["catchwater-sim"], signal.SIGKILL)
    wait_until(lambda: "sim was killed by SIGKILL; restarting it" in up.output(), 10, "the launcher to restart it")
    stats.clear()
    stats.wait_for(lambda m: True, 60, "SimStats from the restarted sim")
    assert up.alive() and pid_alive(children["catchwater-game"]) and pid_alive(children["catchwater-viz"])
    # The viewer bridge killed again and again: given up after the stated tries, the game goes on. Killed
    # until given up, not a fixed four times: on a loaded machine four kills can span more than the window.
    killed: set[int] = set()
    gave_up = "the others go on without it"

    def new_viz_or_given_up():
        # A new one each time: the one just killed can still be listed (a zombie not yet reaped) under load.
        if gave_up in up.output():
            return "given up"
        pid = scripts_below(up.pid).get("catchwater-viz")
        return pid if pid not in killed and pid is not None and not _zombie(pid) else None

    while (viz := wait_until(new_viz_or_given_up, 60, "a new viz bridge or the launcher giving it up")) != "given up":
        assert len(killed) < 12, "the launcher never gave the viz up"
        killed.add(viz)
        os.kill(viz, signal.SIGKILL)
        wait_until(lambda v=viz: not pid_alive(v) or _zombie(v), 10, "the viz bridge to die")
    assert len(killed) >= 4, killed
    assert "viz was killed by SIGKILL, 3 times within 30 s; given up" in up.output()

    def viz_spares() -> list[int]:
        table = processes()
        return [
            p
            for p in below(up.pid, table)
            if table[p].name == SPARE_NAME.decode() and any("catchwater-viz" in a for a in table[p].argv[:2])
        ]

    wait_until(lambda: not viz_spares(), 10, "the given-up viz's warm spare to go")
    assert up.alive() and pid_alive(children["catchwater-game"])
    os.kill(up.pid, signal.SIGINT)
    assert up.wait_exit(60) == 0, up.output()[-3000:]


def test_view_hands_the_file_and_its_flags_to_the_viz_view_command(tmp_path, ros_env):

    missing = tmp_path / "missing.rrd"
    argv = entry_point("catchwater", "catchwater_game.ops.cli", "view", str(missing), "--web")
    done = subprocess.run(argv, env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and f"no recording at '{missing}'" in done.stderr
    bad = subprocess.run(
        entry_point("catchwater", "catchwater_game.ops.cli", "up", "--bogus"),
        env=ros_env,
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "unrecognized arguments: --bogus" in bad.stderr


def test_view_help_lists_every_flag_it_takes(ros_env):

    done = subprocess.run(
        entry_point("catchwater", "catchwater_game.ops.cli", "view", "--help"),
        env=ros_env,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0
    for flag in ("--web", "--web-port", "--grpc-port"):
        assert flag in done.stdout, (flag, done.stdout)


def _tree(pid: int) -> dict[int, int]:
    """``pid`` and every process below it: pid -> process group."""
    table = processes()
    return {p: table[p].group for p in below(pid, table) if p in table}


def _live_in(pids: set[int], groups: set[int]) -> list[str]:
    """Processes still running (not zombies) among ``pids`` or in ``groups``: 'pid command' each."""
    return [
        f"{p} {' '.join(proc.argv)[:120]}"
        for p, proc in processes().items()
        if proc.state != "Z" and (p in pids or proc.group in groups)
    ]


#: How soon `up` and everything it started are gone after a SIGTERM, whatever the load: the launcher's own bound.
#: It stops the nodes, then the viz bridge (stop stages 0 and 1), each stage given SIGINT, then SIGTERM, each with
#: its grace, and kills what is left; a few seconds for that and its own exit. (A node stops in 0.2-1.3 s,
#: bench/bench_stop.py: 10 s was enough here but not on a loaded machine, where the game and the bridge were
#: still running 10 s after the SIGTERM.)
UP_STOP_S = 2 * (INTERRUPT_GRACE_S + TERMINATE_GRACE_S) + 5.0


def _sigterm_leaves_nothing(proc, within_s: float = 5.0) -> None:
    """SIGTERM to ``proc`` alone: it and every process it started (or their groups) are gone within ``within_s``."""
    tree = _tree(proc.pid)
    pids, groups = set(tree), set(tree.values())
    os.kill(proc.pid, signal.SIGTERM)
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline and _live_in(pids, groups):
        proc.alive()  # reap it once it exits, so that it does not linger as a zombie
        time.sleep(0.05)
    assert not _live_in(pids, groups), f"alive {within_s} s after SIGTERM: {_live_in(pids, groups)}"


def _small_recording(path: Path) -> Path:

    rec = rr.RecordingStream("catchwater_test")
    rec.save(str(path))
    rec.log("points", rr.Points3D([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]))
    rec.flush()
    rec.disconnect()
    return path


def test_sigterm_to_catchwater_view_web_stops_the_viewer_it_started(spawn, tmp_path):

    rrd = _small_recording(tmp_path / "small.rrd")
    web_port, grpc_port = free_ports(2)
    argv = ["view", str(rrd), "--web", "--web-port", str(web_port), "--grpc-port", str(grpc_port)]
    view = spawn(entry_point("catchwater", "catchwater_game.ops.cli", *argv), name="view")

    def serving() -> bool:
        with socket.socket() as s:
            return s.connect_ex(("127.0.0.1", web_port)) == 0

    wait_until(serving, 60, "the web viewer to serve")
    commands = " ".join(_live_in(set(_tree(view.pid)), set()))
    assert "--serve-web" in commands, commands  # the rerun web server is below the command
    _sigterm_leaves_nothing(view)
    assert view.wait_exit(5) != 0


def test_up_web_keeps_the_viewer_after_the_game_and_sigterm_stops_every_process_it_started(probe, spawn, tmp_path):

    web_port, grpc_port = free_ports(2)
    # A short rain: what is checked is the viewer after the game, not the game.
    params = {**reduced(rain_duration_s=4.0), "viz": {"web_port": web_port, "grpc_port": grpc_port}}
    argv = ["up", "--web", "--params", str(write_params(tmp_path / "web.yaml", params))]
    argv += [
        "--runs-dir",
        str(tmp_path / "runs"),
        "--bot",
        "ann:greedy",
        "--bot",
        "ben:random",
        "--bot-rain-after",
        "2",
    ]
    up = spawn(entry_point("catchwater", "catchwater_game.ops.cli", *argv), name="up")
    for node in ("game", "sim", "viz"):
        probe.wait_for_node(node, timeout=60)
    wait_until(lambda: "Open the Catchwater viewer in a browser" in up.output(), 60, "the web viewer to serve")
    # After the game the spectators' viewer stays: `up` waits for Ctrl-C (or, here, SIGTERM).
    wait_until(lambda: LINGER_NOTE in up.output(), 240, "the game to end")
    assert "Final scores" in up.output() and up.alive()
    with socket.create_connection(("127.0.0.1", web_port), timeout=5):
        pass  # the web viewer still serves the recording's end
    assert "--serve-web" in " ".join(_live_in(set(_tree(up.pid)), set()))
    # Each node first finishes the callback it is in (a simulation step), then shuts down cleanly (the viz
    # bridge closes its recording), all at once.
    _sigterm_leaves_nothing(up, within_s=UP_STOP_S)
    assert "[catchwater] SIGTERM: stopping" in up.output()
    assert "context is invalid" not in up.output()  # every node stopped without logging through a closed context


def test_catchwater_up_keep_starts_a_new_game_in_a_new_run_folder_after_one_ends(probe, spawn, tmp_path):

    params = write_params(tmp_path / "reduced.yaml", reduced(rain_duration_s=4.0))  # two games: short rains
    runs = tmp_path / "runs"
    argv = ["up", "--keep", "--no-viz", "--params", str(params), "--runs-dir", str(runs)]
    argv += ["--bot", "ann:greedy", "--bot", "ben:random", "--bot-rain-after", "4"]
    up = spawn(entry_point("catchwater", "catchwater_game.ops.cli", *argv), name="up")
    wait_until(lambda: "--keep: a new game starts" in up.output(), 240, "the first game to end")
    assert "Final scores" in up.output()

    def joins(journal: Path) -> int:
        """Joins in a journal the game node is writing (read-only: a reader must not write its metadata)."""
        try:
            with closing(sqlite3.connect(f"file:{journal}?mode=ro", uri=True)) as db:
                return sum(1 for (body,) in db.execute("SELECT body FROM actions") if '"type": "join"' in body)
        except sqlite3.Error:
            return 0  # not created yet

    def second_game_seated():
        folders = sorted(runs.iterdir())
        return len(folders) >= 2 and joins(folders[1] / "journal.sqlite") == 2

    wait_until(second_game_seated, 120, "both bots seated in a second game, in a second run folder")
    first, second = sorted(runs.iterdir())
    with Journal(first / "journal.sqlite") as journal:
        assert journal.replay().game.phase.name == "OVER"
    os.kill(up.pid, signal.SIGINT)
    assert up.wait_exit(60) == 0


def test_processes_of_an_earlier_game_on_the_domain_are_named_with_how_to_stop_them(ros_env):

    domain = ros_env["ROS_DOMAIN_ID"]
    code = "import time  # catchwater_stray\ntime.sleep(60)"
    stray = subprocess.Popen([sys.executable, "-c", code], env=ros_env, start_new_session=True)
    try:
        wait_until(lambda: any(pid == stray.pid for pid, _ in strays(domain, mine=0)), 10, "the stray to be seen")
        assert not any(pid == stray.pid for pid, _ in strays(domain))  # below this process: our own child
        assert not any(pid == stray.pid for pid, _ in strays(str(int(domain) + 1), mine=0))  # another domain
        out = io.StringIO()
        launcher = Launcher(env=ros_env, out=out)
        launcher.warn_of_strays()  # the stray is this test process's own child: not an earlier game's
        assert f"kill {stray.pid}" not in out.getvalue()
    finally:
        stray.kill()
        stray.wait()
    # What started this launch (a `timeout` or shell around `catchwater up`) is not an earlier game either.
    probe = "from catchwater_game.ops.launcher import strays; import os; print(strays(os.environ['ROS_DOMAIN_ID']))"
    wrapper = subprocess.run(["sh", "-c", f'{sys.executable} -c "{probe}"; true', "catchwater_wrapper"],
                             env=ros_env, capture_output=True, text=True, timeout=60)  # fmt: skip
    assert wrapper.returncode == 0 and wrapper.stdout.strip() == "[]", (wrapper.stdout, wrapper.stderr)
