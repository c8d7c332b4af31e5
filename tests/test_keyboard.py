"""The keyboard client: the key semantics of docs/players.md, the status screen, and the real client in a terminal."""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from catchwater_game import keymap, orientation
from catchwater_game.codes import CommandKind, CursorMode
from catchwater_game.parts import CATALOGUE
from catchwater_msgs_py import topics
from catchwater_msgs_py.testing import wait_until

sys.path.insert(0, str(Path(__file__).parent))
from players_support import joined, start_game  # noqa: E402

FRONT, TOP = (-1, 0, 0), (0, 0, 1)
RIGHT, LEFT, BOTTOM = (0, -1, 0), (0, 1, 0), (0, 0, -1)


def _turned(key: str, vector):
    """Where ``vector`` points after the rotate-mode ``key`` turns an unrotated part."""
    action = keymap.action_for(key, CursorMode.ROTATE)
    assert action.kind is CommandKind.ROTATE
    return orientation.rotate(orientation.turn(orientation.IDENTITY, action.axis, action.turns), vector)


@pytest.mark.parametrize(
    ("key", "vector", "expected"),
    [
        # Seed §3.3, for a viewer at -x looking toward +x with z up (screen right is -y).
        ("f", FRONT, RIGHT),  # F turns a front-facing connector to the right
        ("s", FRONT, LEFT),  # S to the left
        ("e", FRONT, TOP),  # E turns it to the top
        ("d", FRONT, BOTTOM),  # D to the bottom
        ("r", TOP, RIGHT),  # R turns a top-facing connector to the right
        ("w", TOP, LEFT),  # W to the left
        ("F", FRONT, RIGHT),  # shift does not change a key's meaning
    ],
)
def test_rotate_keys_turn_connectors_as_the_seed_describes(key, vector, expected):
    assert _turned(key, vector) == expected


@pytest.mark.parametrize(
    ("key", "delta"),
    [("e", (0, 0, 1)), ("d", (0, 0, -1)), ("s", (0, 1, 0)), ("f", (0, -1, 0)), ("r", (1, 0, 0)), ("w", (-1, 0, 0))],
)
def test_move_keys_move_in_the_screen_plane_and_away_or_toward(key, delta):
    action = keymap.action_for(key, CursorMode.MOVE)
    assert (action.kind, action.delta) == (CommandKind.MOVE, delta)


def test_every_other_key_means_the_same_in_both_modes_and_none_clash():
    expected = {
        "\t": CommandKind.TOGGLE_MODE,
        "\n": CommandKind.COMMIT,
        "KEY_ENTER": CommandKind.COMMIT,
        "\x1b": CommandKind.CANCEL,
        "p": CommandKind.REQUEST_RAIN,
        " ": CommandKind.REQUEST_RAIN,
        "u": CommandKind.UNDO,
        "q": CommandKind.LEAVE,
    }
    for mode in CursorMode:
        for key, kind in expected.items():
            assert keymap.action_for(key, mode).kind is kind, (key, mode)
        for number, name in enumerate(CATALOGUE, start=1):
            action = keymap.action_for(str(number), mode)
            assert (action.kind, action.part) == (CommandKind.SELECT_PART, name)
        assert keymap.action_for("x", mode) is None and keymap.action_for("8", mode) is None
    assert keymap.action_for("q", CursorMode.MOVE).quit
    groups = [set(keymap.MOVES), set(keymap.PART_KEYS), set(keymap.RAIN_KEYS), {keymap.UNDO_KEY, keymap.QUIT_KEY}]
    assert sum(len(g) for g in groups) == len(set().union(*groups)), "a key has two meanings"


def _screen(**changes):
    from catchwater_msgs.msg import CommandResult, Cursor, GameState, Player, PlayerScore, Scores

    from catchwater_game.client import Seat
    from catchwater_game.keyboard import Screen
    from catchwater_game.world import Zone

    state = GameState(phase=GameState.PHASE_BUILDING, seat_order=[1, 2], current_player=2, turn=3)
    state.players = [Player(id=1, name="alice", seat=0), Player(id=2, name="bob", seat=1)]
    cursor = Cursor(player=1, part_type=2, cell=[1, 2, 3], orientation=5, legal=False, reason="cell (1, 2, 3) holds #4")
    scores = Scores(players=[PlayerScore(player=1, volume=0.0123, fair_share=0.01, ratio=1.23)])
    refusal = CommandResult(player=1, accepted=False, code=CommandResult.NOT_YOUR_TURN, reason="it is bob's turn")
    fields = dict(
        name="alice",
        seat=Seat(1, 0, Zone(1, (0, 0), (4, 8)), False),
        state=state,
        cursor=cursor,
        scores=scores,
        rejection=refusal,
        mode=CursorMode.ROTATE,
    )
    fields.update(changes)
    return Screen(**fields)


def test_status_screen_shows_turn_part_legality_refusal_scores_and_the_help_line():
    from catchwater_game.keyboard import VIEW_NOTE, render

    body, help_lines = render(_screen(), now_s=0.0, width=200)
    text = "\n".join(body)
    assert "bob's turn" in text and "turn 3" in text
    assert "Part elbow  cell (1, 2, 3)  orientation 5  mode rotate" in text
    assert "ILLEGAL: cell (1, 2, 3) holds #4" in text
    assert "NOT_YOUR_TURN: it is bob's turn" in text
    assert "alice" in text and "12.3" in text and "1.23" in text  # 0.0123 m³ shown as litres
    assert VIEW_NOTE in body
    (help_line,) = help_lines
    assert help_line.startswith("[rotate] F/S turn right/left") and help_line.endswith("Q quit")
    screen = _screen()
    screen.state.current_player = 1
    mine, _ = render(screen, 0.0, 200)
    assert "YOUR TURN" in mine[1] and "bob's turn" not in mine[1]
    narrow, narrow_help = render(_screen(), now_s=0.0, width=90)
    assert len(narrow_help) == 2 and narrow_help[1].endswith("Q quit")  # wrapped, not cut, at 90 columns
    assert all(len(line) <= 90 for line in [*narrow, *narrow_help])


