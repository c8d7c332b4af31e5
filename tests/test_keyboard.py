"""The keyboard client: the key semantics of docs/players.md, the status screen, and the real client in a terminal."""

from __future__ import annotations

import re
import time

import pytest
from builtin_interfaces.msg import Time
from catchwater_msgs.msg import CommandResult, Cursor, GameState, Player, PlayerCommand, PlayerScore, Scores, Zone
from machine import needs
from players_support import joined, start_game
from ros_fixtures import wait_until
from terminal_support import Terminal

from catchwater_game.ops.launcher import entry_point
from catchwater_game.players import ghost, keymap
from catchwater_game.players.client import Seat
from catchwater_game.players.ghost import (
    DEFAULT_ORIENTATIONS,
    OrientationMemory,
    connector_report,
    layer_map,
    move_path,
    next_cell,
    rotation_path,
)
from catchwater_game.players.keyboard import REFUSAL_SHOW_S, TurnAlarm, TurnWatch
from catchwater_game.players.screen import VIEW_NOTE, Screen, render
from catchwater_game.rules.actions import Command, Join
from catchwater_game.rules.config import GameConfig
from catchwater_game.rules.game import Game
from catchwater_game.server.messages import game_state
from catchwater_model import orientation
from catchwater_model.parts import CATALOGUE
from catchwater_model.world import World
from catchwater_model.world import Zone as GroundZone
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import CommandKind, CursorMode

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
        # The 2006 paper §3.3, for a viewer at -x looking toward +x with z up (screen right is -y).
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
        "n": CommandKind.PASS,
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
    groups = [
        set(keymap.MOVES),
        set(keymap.PART_KEYS),
        set(keymap.RAIN_KEYS),
        {keymap.UNDO_KEY, keymap.QUIT_KEY, keymap.PASS_KEY},
    ]
    assert sum(len(g) for g in groups) == len(set().union(*groups)), "a key has two meanings"


def test_view_words_name_the_directions_the_move_keys_go():
    said = {"e": "up", "d": "down", "s": "left", "f": "right", "r": "away", "w": "toward you"}
    assert {keymap.VIEW_WORDS[keymap.MOVES[key]] for key in said} == set(said.values())
    for key, word in said.items():
        assert keymap.VIEW_WORDS[keymap.MOVES[key]] == word, key


def _arms(name: str, orient: int) -> set:
    return {orientation.rotate(orient, c) for c in CATALOGUE[name].connectors}


def test_each_part_type_starts_in_a_useful_orientation_unless_the_player_turned_that_type():

    defaults = DEFAULT_ORIENTATIONS
    for catcher in ("vertical_catcher", "horizontal_catcher"):  # upright: the mouth to the sky
        assert orientation.rotate(defaults[catcher], CATALOGUE[catcher].mouth) == TOP
    assert _arms("straight", defaults["straight"]) == {TOP, BOTTOM}  # vertical
    elbow = _arms("elbow", defaults["elbow"])
    assert TOP in elbow and len([a for a in elbow if a[2] == 0]) == 1  # takes water from above, turns it sideways

    code = {name: part.code for name, part in CATALOGUE.items()}
    memory = OrientationMemory()
    # A fresh cursor holds an unturned straight; the elbow comes out in its default, not the straight's.
    assert memory.select(code["straight"], orientation.IDENTITY, code["elbow"]) == defaults["elbow"]
    memory.rotated()
    turned = orientation.turn(defaults["elbow"], 0, 1)
    # The player turned the elbow: the catcher still starts upright, and the elbow comes back as turned.
    assert memory.select(code["elbow"], turned, code["vertical_catcher"]) == defaults["vertical_catcher"]
    assert memory.select(code["vertical_catcher"], defaults["vertical_catcher"], code["elbow"]) == turned
    # A type selected but never turned keeps its default, whatever orientation it was left in.
    assert memory.select(code["elbow"], turned, code["vertical_catcher"]) == defaults["vertical_catcher"]
    assert memory.select(code["vertical_catcher"], 7, code["tee"]) == defaults["tee"]
    assert memory.select(code["tee"], defaults["tee"], code["vertical_catcher"]) == defaults["vertical_catcher"]


