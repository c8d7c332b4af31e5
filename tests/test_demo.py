"""`catchwater demo` end to end, reduced: every process real, from the joins to a winner or a draw.

Small grid, short rain and a low particle budget keep it to under a minute of wall time; what is checked
is what the demo promises: progress while it runs, the final table and the result, and a recording and a
journal in runs/<timestamp>/ that hold the game that was played. The demo is the session's one reduced demo
(the ``game`` fixture of tests/demo_support.py, which test_recordings reads too).
"""

from __future__ import annotations

import json
import re
import sqlite3
from pathlib import Path

import pytest
import viz_recording
from demo_support import MAX_PARTS

from catchwater_game.server.journal import Journal
from catchwater_msgs_py.codes import CommandKind

pytestmark = pytest.mark.cpu_heavy

#: Parts each bot places in the shared demo.
PARTS_PER_BOT = MAX_PARTS


def _journal_rows(path: Path) -> list[dict]:
    with sqlite3.connect(path) as db:
        return [json.loads(body) for (body,) in db.execute("SELECT body FROM actions ORDER BY row")]


def _placements(journal: Path) -> list[tuple]:
    """Every PLACE in a journal: (player, part type, cell, orientation), in order."""
    return [
        (c["player"], c["part_type"], tuple(c["cell"]), c["orientation"])
        for c in _journal_rows(journal)
        if c["type"] == "command" and c["kind"] == CommandKind.PLACE
    ]


def test_the_demo_plays_a_recorded_game_to_a_result(game):
    out, run_dir = game.out, game.run_dir
    # Progress while it ran, then the table and the verdict.
    assert re.search(r"\[demo\] +\d+\.\d s  raining +turn \d+", out), out[-4000:]
    assert "Final scores" in out
    verdict = re.search(r"\[demo\] (Winner: (\S+)|Draw) \((.*)\)", out)
    assert verdict, out[-4000:]

    recording, journal = run_dir / "game.rrd", run_dir / "journal.sqlite"
    assert f"catchwater view {recording}" in out
    # Every node, bot and the recorder stopped cleanly: nothing logged through a context the stop had closed.
    assert "context is invalid" not in out, [line for line in out.splitlines() if "context is invalid" in line]

    # The journal: both bots joined, each placed its parts, the first one called the rain, and it
    # replays (pure rules, no ROS) to the same end the demo printed.
    rows = _journal_rows(journal)
    joins = {r["name"]: i + 1 for i, r in enumerate(r for r in rows if r["type"] == "join")}
    assert set(joins) == {"greedy-1", "random-2"}
    placed = _placements(journal)
    for name, player in joins.items():
        assert sum(1 for p in placed if p[0] == player) == PARTS_PER_BOT, name
    rain = [r for r in rows if r["type"] == "command" and r["kind"] == CommandKind.REQUEST_RAIN]
    assert [c["player"] for c in rain] == [joins["greedy-1"]]
    with Journal(journal) as j:
        game = j.replay().game
    assert game.phase.name == "OVER"
    if verdict.group(2):
        assert game.winner == joins[verdict.group(2)]
    else:
        assert game.draw
    assert game.result == verdict.group(3)

    # The recording holds every part that stands, the rain and the scores.
    meshes = viz_recording.entities(recording, "Mesh3D:vertex_positions", "/world/parts/**")
    assert {f"/world/parts/{pid}" for pid in game.world.parts} <= meshes
    assert viz_recording.rows(recording, "Points3D:positions", "/world/particles")
    scored = viz_recording.entities(recording, "Scalars:scalars", "/scores/**")
    assert {f"/scores/{pid}" for pid in joins.values()} <= scored


def test_no_bot_command_was_refused_the_bots_wait_for_their_turn(game):
    # The game node logs every refusal ("rejected KIND from player N: CODE: reason"); the bots log theirs too.
    lines = game.out.splitlines()
    refused = [line for line in lines if line.startswith("[game]") and "rejected " in line]
    assert not refused, "\n".join(refused)
    bot_lines = [line for line in lines if line.startswith(("[greedy-1]", "[random-2]"))]
    assert bot_lines and not [line for line in bot_lines if "refused" in line]
    assert any("asked for rain: it starts" in line for line in bot_lines)
    # Every command of a bot in the journal was accepted, and each placement of theirs is there: they sent
    # exactly their parts and the rain call, nothing that the server had to turn down.
    rows = _journal_rows(game.run_dir / "journal.sqlite")
    placed = [line for line in bot_lines if re.search(r": placed \w+ at \(", line)]
    assert len(placed) == len(_placements(game.run_dir / "journal.sqlite")) == 2 * PARTS_PER_BOT
    assert any(r["type"] == "command" and r["kind"] == CommandKind.REQUEST_RAIN for r in rows)