class Terminal:
    """A 120 x 40 tmux pane running one command, on a private tmux server."""

    def __init__(self, argv: list[str], env: dict[str, str], log: Path):
        self._dir = tempfile.mkdtemp(prefix="cw-tmux-", dir="/tmp")  # socket paths must stay short
        self._tmux = ["tmux", "-f", "/dev/null", "-S", os.path.join(self._dir, "s")]
        command = f"{shlex.join(argv)} 2>{shlex.quote(str(log))}"
        new = ["new-session", "-d", "-x", "120", "-y", "40", "-s", "play", command]
        subprocess.run(
            [*self._tmux, *new, ";", "set-option", "-t", "play", "remain-on-exit", "on"], env=env, check=True
        )

    def keys(self, *keys: str, literal: bool = False) -> None:
        subprocess.run([*self._tmux, "send-keys", "-t", "play", *(["-l"] if literal else []), *keys], check=True)

    def screen(self) -> str:
        out = subprocess.run([*self._tmux, "capture-pane", "-p", "-t", "play"], capture_output=True, text=True)
        return out.stdout

    def wait_screen(self, text: str, timeout: float = 30.0) -> str:
        return wait_until(lambda: text in (s := self.screen()) and s, timeout, f"{text!r} on the screen")

    def dead(self) -> bool:
        out = subprocess.run(
            [*self._tmux, "display", "-p", "-t", "play", "#{pane_dead}"], capture_output=True, text=True
        )
        return out.stdout.strip() == "1"

    def close(self) -> None:
        subprocess.run([*self._tmux, "kill-server"], capture_output=True)


@pytest.mark.skipif(shutil.which("tmux") is None, reason="drives the client through tmux, which is not installed")
def test_the_seed_keys_in_a_real_terminal_drive_the_real_game(probe, spawn, tmp_path, ros_env):
    from catchwater_msgs.msg import PlayerCommand

    from catchwater_game.launcher import entry_point

    start_game(spawn, tmp_path)
    commands = probe.subscribe(PlayerCommand, topics.COMMAND)
    play = entry_point("catchwater", "catchwater_game.cli", "play", "--name", "alice", "--state-dir", str(tmp_path))
    term = Terminal(play, ros_env, tmp_path / "play.stderr")
    bob = None
    try:
        term.wait_screen("Catchwater -- alice (player")
        bob = joined("bob", tmp_path / "bob")  # the second seat starts the game; alice (seat 0) goes first
        screen = term.wait_screen("YOUR TURN")
        assert "3D view: the Rerun viewer" in screen and "[move] E/D up/down" in screen and "Q quit" in screen
        alice = next(pid for pid, name in bob.player_names().items() if name == "alice")

        term.keys("e", literal=True)  # up, but the ghost starts on the top layer
        term.wait_screen("Last refusal: OUT_OF_BOUNDS")
        term.keys("2dfr", literal=True)  # elbow; down, right (-y), away (+x)
        term.keys("Tab")
        term.keys("fe", literal=True)  # rotate: front connector to the right, then to the top
        term.wait_screen("mode rotate")
        term.keys("Enter")
        screen = term.wait_screen("bob's turn")
        assert "[rotate] F/S turn right/left" in screen

        mine = lambda: [m for m in commands.messages if m.player == alice]  # noqa: E731
        wait_until(lambda: any(m.kind == CommandKind.COMMIT for m in mine()), what="alice's commit on the topic")
        sent = [(m.kind, tuple(m.delta), m.axis, m.turns, m.part_type) for m in mine()]
        move, rotate = CommandKind.MOVE, CommandKind.ROTATE
        assert sent == [
            (move, (0, 0, 1), 0, 0, 0),
            (CommandKind.SELECT_PART, (0, 0, 0), 0, 0, CATALOGUE["elbow"].code),
            (move, (0, 0, -1), 0, 0, 0),
            (move, (0, -1, 0), 0, 0, 0),
            (move, (1, 0, 0), 0, 0, 0),
            (CommandKind.TOGGLE_MODE, (0, 0, 0), 0, 0, 0),
            (rotate, (0, 0, 0), 2, 1, 0),
            (rotate, (0, 0, 0), 1, 1, 0),
            (CommandKind.COMMIT, (0, 0, 0), 0, 0, 0),
        ]
        assert [m.seq for m in mine()] == sorted({m.seq for m in mine()})

        world = bob.wait_for(lambda: bob.world is not None and bob.world.parts and bob.world, 10)
        (part,) = world.parts
        # Home is above the middle of alice's zone (x 0-3, y 0-7 of 8 x 8 x 6) on the top layer: (1, 3, 5);
        # down, right, away -> (2, 2, 4). The elbow's +z, +x arms: F (z +90°) makes them +z, +y; E (y +90°) +x, +y.
        assert (part.type, tuple(part.cell), part.owner) == (CATALOGUE["elbow"].code, (2, 2, 4), alice)
        arms = {orientation.rotate(part.orientation, c) for c in CATALOGUE["elbow"].connectors}
        assert arms == {(1, 0, 0), (0, 1, 0)}

        term.keys("q", literal=True)
        wait_until(term.dead, what="the client to quit on Q")
        assert commands.wait_for(lambda m: m.player == alice and m.kind == CommandKind.LEAVE)
    finally:
        if bob is not None:
            bob.close()
        term.close()