def test_the_rotation_path_reaches_every_orientation_from_every_other_in_at_most_three_turns():

    for start in range(orientation.COUNT):
        for target in range(orientation.COUNT):
            path = rotation_path(start, target)
            reached = start
            for axis, turns in path:
                reached = orientation.turn(reached, axis, turns)
            assert reached == target and len(path) <= 3 and all(t in (-1, 1) for _, t in path)


def test_after_a_commit_the_ghost_goes_to_the_nearest_free_cell_that_links_to_the_part_just_placed():

    world = World((4, 8, 6))
    catcher = world.place("vertical_catcher", (1, 3, 5), DEFAULT_ORIENTATIONS["vertical_catcher"], owner=1)
    # A catcher's one connector points down: the ghost goes right below it.
    assert next_cell(world, catcher, catcher.type, catcher.orientation) == (1, 3, 4)
    elbow = world.place("elbow", (1, 3, 4), DEFAULT_ORIENTATIONS["elbow"], owner=1)
    report = connector_report(world, CATALOGUE["elbow"], (1, 3, 4), DEFAULT_ORIENTATIONS["elbow"])
    assert world.link_of(elbow.id, 0) is not None  # the default elbow links up into the catcher above
    assert {v.word for v in report} == {"up", "right"}
    # The elbow's open connector faces right (-y).
    assert next_cell(world, elbow, elbow.type, elbow.orientation) == (1, 2, 4)

    # Of two free cells an open connector faces, the one where the ghost would link wins over the order.
    flat = World((6, 6, 6))
    pipe = flat.place("straight", (2, 2, 2), orientation.quarter_turn(1, 1), owner=1)  # arms along x
    assert _arms("straight", pipe.orientation) == {(1, 0, 0), (-1, 0, 0)}
    assert next_cell(flat, pipe, CATALOGUE["straight"], pipe.orientation) == (3, 2, 2)  # both link: +x first
    assert next_cell(flat, pipe, CATALOGUE["elbow"], orientation.IDENTITY) == (1, 2, 2)  # its +x arm links there
    # With every faced cell taken, the nearest free cell, down first.
    flat.place("cross", (3, 2, 2), 0, owner=2)
    flat.place("cross", (1, 2, 2), 0, owner=2)
    assert next_cell(flat, pipe, pipe.type, pipe.orientation) == (2, 2, 1)
    full = World((1, 1, 1))
    only = full.place("straight", (0, 0, 0), 0, owner=1)
    assert next_cell(full, only, only.type, only.orientation) is None

    for start, target in [((0, 0, 0), (3, 1, 2)), ((3, 5, 1), (0, 5, 4)), ((2, 2, 2), (2, 2, 2))]:
        cell = start
        for delta in move_path(start, target):
            assert sorted(map(abs, delta)) == [0, 0, 1]
            cell = tuple(c + d for c, d in zip(cell, delta, strict=True))
        assert cell == target


def test_the_layer_map_shows_each_part_type_and_owner_and_the_ghost_as_the_viewer_faces_it():

    world = World((3, 4, 2))
    world.place("straight", (0, 0, 1), 0, owner=7)  # nearest the viewer (x = 0), at the right edge (y = 0)
    world.place("vertical_catcher", (2, 3, 1), 0, owner=9)  # farthest away (x = 2), at the left edge (+y is left)
    world.place("elbow", (0, 2, 1), 0, owner=9)
    world.place("straight", (1, 1, 0), 0, owner=7)  # another layer
    drawn = layer_map(world, 1, {7: 1, 9: 2}, ghost=(1, 0, 1))
    assert drawn.rows == [
        "V2 .  .  .",  # x = 2 (away) on top; y = 3 (left) first; a catcher of mark 2
        ".  .  .  @",  # the ghost at y = 0, the right edge
        ".  e2 .  s1",  # an elbow of mark 2, a straight of mark 1
    ]
    assert layer_map(world, 1, {7: 1}, ghost=(0, 0, 1)).rows[2] == ".  e* .  X1"  # the ghost over mark 1's part
    assert layer_map(world, 1, {7: 1}, ghost=None).rows[0] == "V* .  .  ."  # an owner without a seat


