"""Three people and a bot at one table: ``catchwater up --players 3`` waits for them, and they play to the end.

Each person is the real keyboard client in its own terminal (tmux), joined one by one; only their screens are
read and only keys are sent. The rain is short so that the test stays short; everything else is the packaged
game (the lobby's start delay, the zones, the turns).
"""

from __future__ import annotations

import re

import pytest
import yaml
from machine import needs
from ros_fixtures import wait_until
from terminal_support import Terminal

from catchwater_game.ops.launcher import entry_point

PEOPLE = ("alice", "bob", "carol")
BOT = "dora"
#: Short rain, few turns: the table, not the physics, is under test.
RULES = {"rain_duration_s": 8.0, "max_build_turns": 12, "min_delivered_m3": 0.2}
BOUND_S = 240.0


@needs("tmux")
@pytest.mark.timeout(BOUND_S + 120)
def test_three_people_in_terminals_and_a_bot_sit_down_one_by_one_and_play_to_a_four_row_table(spawn, tmp_path, ros_env):
    params = tmp_path / "short.yaml"
    params.write_text(yaml.safe_dump({"game": {"ros__parameters": RULES}}))
    up_argv = ["up", "--no-viz", "--params", str(params), "--runs-dir", str(tmp_path / "runs")]
    up = spawn(
        entry_point("catchwater", "catchwater_game.ops.cli", *up_argv, "--players", "3", "--bot", f"{BOT}:greedy"),
        name="up",
    )
    terms: dict[str, Terminal] = {}
    try:
        for i, name in enumerate(PEOPLE):
            play = ["play", "--name", name, "--state-dir", str(tmp_path / name)]
            terms[name] = Terminal(entry_point("catchwater", "catchwater_game.ops.cli", *play), ros_env,
                                   tmp_path / f"{name}.stderr")  # fmt: skip
            if i == len(PEOPLE) - 1:
                break  # the last seat fills the table: building starts at once
            # Each sits down before the next comes: the lobby names everyone seated so far and waits.
            seated = terms[name].wait_screen(f"Lobby {i + 2}/4:", timeout=120)
            line = next(line for line in seated.splitlines() if "Lobby" in line)
            assert all(other in line for other in (*PEOPLE[: i + 1], BOT)), line
            assert "starts: table full" in line, line

        # The fourth seat filled the table: building starts, and every screen shows the four zones.
        for term in terms.values():
            screen = term.wait_screen("Zones: ", timeout=30)
            zones = next(line for line in screen.splitlines() if line.startswith("Zones: "))
            spans = re.findall(r"(\w+) x(\d)-(\d)", zones)
            assert sorted(who for who, _, _ in spans) == sorted((*PEOPLE, BOT)), zones
            assert all(int(hi) - int(lo) == 1 for _, lo, hi in spans), zones  # 8 columns: two each

        def people_pass_their_turns() -> bool:
            """Whoever's turn it is passes with N; done once `up` has ended."""
            for term in terms.values():
                if "YOUR TURN" in term.screen():
                    term.keys("n", literal=True)
            return not up.alive()

        wait_until(people_pass_their_turns, BOUND_S, "the game to end with the people passing")
        out = up.output()
        assert up.wait_exit(5) == 0, out[-4000:]
        table = out[out.index("Final scores") :].splitlines()[2:]
        rows = [line for line in table if re.match(r"^\[up\]\s+\S+\s+[\d.]+\s+[\d.]+\s+[\d.]+$", line)]
        assert sorted(row.split()[1] for row in rows) == sorted((*PEOPLE, BOT)), rows
        for name, term in terms.items():
            screen = term.wait_screen("GAME OVER", timeout=30)
            head = screen.index("Scores (litres)")
            scored = [line.split()[0] for line in screen[head:].splitlines()[1:5]]
            assert sorted(scored) == sorted((*PEOPLE, BOT)), (name, screen)
    finally:
        for term in terms.values():
            term.close()
