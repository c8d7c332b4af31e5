"""Every game ends: ``catchwater up`` with bots and the packaged parameters plays to its final table by itself.

No ``--bot-rain-after``: nobody asks for rain. The rain starts once a whole round passes without a part
(a bot with nothing useful left passes) or after ``max_build_turns``; the verdict is the tally after it.
The wall-clock bound is the rules' own worst case: every building turn timed out, the rain, the wait for a
silent simulation, plus the start of the processes.
"""

from __future__ import annotations

import re

import pytest
import yaml
from ros_fixtures import wait_until

from catchwater_game.ops.launcher import entry_point
from catchwater_game.rules.config import GameConfig

pytestmark = pytest.mark.cpu_heavy

RULES = GameConfig()
#: Seconds for the processes to start and the lobby to fill (numba loads its cache, the viz opens its file).
START_S = 120.0
BOUND_S = START_S + RULES.max_build_turns * RULES.turn_timeout_s + RULES.rain_duration_s + RULES.score_wait_s


def _final_rows(out: str) -> list[str]:
    """The rows of the final table `up` prints (one per seated player)."""
    table = out[out.index("Final scores") :].splitlines()[2:]
    return [line for line in table if re.match(r"^\[up\]\s+\S+\s+[\d.]+\s+[\d.]+\s+[\d.]+$", line)]


#: The two games the issue names, played at once on their own domains (two sims share this machine's two
#: cores, so each runs a little slower than alone; the bound is the rules' own all the same). Neither runs
#: the viz bridge: the game ends by the game's and the sim's word alone, and a recording of a whole `up`
#: game is checked elsewhere (test_recordings, test_launcher); without it both sims run nearer real time.
GAMES = {
    "two-bots": ("a:greedy", "b:random"),
    "four-bots": ("a:greedy", "b:greedy", "c:random", "d:random"),
}


@pytest.mark.timeout(BOUND_S + 60)
def test_up_with_bots_and_the_packaged_rules_ends_by_itself_with_the_final_table(spawn, tmp_path, ros_env, second_env):
    ups = {}
    for (name, bots), env in zip(GAMES.items(), (ros_env, second_env), strict=True):
        where = tmp_path / name
        outputs = ["--no-viz"]
        # The bots think 50 ms, not 0.5 s, a turn: the rules' 60 building turns then take seconds, not half a
        # minute (the bots' pace is theirs, not the rules').
        argv = ["up", "--runs-dir", str(where / "runs"), "--bot-think", "0.05", *outputs]
        for bot in bots:
            argv += ["--bot", bot]
        ups[name] = spawn(entry_point("catchwater", "catchwater_game.ops.cli", *argv), name=name, env=env)
    for name, up in ups.items():
        bots = GAMES[name]
        wait_until(lambda up=up: not up.alive(), BOUND_S, f"`up` ({name}) to end by itself within {BOUND_S:.0f} s")
        out = up.output()
        assert up.wait_exit(5) == 0, out[-4000:]
        assert "Final scores" in out and re.search(r"\[up\] (Winner: \w+|Draw) \(", out), out[-4000:]
        rows = _final_rows(out)
        names = [bot.partition(":")[0] for bot in bots]
        assert sorted(row.split()[1] for row in rows) == sorted(names), rows
        # The run folder holds the game: its parameters, its journal, and the closed recording with its parts.
        (run_dir,) = (tmp_path / name / "runs").iterdir()
        assert f"the game's files are in {run_dir}/" in out
        for file in ("params.yaml", "journal.sqlite"):
            assert (run_dir / file).is_file(), file
        assert yaml.safe_load((run_dir / "params.yaml").read_text())["game"]["ros__parameters"]["size"] == [8, 8, 6]