def test_the_turn_alarm_rings_once_at_ten_and_once_at_three_seconds_each_turn():

    alarm = TurnAlarm()
    rings = [alarm.update(4, left) for left in (25.0, 12.0, 10.0, 9.5, 4.0, 3.0, 2.0, 0.5)]
    assert rings == [False, False, True, False, False, True, False, False]
    assert alarm.update(5, None) is False  # the rival's turn
    assert [alarm.update(6, left) for left in (2.0, 1.0)] == [True, False]  # both thresholds at once: one ring


def test_a_turn_that_ends_at_its_deadline_without_a_commit_is_reported_as_timed_out():

    def state(turn, current, deadline):
        return GameState(
            phase=GameState.PHASE_BUILDING, turn=turn, current_player=current, turn_deadline=Time(sec=deadline)
        )

    watch = TurnWatch()
    assert watch.update(state(3, 1, 100), me=1, now_s=80.0) is None
    assert watch.update(state(4, 2, 130), me=1, now_s=100.2) == "Your turn 3 timed out: no part was committed in time."
    assert watch.update(state(5, 1, 160), me=1, now_s=131.0) is None  # the rival's timeout is not ours
    watch.played.add(5)
    assert watch.update(state(6, 2, 190), me=1, now_s=135.0) is None  # committed
    assert watch.update(state(7, 1, 220), me=1, now_s=191.0) is None
    assert watch.update(state(8, 2, 250), me=1, now_s=205.0) is None  # ended early: not a timeout


def _screen(**changes):

    state = GameState(phase=GameState.PHASE_BUILDING, seat_order=[1, 2], current_player=2, turn=3)
    state.players = [Player(id=1, name="alice", seat=0), Player(id=2, name="bob", seat=1)]
    cursor = Cursor(player=1, part_type=2, cell=[1, 2, 3], orientation=5, legal=False, reason="cell (1, 2, 3) holds #4")
    scores = Scores(players=[PlayerScore(player=1, volume=0.0123, fair_share=0.01, ratio=1.23)])
    refusal = CommandResult(player=1, accepted=False, code=CommandResult.NOT_YOUR_TURN, reason="it is bob's turn")
    fields = dict(
        name="alice",
        seat=Seat(1, 0, GroundZone(1, (0, 0), (4, 8)), False),
        state=state,
        cursor=cursor,
        scores=scores,
        rejection=refusal,
        mode=CursorMode.ROTATE,
    )
    fields.update(changes)
    return Screen(**fields)


def _played(width: int, height: int, reason: str = "it is bob's turn"):
    """A frame of a game a few turns in (the rules' own story and World), as alice at ``width`` x ``height``."""

    game = Game(GameConfig(size=(8, 8, 6), start_delay_s=0.0, turn_timeout_s=30.0))
    for name in ("alice", "bob"):
        assert game.apply(Join(name, now=0.0)).accepted
    plays = [(1, dict(cell=(1, 3, 0), part_type=6)), (2, dict(cell=(5, 3, 0), part_type=1)), (1, None),
             (2, dict(cell=(5, 4, 0), part_type=2))]  # fmt: skip
    for t, (who, place) in enumerate(plays, start=1):
        kind = CommandKind.PLACE if place else CommandKind.PASS
        outcome = game.apply(Command(who, t, kind, now=float(t), orientation=0, **(place or {})))
        assert outcome.accepted, outcome.reason
    assert not game.apply(Command(2, 5, CommandKind.UNDO, now=5.0)).accepted  # not his turn
    screen = _screen(state=game_state(game), world=game.world, cursor=None,
                     rejection=CommandResult(player=1, accepted=False, code=CommandResult.NOT_YOUR_TURN, reason=reason))  # fmt: skip
    return render(screen, now_s=5.0, width=width, height=height)


@pytest.mark.parametrize(("width", "height"), [(79, 24), (119, 40)])
def test_the_game_log_tells_every_players_moves_newest_first_and_every_line_fits(width, height):
    body, help_lines = _played(width, height)
    assert len(body) + len(help_lines) <= height
    assert all(len(line) <= width for line in [*body, *help_lines])
    head = body.index("Game log (newest first):")
    log = body[head + 1 :]
    # bob's elbow is the newest: his mark, the part, its id and cell, and where it is open (view words).
    assert log[0].startswith("2 bob placed elbow #3 at (5, 4, 0), open: ") and log[0].mark == 2
    assert log[1] == "1 alice passed" and log[1].mark == 1
    assert any(line.startswith("2 bob placed straight #2 at (5, 3, 0)") for line in log[2:])
    if height >= 40:
        assert any(line.startswith("1 alice placed vertical_catcher #1 at (1, 3, 0)") for line in log)
        assert any(line.startswith("* building starts") for line in log)


