"""``catchwater up`` keeps the game alive: a node killed outright (SIGKILL, as an out-of-memory kill or a native
crash would) is started again, picks up its state, and the game reaches its verdict.

Two bots play a reduced game with a 24 s rain; during the rain the sim, then the game node, then the viz
bridge are each killed at a different moment. Each must publish again within :data:`BACK_S`; the game ends
with a verdict whose table is the sim's last Scores; the journal holds every accepted command once; the
recording holds the whole game (the parts, and scores from before the first kill to the tally).
"""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import pytest
import viz_recording
from catchwater_msgs.msg import GameState, Scores, SimStats
from launch_support import reduced, scripts_below, write_params
from ros_fixtures import wait_until

from catchwater_game.ops.launcher import entry_point
from catchwater_game.rules.actions import Command
from catchwater_game.server.journal import Journal
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import Phase

pytestmark = pytest.mark.cpu_heavy

#: Seconds from a kill to the node publishing again: the issue's 3 s for each. Measured on this 2-core
#: machine in the rain, woken from its warm spare (launcher), 4 runs: sim 0.32-0.41 s, game 0.18-0.31 s,
#: viz 0.35-0.45 s, since each spare makes a node of its own while it waits (its DDS participant comes
#: with it) and the sim's listens for the game's World and RainControl (before: up to 2.6 s;
#: docs/notes/2026-12-restart-figures.md). Each run prints its figures.
BACK_S = {"sim": 3.0, "game": 3.0, "viz": 3.0}
RAIN_S = 24.0


def _bots(launcher_pid: int) -> list[tuple[int, str]]:
    """(pid, command line) of the ``catchwater bot`` processes below the launcher."""
    found = []
    for pid in Path("/proc").iterdir():
        try:
            argv = (pid / "cmdline").read_bytes().split(b"\0")
            status = (pid / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        line = " ".join(a.decode(errors="replace") for a in argv)
        if int(status[1]) == launcher_pid and " bot --name " in line:
            found.append((int(pid.name), line))
    return found


@pytest.mark.timeout(420)
def test_the_sim_the_game_and_the_viz_killed_in_the_rain_come_back_and_the_game_ends(probe, spawn, tmp_path):

    params = write_params(tmp_path / "game.yaml", reduced(rain_duration_s=RAIN_S, score_wait_s=90.0))
    rrd, runs = tmp_path / "game.rrd", tmp_path / "runs"
    argv = ["up", "--params", str(params), "--save", str(rrd), "--runs-dir", str(runs)]
    argv += ["--bot", "ann:greedy", "--bot", "ben:greedy", "--bot-rain-after", "2"]
    state = probe.subscribe(GameState, topics.GAME_STATE)
    scores = probe.subscribe(Scores, topics.SCORES)
    stats = probe.subscribe(SimStats, topics.SIM_STATS)
    up = spawn(entry_point("catchwater", "catchwater_game.ops.cli", *argv), name="up")
    scores.wait_for(lambda m: m.rain_time >= 3.0, 240, "3 s of rain")

    def kill(script: str) -> float:
        pid = scripts_below(up.pid)[script]
        os.kill(pid, signal.SIGKILL)
        return time.monotonic()

    back = {}
    killed = kill("catchwater-sim")
    stats.clear()
    stats.wait_for(lambda m: True, 60, "SimStats from the restarted sim")
    back["sim"] = time.monotonic() - killed

    scores.wait_for(lambda m: m.rain_time >= 10.0, 120, "10 s of rain")
    state.clear()
    killed = kill("catchwater-game")
    state.wait_for(lambda m: True, 60, "GameState from the restarted game node")
    back["game"] = time.monotonic() - killed

    scores.wait_for(lambda m: m.rain_time >= 16.0, 120, "16 s of rain")
    killed = kill("catchwater-viz")
    wait_until(lambda: "viz was killed" in up.output(), 10, "the launcher to see the viz die")
    wait_until(lambda: "[viz]: logging to Rerun" in up.output().split("viz was killed")[-1], 60, "the viz back")
    back["viz"] = time.monotonic() - killed
    print("back after SIGKILL (s):", {k: round(v, 2) for k, v in back.items()})
    # A bot killed outright comes back to its own seat with its key (the same player id).
    seat = re.search(r"^\[ann\] ann: joined as player (\d+), seat (\d+)", up.output(), re.M)
    kill_bot = next(p for p in _bots(up.pid) if "ann" in p[1])
    os.kill(kill_bot[0], signal.SIGKILL)
    wait_until(lambda: len(re.findall(r"^\[ann\] ann: joined as player", up.output(), re.M)) == 2, 60, "ann back")
    again = re.findall(r"^\[ann\] ann: joined as player (\d+), seat (\d+)", up.output(), re.M)[-1]
    assert again == seat.groups(), (seat.groups(), again)

    assert up.wait_exit(300) == 0, up.output()[-4000:]
    out = up.output()
    for node in ("sim", "game", "viz"):
        assert f"{node} was killed by SIGKILL; restarting it (1 of 3 in 30 s)" in out
        assert f"{node} goes on in its warm spare" in out  # imports done and participant on the domain
    final = state.wait_for(lambda m: m.phase == Phase.OVER, 30, "the final GameState")
    tally = scores.wait_for(lambda m: m.rain_over, 30, "the tally")
    names = {p.id: p.name for p in final.players}
    # The final table is the tally's Scores, player by player (litres, one decimal).
    for p in tally.players:
        row = re.search(rf"^\[up\]\s+{names[p.player]}\s+([\d.]+)\s", out, re.M)
        assert row and abs(float(row[1]) - p.volume * 1000) < 0.051, (row, p)
    (run_dir,) = runs.iterdir()
    with Journal(run_dir / "journal.sqlite") as journal:
        commands = [(a.player, a.seq) for a, _ in journal.actions() if isinstance(a, Command)]
        replay = journal.replay()
    assert len(commands) == len(set(commands)), "a command journalled twice"
    assert replay.game.phase is Phase.OVER and replay.game.result == final.result
    # The recording: every part, and scores from the start of the rain (before the sim was killed) to the tally.
    assert not list(tmp_path.glob("game.rrd.before-restart-*")), "the parts were not merged at the close"
    parts = viz_recording.entities(rrd, "Mesh3D:vertex_positions", "/world/parts/**")
    assert {f"/world/parts/{pid}" for pid in replay.game.world.parts} <= parts, parts
    times = [r.sim_time for r in viz_recording.rows(rrd, "Scalars:scalars", "/scores/**") if r.sim_time]
    assert min(times) < 3.0 and max(times) >= RAIN_S, (min(times), max(times))
    assert all(v < BACK_S[node] for node, v in back.items()), back