def test_a_long_refusal_wraps_at_spaces_in_full_on_a_narrow_screen():
    reason = "the cell (3, 2, 1) is outside the zone of alice and above the ground of bob, who owns x 4-7 " * 2
    body, _ = _played(79, 24, reason=reason.strip())
    start = next(i for i, line in enumerate(body) if line.startswith("Refused: NOT_YOUR_TURN"))
    shown = " ".join(line.strip() for line in body[start : start + 3])
    assert reason.strip() in shown and all(len(line) <= 79 for line in body)


def test_esc_forgets_a_turned_orientation_and_gives_the_parts_default():

    memory = OrientationMemory()
    elbow = CATALOGUE["elbow"].code
    memory.select(CATALOGUE["straight"].code, 0, elbow)
    memory.rotated()
    assert memory.select(elbow, 7, CATALOGUE["tee"].code) == DEFAULT_ORIENTATIONS["tee"]
    assert memory.select(CATALOGUE["tee"].code, 0, elbow) == 7  # the player's own, remembered
    assert memory.reset(elbow) == DEFAULT_ORIENTATIONS["elbow"] != 0
    assert memory.select(elbow, DEFAULT_ORIENTATIONS["elbow"], elbow) == DEFAULT_ORIENTATIONS["elbow"]


def test_status_screen_shows_turn_part_legality_refusal_scores_and_the_help_line():

    body, help_lines = render(_screen(), now_s=0.0, width=200)
    text = "\n".join(body)
    assert "bob's turn" in text and "turn 3" in text
    assert "Part elbow  cell (1, 2, 3)  -- ILLEGAL" in text
    assert "ILLEGAL: cell (1, 2, 3) holds #4" in text
    assert "Refused: NOT_YOUR_TURN: it is bob's turn" in text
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


def test_the_screen_shows_the_ghosts_connectors_in_view_words_its_lowest_cell_the_layer_and_the_last_part():

    world = World((4, 8, 6))
    world.place("vertical_catcher", (1, 2, 4), 0, owner=1)
    world.place("straight", (3, 5, 3), 0, owner=2)
    elbow = DEFAULT_ORIENTATIONS["elbow"]
    cursor = Cursor(player=1, part_type=CATALOGUE["elbow"].code, cell=[1, 2, 3], orientation=elbow, legal=True)
    screen = _screen(cursor=cursor, world=world, rejection=None)
    screen.state.players[0].zone = Zone(owner=1, min_cell=[0, 0], max_cell=[2, 8])
    screen.state.players[1].zone = Zone(owner=2, min_cell=[2, 0], max_cell=[4, 8])
    body, _ = render(screen, now_s=0.0, width=200)
    text = "\n".join(body)
    assert "Connectors: open: up (links #1), right  | would link: up to #1" in text
    assert "Lowest end: right -> cell (1, 1, 3): free, above alice's ground, height 3" in text
    assert "Your last part: vertical_catcher #1 at (1, 2, 4) -- linked: nothing; open: down" in text
    assert "Refused" not in text
    head = next(i for i, line in enumerate(body) if line.startswith("Layer k=3 (the ghost's"))
    assert "Zones: 1 alice x0-1 | 2 bob x2-3" in text  # the numbers the map marks them with
    rows = [line[: len("  x3 2| ") + 3 * 8 - 2] for line in body[head + 1 : head + 5]]  # the log is beside
    # Each row after its x and the mark of whose ground strip it is (x 0-1 alice's, x 2-3 bob's).
    assert rows == [
        "  x3 2| .  .  s2 .  .  .  .  .",
        "  x2 2| .  .  .  .  .  .  .  .",
        "  x1 1| .  .  .  .  .  @  .  .",
        "  x0 1| .  .  .  .  .  .  .  .",
    ]


@needs("tmux")
def test_the_seed_keys_in_a_real_terminal_drive_the_real_game(probe, spawn, tmp_path, ros_env):

    start_game(spawn, tmp_path)
    commands = probe.subscribe(PlayerCommand, topics.COMMAND)
    play = entry_point("catchwater", "catchwater_game.ops.cli", "play", "--name", "alice", "--state-dir", str(tmp_path))
    term = Terminal(play, ros_env, tmp_path / "play.stderr")
    bob = None
    try:
        term.wait_screen("Catchwater -- alice (player")
        bob = joined("bob", tmp_path / "bob")  # the second seat starts the game; alice (seat 0) goes first
        term.wait_screen("YOUR TURN", "3D view: the Rerun viewer", "[move] E/D up/down", "Q quit")
        alice = next(pid for pid, name in bob.player_names().items() if name == "alice")

        probe.wait_for_publishers(topics.COMMAND, 2)  # alice's and bob's: her keys' commands are read off the topic
        term.keys("e", literal=True)  # up, but the ghost starts on the top layer
        term.wait_screen("Refused: OUT_OF_BOUNDS")
        term.keys("2dfr", literal=True)  # elbow; down, right (-y), away (+x)
        term.keys("Tab")
        term.keys("fe", literal=True)  # rotate: front connector to the right, then to the top
        term.wait_screen("[rotate] F/S turn")
        term.keys("Enter")
        term.wait_screen("bob's turn", "[rotate] F/S turn right/left")

        mine = lambda: [m for m in commands.messages if m.player == alice and m.kind != CommandKind.HEARTBEAT]  # noqa: E731
        wait_until(lambda: any(m.kind == CommandKind.COMMIT for m in mine()), what="alice's commit on the topic")
        sent = [(m.kind, tuple(m.delta), m.axis, m.turns, m.part_type) for m in mine()]
        sent = sent[: [s[0] for s in sent].index(CommandKind.COMMIT) + 1]
        move, rotate = CommandKind.MOVE, CommandKind.ROTATE
        assert sent == [
            (move, (0, 0, 1), 0, 0, 0),
            (CommandKind.SELECT_PART, (0, 0, 0), 0, 0, CATALOGUE["elbow"].code),
            (rotate, (0, 0, 0), 2, -1, 0),  # from the straight's orientation to the elbow's default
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
        # down, right, away -> (2, 2, 4). The elbow starts with arms up and right (+z, -y); F (z +90°) makes
        # them +z, +x; E (y +90°) +x, -z.
        assert (part.type, tuple(part.cell), part.owner) == (CATALOGUE["elbow"].code, (2, 2, 4), alice)
        arms = {orientation.rotate(part.orientation, c) for c in CATALOGUE["elbow"].connectors}
        assert arms == {(1, 0, 0), (0, 0, -1)}
        # After the commit the ghost went to the lower of the cells its open arms face.
        term.wait_screen("cell (2, 2, 3)")

        term.keys("q", literal=True)
        wait_until(term.dead, what="the client to quit on Q")
        assert commands.wait_for(lambda m: m.player == alice and m.kind == CommandKind.LEAVE)
    finally:
        if bob is not None:
            bob.close()
        term.close()


def _cell_on(screen: str, label: str = "cell ") -> tuple[int, ...]:
    """The first cell '(i, j, k)' after ``label`` on the cursor line of a screen."""
    line = next(line for line in screen.splitlines() if line.startswith("Part "))
    found = re.search(re.escape(label) + r"\((\d+), (\d+), (\d+)\)", line)
    return tuple(int(v) for v in found.groups())


@needs("tmux")
def test_a_person_plays_a_catcher_then_an_elbow_into_it_reading_only_the_screen(probe, spawn, tmp_path, ros_env):
    """Only the screen is read for alice: the directions her ghost opens to, where it went, the link, a refusal."""

    start_game(spawn, tmp_path)
    play = entry_point("catchwater", "catchwater_game.ops.cli", "play", "--name", "alice", "--state-dir", str(tmp_path))
    term = Terminal(play, ros_env, tmp_path / "play.stderr")
    bob = None
    try:
        term.wait_screen("Catchwater -- alice (player")
        bob = joined("bob", tmp_path / "bob")
        screen = term.wait_screen("YOUR TURN")
        # The ghost starts as a vertical straight: its connectors in the view's words.
        term.wait_screen("Connectors: open: up, down")

        term.keys("6", literal=True)  # the vertical catcher
        screen = term.wait_screen("Connectors: open: down  |", "Part vertical_catcher")
        catcher_cell = _cell_on(screen)
        term.keys("Enter")
        term.wait_screen("Your last part: vertical_catcher #1", "linked: nothing; open: down")
        below = (catcher_cell[0], catcher_cell[1], catcher_cell[2] - 1)
        term.wait_screen(f"cell {below}", "bob's turn")  # the ghost went right below it

        # Off turn, a commit is refused: the refusal shows, then clears by itself.
        term.keys("Enter")
        term.wait_screen("Refused: NOT_YOUR_TURN")
        wait_until(lambda: "Refused" not in term.screen(), REFUSAL_SHOW_S + 10, "the refusal to clear")

        bob_zone = next(z for z in bob.zones() if z.owner == bob.seat.player_id)
        assert bob.request(CommandKind.PLACE, part_type=CATALOGUE["straight"].code,
                           cell=(bob_zone.min_cell[0], 0, 0), orientation=0).accepted  # fmt: skip

        term.wait_screen("YOUR TURN")
        term.keys("2", literal=True)  # an elbow: it starts turning water from above to the side
        screen = term.wait_screen("would link: up to #1", "Part elbow")
        assert _cell_on(screen) == below
        term.keys("Enter")
        term.wait_screen("Your last part: elbow #3", f"elbow #3 at {below} -- linked: up to #1 (vertical_catcher)")

        term.keys("q", literal=True)
        wait_until(term.dead, what="the client to quit on Q")
    finally:
        if bob is not None:
            bob.close()
        term.close()


@needs("tmux")
def test_the_screen_counts_the_turn_down_warns_and_reports_a_timed_out_turn(probe, spawn, tmp_path, ros_env):

    start_game(spawn, tmp_path, turn_timeout_s=6.0)
    play = entry_point("catchwater", "catchwater_game.ops.cli", "play", "--name", "alice", "--state-dir", str(tmp_path))
    term = Terminal(play, ros_env, tmp_path / "play.stderr")
    bob = None
    try:
        term.wait_screen("Catchwater -- alice (player")
        assert not term.rang()  # in the lobby, nothing to warn about
        bob = joined("bob", tmp_path / "bob")
        screen = term.wait_screen("YOUR TURN (")
        assert re.search(r"YOUR TURN \(\d s left\)  HURRY", screen), screen
        # The warning line is drawn highlighted (reverse video).
        styled = term.styled_screen()
        turn_line = next(line for line in styled.splitlines() if "YOUR TURN" in line)
        assert re.search(r"\x1b\[[0-9;]*7m[^\x1b]*YOUR TURN", turn_line), repr(turn_line)
        wait_until(term.rang, 10, "the terminal bell with 10 s or less left")
        term.wait_screen("Your turn 0 timed out: no part was committed in time.", "bob's turn", timeout=30)
    finally:
        if bob is not None:
            bob.close()
        term.close()


@needs("tmux")
def test_the_lobby_screen_names_who_sits_and_what_the_start_waits_for(probe, spawn, tmp_path, ros_env):

    start_game(spawn, tmp_path, max_players=4, start_delay_s=60.0)
    play = entry_point("catchwater", "catchwater_game.ops.cli", "play", "--name", "alice", "--state-dir", str(tmp_path))
    term = Terminal(play, ros_env, tmp_path / "play.stderr")
    bob = None
    try:
        screen = term.wait_screen("Lobby 1/4: alice | starts: table full, all ready (Enter)")
        assert " or in " not in screen  # one seated of the two needed: no delay runs yet
        bob = joined("bob", tmp_path / "bob")
        screen = term.wait_screen("Lobby 2/4: alice, bob | starts: table full, all ready (Enter) or in ")
        left = int(re.search(r"or in (\d+) s", screen)[1])
        assert 50 <= left <= 60, screen
        term.keys("Enter")
        term.wait_screen("Lobby 2/4: alice (ready), bob |")
        bob.wait_result(bob.simple(CommandKind.READY))
        term.wait_screen("YOUR TURN")
    finally:
        if bob is not None:
            bob.close()
        term.close()


def _joined_text(screen: str) -> str:
    """The screen's words with its wrapped lines joined (a wrapped line goes on indented)."""
    return " ".join(line.strip() for line in screen.splitlines())


@needs("tmux")
@pytest.mark.parametrize(("width", "height"), [(80, 24), (120, 40)])
def test_the_rivals_part_is_told_and_mapped_at_once_and_every_line_fits(probe, spawn, tmp_path, ros_env, width, height):
    """Only alice's screen is read: the first turn's full time, bob's part in the log and on the map within a
    second, a refusal in full, the undo's penalty, Esc's default orientation, and Q leaving the end at once."""

    timeout_s = 30.0
    start_game(spawn, tmp_path, turn_timeout_s=timeout_s, rain_duration_s=1.0, score_wait_s=1.0)
    play = entry_point("catchwater", "catchwater_game.ops.cli", "play", "--name", "alice", "--state-dir", str(tmp_path))
    term = Terminal(play, ros_env, tmp_path / "play.stderr", width, height)
    bob = None

    def fits(screen: str) -> str:
        assert all(len(line) <= width for line in screen.splitlines()), screen
        return screen

    try:
        term.wait_screen("Catchwater -- alice (player 1)")
        bob = joined("bob", tmp_path / "bob")
        screen = fits(term.wait_screen("YOUR TURN ("))
        left = int(re.search(r"YOUR TURN \((\d+) s left\)", screen)[1])
        assert left >= timeout_s - 2, screen  # the turn's clock started with alice's screen already up
        term.keys("Enter")  # alice's straight at her ghost's home, on the top layer
        fits(term.wait_screen("1 alice placed straight #1 at"))

        bob_zone = next(z for z in bob.zones() if z.owner == bob.seat.player_id)
        cell = (bob_zone.min_cell[0] + 1, 2, 5)  # on the layer alice's ghost is on
        t0 = time.monotonic()
        assert bob.request(CommandKind.PLACE, part_type=CATALOGUE["vertical_catcher"].code, cell=cell,
                           orientation=0).accepted  # fmt: skip
        screen = fits(term.wait_screen(f"2 bob placed vertical_catcher #2 at {cell}", timeout=5))
        told_s = time.monotonic() - t0
        assert told_s < 1.0, f"the log told bob's part {told_s:.2f} s after it was placed"
        if "Layer k=5" not in screen:  # alice's ghost went down, next to her part: look up, the ghost stays
            term.keys("]")
            screen = fits(term.wait_screen("Layer k=5 (looking; ghost at k=4)"))
        row = next(line for line in screen.splitlines() if line.startswith(f"  x{cell[0]:<2}2|"))
        cells = row[len("  x0 2| ") :][: 3 * 8].split()
        assert cells[7 - cell[1]] == "V2", row  # y runs 7..0 left to right

        term.keys("Enter")  # her turn again: a second straight, then a commit off turn is refused
        fits(term.wait_screen("1 alice placed straight #3"))
        term.keys("Enter")
        screen = fits(term.wait_screen("Refused: NOT_YOUR_TURN"))
        result = bob.wait_result(bob.simple(CommandKind.PASS))
        assert result.accepted, result.reason

        term.keys("u", literal=True)  # undo her last straight: the log says so, with its price
        screen = fits(term.wait_screen("1 alice undid straight #3 (−10 L)"))

        term.keys("2", literal=True)  # an elbow in its default orientation
        # Waited for by what the default faces: "Part elbow" shows as soon as the part is selected, before
        # the turns to its default are answered (a frame then showed the unturned elbow, and Esc never
        # brought that back).
        elbow = CATALOGUE["elbow"]
        faces = ghost.directions(elbow, ghost.DEFAULT_ORIENTATIONS["elbow"])
        default = fits(term.wait_screen("Connectors: open: " + ", ".join(keymap.VIEW_WORDS[d] for d in faces)))
        assert "Part elbow" in default
        connectors = next(line for line in default.splitlines() if line.startswith("Connectors:"))
        term.keys("Tab")
        term.keys("ff", literal=True)
        wait_until(lambda: connectors not in term.screen(), what="the elbow to turn")
        term.keys("Escape")
        term.wait_screen(connectors)  # Esc: home, and the elbow's default orientation again

        term.keys("p", literal=True)  # rain; nothing simulates it, so the game ends a draw soon after
        fits(term.wait_screen("GAME OVER", timeout=30))
        fits(term.wait_screen("Q to leave"))  # the same frame, but tmux may show it half written
        t0 = time.monotonic()
        term.keys("q", literal=True)
        wait_until(term.dead, 5, "the client to leave on Q")
        assert time.monotonic() - t0 < 1.0 + 0.2, "Q took more than a second"  # (tmux's own polling: 0.2 s)
    finally:
        if bob is not None:
            bob.close()
        term.close()


def test_the_drains_to_line_says_whose_ground_the_ghosts_water_reaches():

    world = World((8, 8, 6))
    world.place("vertical_catcher", (5, 3, 0), 0, owner=2)  # bob's catcher on his ground
    world.place("elbow", (5, 2, 1), orientation.pointing(CATALOGUE["elbow"], {0: (0, 0, 1), 1: (-1, 0, 0)}), owner=1)
    level = orientation.pointing(CATALOGUE["straight"], {0: (1, 0, 0), 1: (-1, 0, 0)})
    world.place("straight", (4, 2, 1), level, owner=1)
    world.place("elbow", (3, 2, 1), orientation.pointing(CATALOGUE["elbow"], {0: (1, 0, 0), 1: (0, 0, -1)}), owner=1)
    world.place("straight", (3, 2, 0), 0, owner=1)  # alice's pipe home, down onto her ground

    def drains(cell) -> str:
        cursor = Cursor(player=1, part_type=CATALOGUE["vertical_catcher"].code, cell=list(cell), orientation=0)
        screen = _screen(cursor=cursor, world=world, rejection=None)
        screen.state.players[0].zone = Zone(owner=1, min_cell=[0, 0], max_cell=[4, 8])
        screen.state.players[1].zone = Zone(owner=2, min_cell=[4, 0], max_cell=[8, 8])
        body, _ = render(screen, now_s=0.0, width=200)
        return next(line for line in body if line.startswith("Drains to:"))

    # Right over bob's catcher, unlinked: the water falls into bob's catcher and on to bob's ground.
    assert drains((5, 3, 2)) == "Drains to: spills at (5, 3, 1) onto bob's vertical_catcher #1, then bob's ground"
    # Over bob's ground, into alice's pipe (the elbow at (5, 2, 1) takes water from above): her ground.
    assert drains((5, 2, 2)) == "Drains to: your ground (5 parts)"
    # Over free ground with nothing under it: it spills onto the ground it stands over.
    assert drains((6, 6, 3)) == "Drains to: spills at (6, 6, 2) onto bob's ground"


def test_in_rotate_mode_the_screen_says_what_each_rotate_key_would_make_of_the_connectors():

    elbow = DEFAULT_ORIENTATIONS["elbow"]  # arms up and right
    cursor = Cursor(player=1, part_type=CATALOGUE["elbow"].code, cell=[1, 2, 3], orientation=elbow, legal=True)
    body, _ = render(_screen(cursor=cursor, world=World((4, 8, 6))), now_s=0.0, width=200)
    (line,) = [line for line in body if line.startswith("Next turn gives: ")]
    told = dict(item.split(": ") for item in line.removeprefix("Next turn gives: ").split(" | "))
    for key in "fsedrw":
        action = keymap.action_for(key, CursorMode.ROTATE)
        turned = orientation.turn(elbow, action.axis, action.turns)
        words = sorted(keymap.VIEW_WORDS[orientation.rotate(turned, c)] for c in CATALOGUE["elbow"].connectors)
        assert sorted(told[key.upper()].split(", ")) == words, (key, line)
    assert told["R"] != told["W"]  # R and W roll the up arm right and left
    moving, _ = render(_screen(cursor=cursor, world=World((4, 8, 6)), mode=CursorMode.MOVE), 0.0, 200)
    assert not any(line.startswith("Next turn gives") for line in moving)
