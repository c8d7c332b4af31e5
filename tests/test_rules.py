"""The game rules: joining, phases, turns, every rejection code, scoring, serialisation, random games."""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace
from pathlib import Path

import pytest
from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python
from rules_support import K, play_random_game

from catchwater_game.rules.actions import Command, Join, ScoreReport, Tick, action_from_dict, action_to_dict
from catchwater_game.rules.config import ConfigError, GameConfig, RainRule
from catchwater_game.rules.game import STORY_LENGTH, Game
from catchwater_model import orientation as o
from catchwater_model.parts import CATALOGUE
from catchwater_model.world import GHOST_ID, Link, Zone
from catchwater_msgs_py.codes import NO_SEAT, CommandKind, CursorMode, JoinCode, Phase, ResultCode

R = ResultCode
STRAIGHT, ELBOW, TEE, VCATCH = (CATALOGUE[n].code for n in ("straight", "elbow", "tee", "vertical_catcher"))
INTERFACES = Path(__file__).resolve().parents[1] / "catchwater_msgs_py" / "interfaces"


class Table:
    """A game with a seq counter per player, so tests read as a script."""

    def __init__(self, names=("alice", "bob"), spectators=(), **config):
        # The scripts' numbers: a 25 % margin, a 0.05 m³ minimum, no build-turn limit.
        config = {"margin": 0.25, "min_delivered_m3": 0.05, "max_build_turns": 0, "start_delay_s": 0.0, **config}
        self.game = Game(GameConfig(**config))
        self.seq: dict[int, int] = {}
        self.now = 0.0
        self.ids = {}
        for name in names:
            self.ids[name] = self.game.apply(Join(name, False, self.now)).player_id
        for name in spectators:
            self.ids[name] = self.game.apply(Join(name, True, self.now)).player_id

    def command(self, name, kind, **fields):
        pid = self.ids[name]
        seq = self.seq.get(pid, 0) + 1
        c = Command(pid, seq, kind, now=fields.pop("now", self.now), **fields)
        outcome = self.game.apply(c)
        if outcome.accepted:
            self.seq[pid] = seq
        return outcome

    def place(self, name, part, cell, orient=0):
        return self.command(name, K.PLACE, part_type=part, cell=cell, orientation=orient)

    def snapshot(self) -> str:
        return json.dumps(self.game.to_dict(), sort_keys=True)


def _msg_constants(relative: str) -> dict[str, int]:
    text = (INTERFACES / relative).read_text().split("---")[-1 if relative.endswith(".srv") else 0]
    return {m[1]: int(m[2]) for m in re.finditer(r"^u?int\d+\s+([A-Z_]+)\s*=\s*(\d+)", text, re.M)}


def test_enums_mirror_the_interface_files():
    # JoinGame's codes are declared in the request part of the .srv.
    join_codes = {
        m[1]: int(m[2])
        for m in re.finditer(r"^uint8\s+([A-Z_]+)=(\d+)", (INTERFACES / "srv/JoinGame.srv").read_text(), re.M)
    }
    assert {c.name: c.value for c in ResultCode} == _msg_constants("msg/CommandResult.msg")
    assert {c.name: c.value for c in JoinCode} == join_codes
    assert {c.name: c.value for c in CommandKind} == _msg_constants("msg/PlayerCommand.msg")
    assert {f"PHASE_{c.name}": c.value for c in Phase} == _msg_constants("msg/GameState.msg")
    assert {f"MODE_{c.name}": c.value for c in CursorMode} == _msg_constants("msg/Cursor.msg")
    assert _msg_constants("msg/Player.msg") == {"NO_SEAT": NO_SEAT}
    assert {f"TYPE_{p.name.upper()}": p.code for p in CATALOGUE.values()} == _msg_constants("msg/Part.msg")


# --- configuration -------------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"size": (8, 8)}, "size"),
        ({"size": (0, 8, 6)}, "size"),
        ({"min_players": 0}, "min_players"),
        ({"min_players": 3, "max_players": 2}, "min_players"),
        ({"max_players": 2.0}, "max_players"),
        ({"max_players": 9}, "columns of ground"),
        ({"turn_timeout_s": -1.0}, "turn_timeout_s"),
        ({"rain_duration_s": 0}, "rain_duration_s"),
        ({"margin": math.nan}, "margin"),
        ({"undo_penalty_m3": math.inf}, "undo_penalty_m3"),
        ({"min_delivered_m3": 0.0}, "min_delivered_m3"),
        ({"command_rate_per_s": -2}, "command_rate_per_s"),
        ({"command_burst": 0}, "command_burst"),
        ({"rain_rule": "sometimes"}, "rain_rule"),
    ],
)
def test_bad_config_is_refused_naming_the_field(changes, message):
    with pytest.raises(ConfigError, match=message):
        GameConfig(**changes)


def test_the_packaged_game_yaml_holds_exactly_the_config_defaults():
    """One source of rule defaults: a bare game node plays by the rules docs/rules.md and game.yaml state."""

    path = Path(__file__).resolve().parents[1] / "catchwater_game" / "game.yaml"
    ros = parameter_dict_from_yaml_file(str(path), target_nodes=["game"])
    values = {name: parameter_value_to_python(p.value) for name, p in ros.items()}
    rules = {name: value for name, value in values.items() if name in GameConfig().to_dict()}
    assert GameConfig.from_dict(rules) == GameConfig()
    assert rules == GameConfig().to_dict(), "game.yaml lacks a rule parameter or has another value"


def test_config_round_trips_and_refuses_unknown_fields():
    config = GameConfig(size=(6, 5, 4), rain_rule="all", margin=0.5)
    assert config.rain_rule is RainRule.ALL
    assert GameConfig.from_dict(json.loads(json.dumps(config.to_dict()))) == config
    with pytest.raises(ConfigError, match="unknown"):
        GameConfig.from_dict({"gravity": 9.81})


# --- joining and phases ------------------------------------------------------------


def test_joining_gives_ids_seats_and_halves_then_building_starts():
    g = Game(GameConfig(min_players=2, max_players=2))
    a = g.apply(Join("alice", now=0.0))
    assert (a.accepted, a.player_id, a.seat, g.phase) == (True, 1, 0, Phase.LOBBY)
    b = g.apply(Join("bob", now=1.0))
    assert (b.player_id, b.seat) == (2, 1)
    assert g.zones() == [Zone(1, (0, 0), (4, 8)), Zone(2, (4, 0), (8, 8))]
    assert g.phase is Phase.BUILDING and g.current_player == 1 and g.turn == 0
    assert g.turn_deadline == 1.0 + g.config.turn_timeout_s


@pytest.mark.parametrize(
    ("name", "spectator", "code"),
    [
        ("ALICE", False, JoinCode.NAME_TAKEN),
        ("alice", True, JoinCode.NAME_TAKEN),
        ("", False, JoinCode.BAD_NAME),
        ("a" * 33, False, JoinCode.BAD_NAME),
        ("bad name", False, JoinCode.BAD_NAME),
        ("émile", False, JoinCode.BAD_NAME),
        (None, False, JoinCode.BAD_NAME),
        ("carol", False, JoinCode.TABLE_FULL),
    ],
)
def test_join_rejections_change_nothing(name, spectator, code):
    t = Table(names=("alice", "bob"), min_players=2, max_players=2)
    before = t.snapshot()
    outcome = t.game.apply(Join(name, spectator, 1.0))
    assert (outcome.accepted, outcome.code) == (False, code) and outcome.reason
    assert t.snapshot() == before


def test_join_after_start_is_refused_but_spectators_may_watch():
    t = Table(names=("alice", "bob"), min_players=2, max_players=3)
    assert t.game.phase is Phase.BUILDING
    late = t.game.apply(Join("carol", False, 2.0))
    assert late.code is JoinCode.GAME_STARTED
    watcher = t.game.apply(Join("carol", True, 2.0))
    assert watcher.accepted and watcher.seat is None and watcher.zone is None
    assert watcher.player_id == 3 and t.game.seat_order == (1, 2)


def test_a_tick_forgets_the_spectators_it_dismisses_and_never_a_seated_player():
    t = Table(names=("alice", "bob"), spectators=("watcher", "other"))
    story = [told.text for told in t.game.story]
    tick = Tick(1.0, dismissed=(t.ids["watcher"], t.ids["alice"], 99))
    assert action_from_dict(json.loads(json.dumps(action_to_dict(tick)))) == tick  # journaled as it is
    outcome = t.game.apply(tick)
    assert outcome.accepted and "watcher stops watching" in outcome.events
    assert [p.name for p in t.game.players] == ["alice", "bob", "other"]  # a seat is never dismissed
    assert [told.text for told in t.game.story] == story  # the gallery's comings and goings stay out of the story
    again = t.game.apply(Join("watcher", True, 2.0))  # the name is free again; ids are never reused
    assert again.accepted and again.player_id == 5
    assert not t.game.apply(Tick(3.0, dismissed=(t.ids["alice"],))).accepted  # changes nothing


def test_start_delay_waits_for_more_players_unless_the_table_fills():
    g = Game(GameConfig(min_players=2, max_players=3, start_delay_s=10.0))
    g.apply(Join("a", now=0.0))
    g.apply(Join("b", now=1.0))
    assert g.phase is Phase.LOBBY
    assert not g.apply(Tick(10.9)).accepted
    assert g.apply(Tick(11.0)).accepted and g.phase is Phase.BUILDING
    h = Game(GameConfig(min_players=2, max_players=3, start_delay_s=10.0))
    for i, name in enumerate("abc"):
        h.apply(Join(name, now=float(i)))
    assert h.phase is Phase.BUILDING
    assert [z.max_cell[0] - z.min_cell[0] for z in h.zones()] == [2, 3, 3]


def test_the_lobby_waits_from_the_last_join_and_starts_when_all_are_ready():
    g = Game(GameConfig(min_players=2, max_players=4, start_delay_s=20.0))
    a = g.apply(Join("a", now=0.0)).player_id
    g.apply(Join("b", now=5.0))
    assert g.phase is Phase.LOBBY and g.lobby_deadline == 25.0
    g.apply(Join("c", now=15.0))
    assert g.lobby_deadline == 35.0  # counted from the last join: a third person had time to sit down
    assert not g.apply(Tick(34.9)).accepted and g.phase is Phase.LOBBY
    ready = Game.from_dict(g.to_dict())
    for pid, seq in ((1, 1), (2, 1), (3, 1)):
        assert ready.phase is Phase.LOBBY
        assert ready.apply(Command(pid, seq, K.READY, now=16.0)).accepted
    assert ready.phase is Phase.BUILDING and not any(p.ready for p in ready.players)  # rain's ready is fresh
    assert ready.apply(Command(a, 2, K.READY, now=17.0)).code is R.WRONG_PHASE
    assert g.apply(Tick(35.0)).accepted and g.phase is Phase.BUILDING and len(g.seat_order) == 3


def test_all_ready_waits_for_the_expected_players_and_the_delay_rescues_a_missing_one():
    g = Game(GameConfig(min_players=2, max_players=4, start_delay_s=20.0, expected_players=3))
    for k, name in enumerate(("a", "b")):
        pid = g.apply(Join(name, now=float(k))).player_id
        assert g.apply(Command(pid, 1, K.READY, now=float(k))).accepted
    assert g.phase is Phase.LOBBY  # two of the three expected are seated and ready
    assert g.apply(Tick(21.0)).accepted and g.phase is Phase.BUILDING  # the third never came


def test_a_lobby_full_table_starts_at_once_and_spectators_cannot_be_ready():
    t = Table(names=("alice",), spectators=("sam",), min_players=2, max_players=2, start_delay_s=20.0)
    assert t.command("sam", K.READY).code is R.NOT_SEATED
    assert t.command("alice", K.READY).accepted and t.command("alice", K.READY).code is R.RAIN_ALREADY
    assert t.game.apply(Join("bob", now=1.0)).accepted and t.game.phase is Phase.BUILDING


def test_leaving_the_lobby_frees_the_seat_and_redivides_the_ground():
    t = Table(names=("alice", "bob", "carol"), min_players=4, max_players=4)
    assert [z.max_cell[0] for z in t.game.zones()] == [2, 5, 8]
    assert t.command("bob", K.LEAVE).accepted
    assert t.game.seat_order == (1, 3)
    assert [p.seat for p in t.game.players] == [0, 1]
    assert t.game.zones() == [Zone(1, (0, 0), (4, 8)), Zone(3, (4, 0), (8, 8))]
    again = t.game.apply(Join("bob", now=1.0))
    assert again.accepted and again.player_id == 4  # ids are never reused


# --- the rejection table ---------------------------------------------------------


def _building(**config) -> Table:
    t = Table(names=("alice", "bob"), spectators=("sam",), **config)
    assert t.place("alice", STRAIGHT, (1, 1, 0)).accepted
    assert t.place("bob", STRAIGHT, (5, 1, 0)).accepted
    return t  # alice's turn, turn 2


def _raining(**config) -> Table:
    t = _building(**config)
    assert t.command("bob", K.REQUEST_RAIN).accepted
    return t


def _over() -> Table:
    t = _raining()
    assert t.game.apply(ScoreReport(1.0, {1: 0.9, 2: 0.1}, 1.0, rain_over=True)).accepted
    assert t.game.phase is Phase.OVER
    return t


def _left() -> Table:
    t = Table(names=("alice", "bob", "carol"), min_players=3)
    assert t.command("carol", K.LEAVE).accepted
    return t


def _flooded() -> Table:
    t = _building(command_burst=3, command_rate_per_s=1.0)
    for _ in range(2):  # bob's PLACE spent the first of his 3 tokens
        assert t.command("bob", K.TOGGLE_MODE).accepted
    return t


def _timed_out() -> Table:
    t = _building(turn_timeout_s=5.0)
    t.now = 5.0
    return t


def _all_rule_asked() -> Table:
    t = _building(rain_rule="all")
    assert t.command("alice", K.REQUEST_RAIN).accepted
    return t


def _ghost_on_a_part() -> Table:
    t = _building()
    for delta in [(0, 0, -1)] * 5 + [(0, -1, 0)] * 2:
        assert t.command("alice", K.MOVE, delta=delta).accepted
    assert t.game.player(1).cursor.cell == (1, 1, 0)
    return t


def _nothing_placed() -> Table:
    return Table(names=("alice", "bob"))


def _lobby() -> Table:
    return Table(names=("alice",), min_players=2)


REJECTIONS = [
    # (state, player, kind, fields, code)
    (_building, 99, K.MOVE, {"delta": (1, 0, 0)}, R.UNKNOWN_PLAYER),
    (_building, "1", K.MOVE, {"delta": (1, 0, 0)}, R.UNKNOWN_PLAYER),
    (_building, "bob", K.COMMIT, {}, R.NOT_YOUR_TURN),
    (_building, "bob", K.PLACE, {"part_type": TEE, "cell": (6, 6, 0)}, R.NOT_YOUR_TURN),
    (_building, "bob", K.UNDO, {}, R.NOT_YOUR_TURN),
    (_timed_out, "alice", K.PLACE, {"part_type": TEE, "cell": (2, 2, 0)}, R.NOT_YOUR_TURN),
    (_over, "alice", K.PLACE, {"part_type": TEE, "cell": (2, 2, 0)}, R.GAME_OVER),
    (_over, "bob", K.MOVE, {"delta": (1, 0, 0)}, R.GAME_OVER),
    (_building, "alice", K.PLACE, {"part_type": TEE, "cell": (5, 1, 0)}, R.OCCUPIED),
    (_ghost_on_a_part, "alice", K.COMMIT, {}, R.OCCUPIED),
    (_building, "alice", K.PLACE, {"part_type": TEE, "cell": (8, 0, 0)}, R.OUT_OF_BOUNDS),
    (_building, "alice", K.PLACE, {"part_type": TEE, "cell": (0, 0, -1)}, R.OUT_OF_BOUNDS),
    (_building, "alice", K.MOVE, {"delta": (0, 0, 1)}, R.OUT_OF_BOUNDS),
    (_building, "alice", K.PLACE, {"part_type": 0, "cell": (2, 2, 0)}, R.UNKNOWN_PART),
    (_building, "alice", K.PLACE, {"part_type": 99, "cell": (2, 2, 0)}, R.UNKNOWN_PART),
    (_building, "bob", K.SELECT_PART, {"part_type": 42}, R.UNKNOWN_PART),
    (_building, "alice", K.PLACE, {"part_type": TEE, "cell": (2, 2, 0), "orientation": 24}, R.INVALID_ORIENTATION),
    (_building, "alice", K.PLACE, {"part_type": TEE, "cell": (2, 2, 0), "orientation": -1}, R.INVALID_ORIENTATION),
    (_building, "alice", K.PLACE, {"part_type": TEE, "cell": (2, 2, 0), "orientation": 3.0}, R.INVALID_ORIENTATION),
    (
        _building,
        "alice",
        K.PLACE,
        {"part_type": TEE, "cell": (2, 2, 0), "orientation": (math.nan, 0, 0, 1)},
        R.INVALID_ORIENTATION,
    ),
    (
        _building,
        "alice",
        K.PLACE,
        {"part_type": TEE, "cell": (2, 2, 0), "orientation": (0, 0, 0, 2)},
        R.INVALID_ORIENTATION,
    ),
    (
        _building,
        "alice",
        K.PLACE,
        {"part_type": TEE, "cell": (2, 2, 0), "orientation": (0, 0, 0.3826834, 0.9238795)},
        R.INVALID_ORIENTATION,
    ),
    (
        _building,
        "alice",
        K.PLACE,
        {"part_type": TEE, "cell": (2, 2, 0), "orientation": (0, 0, 1)},
        R.INVALID_ORIENTATION,
    ),
    (_building, "alice", K.PLACE, {"part_type": TEE, "cell": (2, 2, 0), "orientation": "up"}, R.INVALID_ORIENTATION),
    (_building, "alice", K.MOVE, {"seq": 1, "delta": (1, 0, 0)}, R.STALE_SEQ),
    (_building, "alice", K.MOVE, {"seq": 0, "delta": (1, 0, 0)}, R.STALE_SEQ),
    (_building, "alice", K.MOVE, {"seq": -1, "delta": (1, 0, 0)}, R.MALFORMED),
    (_building, "alice", K.MOVE, {"seq": 2**64, "delta": (1, 0, 0)}, R.MALFORMED),
    (_building, "alice", K.MOVE, {"seq": "9", "delta": (1, 0, 0)}, R.MALFORMED),
    (_building, "alice", K.MOVE, {"delta": (1, 1, 0)}, R.MALFORMED),
    (_building, "alice", K.MOVE, {"delta": (2, 0, 0)}, R.MALFORMED),
    (_building, "alice", K.MOVE, {"delta": (0, 0, 0)}, R.MALFORMED),
    (_building, "alice", K.MOVE, {"delta": (1, 0)}, R.MALFORMED),
    (_building, "alice", K.MOVE, {"delta": (1.0, 0, 0)}, R.MALFORMED),
    (_building, "alice", K.ROTATE, {"axis": 3, "turns": 1}, R.MALFORMED),
    (_building, "alice", K.ROTATE, {"axis": 0, "turns": 2}, R.MALFORMED),
    (_building, "alice", K.ROTATE, {"axis": 0, "turns": 0}, R.MALFORMED),
    (_building, "alice", K.ROTATE, {"axis": True, "turns": 1}, R.MALFORMED),
    (_building, "alice", 0, {}, R.MALFORMED),
    (_building, "alice", 13, {}, R.MALFORMED),
    (_building, "alice", K.READY, {}, R.WRONG_PHASE),
    (_building, "alice", K.PLACE, {"part_type": TEE, "cell": (1, 2)}, R.MALFORMED),
    (_nothing_placed, "alice", K.UNDO, {}, R.NOTHING_TO_UNDO),
    (_raining, "alice", K.REQUEST_RAIN, {}, R.RAIN_ALREADY),
    (_all_rule_asked, "alice", K.REQUEST_RAIN, {}, R.RAIN_ALREADY),
    (_flooded, "bob", K.TOGGLE_MODE, {}, R.RATE_LIMITED),
    (_lobby, "alice", K.MOVE, {"delta": (1, 0, 0)}, R.WRONG_PHASE),
    (_lobby, "alice", K.PLACE, {"part_type": TEE, "cell": (2, 2, 0)}, R.WRONG_PHASE),
    (_lobby, "alice", K.REQUEST_RAIN, {}, R.WRONG_PHASE),
    (_building, "sam", K.MOVE, {"delta": (1, 0, 0)}, R.NOT_SEATED),
    (_building, "sam", K.REQUEST_RAIN, {}, R.NOT_SEATED),
    (_left, "carol", K.MOVE, {"delta": (1, 0, 0)}, R.NOT_SEATED),
    (_left, "carol", K.LEAVE, {}, R.NOT_SEATED),
]


@pytest.mark.parametrize(("state", "who", "kind", "fields", "code"), REJECTIONS)
def test_every_rejection_has_its_code_and_changes_nothing(state, who, kind, fields, code):
    t = state()
    pid = t.ids.get(who, who)
    fields = dict(fields)
    seq = fields.pop("seq", t.seq.get(pid, 0) + 1)
    before = t.snapshot()
    revision = t.game.world_revision
    outcome = t.game.apply(Command(pid, seq, kind, now=t.now, **fields))
    assert (outcome.accepted, outcome.code) == (False, code), outcome.reason
    assert outcome.reason and outcome.world_revision == revision and outcome.part_id == 0
    assert t.snapshot() == before


def test_every_rejection_code_is_covered():
    covered = {case[-1] for case in REJECTIONS}
    assert covered == set(ResultCode) - {ResultCode.OK, ResultCode.BAD_MAC}  # BAD_MAC is the node's


def test_a_flooding_player_is_served_again_as_tokens_refill():
    t = _flooded()
    assert t.command("bob", K.TOGGLE_MODE, now=0.5).code is R.RATE_LIMITED
    assert t.command("bob", K.TOGGLE_MODE, now=1.0).accepted
    assert t.command("bob", K.TOGGLE_MODE, now=1.0).code is R.RATE_LIMITED


def test_a_bad_clock_from_the_node_raises():
    t = _building()
    with pytest.raises(ValueError, match="now"):
        t.game.apply(Command(1, 9, K.TOGGLE_MODE, now=math.nan))
    with pytest.raises(ValueError, match="now"):
        t.game.apply(Tick(math.inf))
    with pytest.raises(TypeError):
        t.game.apply("COMMIT")


# --- turns and building ------------------------------------------------------------


def test_turns_go_by_seat_one_part_each():
    t = Table(names=("alice", "bob", "carol"), min_players=3)
    order = []
    for k in range(6):
        current = t.game.current_player
        order.append(current)
        name = next(n for n, i in t.ids.items() if i == current)
        outcome = t.place(name, STRAIGHT, (k, 0, 0))
        assert outcome.accepted and outcome.part_id == k + 1 and outcome.world_revision == k + 1
        assert t.place(name, STRAIGHT, (k, 1, 0)).code is R.NOT_YOUR_TURN
    assert order == [1, 2, 3, 1, 2, 3] and t.game.turn == 6


def test_a_silent_turn_times_out():
    t = _building(turn_timeout_s=5.0)
    assert t.game.current_player == 1 and t.game.turn_deadline == 5.0
    assert not t.game.apply(Tick(4.99)).accepted
    passed = t.game.apply(Tick(5.0))
    assert passed.accepted and t.game.current_player == 2 and t.game.turn == 3
    assert t.game.turn_deadline == 10.0


def test_an_away_players_turn_passes_at_once_and_they_play_on_when_back():
    t = _building(turn_timeout_s=30.0)  # alice (1) to play
    t.now = 2.0
    noted = t.game.apply(Tick(2.0, away=(2,)))  # bob away, but it is alice's turn: only told
    assert noted.events == ("bob is away",) and t.game.current_player == 1
    assert not t.game.apply(Tick(2.5, away=(2,))).accepted  # nothing new
    passed = t.game.apply(Tick(2.0, away=(1,)))
    assert passed.accepted and "alice is away" in passed.events[0]
    assert passed.events[-2:] == ("alice is away", "bob is back")
    assert t.game.current_player == 2 and t.game.player(1).active and t.game.player(1).seat == 0
    assert t.place("bob", STRAIGHT, (5, 2, 0)).accepted
    assert t.game.current_player == 1 and t.place("alice", STRAIGHT, (1, 2, 0)).accepted  # back: same seat


def test_when_every_player_is_away_the_turn_waits_out_its_timeout():
    t = _building(turn_timeout_s=5.0)
    assert t.game.apply(Tick(1.0, away=(1, 2))).events == ("alice is away", "bob is away")
    assert t.game.current_player == 1  # nobody present to pass the turn to
    assert t.game.apply(Tick(5.0, away=(1, 2))).events[0] == "alice's turn timed out"


def test_a_replayed_away_tick_passes_the_same_turn():
    t = _building(turn_timeout_s=30.0)
    tick = action_from_dict(json.loads(json.dumps(action_to_dict(Tick(3.0, away=(1,))))))
    assert tick == Tick(3.0, away=(1,))
    assert t.game.apply(tick).accepted and t.game.current_player == 2


def test_no_timeout_when_configured_off():
    t = _building(turn_timeout_s=0.0)
    assert t.game.turn_deadline is None and not t.game.apply(Tick(1e6)).accepted


def test_leaving_on_ones_turn_passes_it_and_the_last_leaver_ends_the_game():
    t = Table(names=("alice", "bob", "carol"), min_players=3)
    assert t.command("alice", K.LEAVE).accepted
    assert t.game.current_player == 2 and not t.game.player(1).active
    assert t.game.player(1).zone == Zone(1, (0, 0), (2, 8))  # keeps the zone
    assert t.command("carol", K.LEAVE).accepted
    assert t.game.current_player == 2
    assert t.place("bob", STRAIGHT, (0, 0, 0)).accepted
    assert t.game.current_player == 2  # the only one left
    assert t.command("bob", K.LEAVE).accepted
    assert t.game.phase is Phase.OVER and t.game.draw and t.game.winner == 0


def test_undo_takes_back_ones_own_latest_part_for_a_penalty():
    t = Table(names=("alice", "bob"), undo_penalty_m3=0.1)
    a1 = t.place("alice", VCATCH, (1, 1, 1)).part_id
    b1 = t.place("bob", STRAIGHT, (1, 1, 0)).part_id  # links under alice's catcher
    assert t.game.world.links() == [Link(a1, 0, b1, 0)]
    a2 = t.place("alice", STRAIGHT, (2, 2, 2)).part_id
    t.place("bob", STRAIGHT, (6, 6, 0))
    revision = t.game.world_revision
    undone = t.command("alice", K.UNDO)
    assert undone.accepted and undone.part_id == a2 and undone.world_revision == revision + 1
    assert t.game.current_player == 1  # undo does not end the turn
    undone = t.command("alice", K.UNDO)
    assert undone.part_id == a1 and t.game.world.links() == []
    assert b1 in t.game.world.parts and t.game.player(1).undos == 2
    assert t.command("alice", K.UNDO).code is R.NOTHING_TO_UNDO
    assert t.place("alice", STRAIGHT, (3, 3, 3)).part_id == 5  # ids are not reused
    [alice, bob] = t.game.standings({1: 0.5, 2: 0.5}, delivered=1.0)
    assert alice.penalty == pytest.approx(0.2) and alice.score == pytest.approx(0.3) and bob.score == 0.5


def test_the_story_tells_who_did_what_to_which_part_newest_last_and_a_clone_tells_the_same():

    t = Table(names=("alice", "bob"), undo_penalty_m3=0.01)
    a1 = t.place("alice", VCATCH, (1, 1, 1)).part_id
    assert not t.place("alice", STRAIGHT, (2, 2, 2)).accepted  # refused: not her turn, nothing told
    b1 = t.place("bob", STRAIGHT, (5, 1, 0)).part_id
    assert t.command("alice", K.UNDO).accepted
    assert t.command("alice", K.PASS).accepted
    told = [(e.player, e.part, e.text) for e in t.game.story]
    assert told[-4:] == [
        (1, a1, f"alice placed vertical_catcher #{a1} at (1, 1, 1)"),
        (2, b1, f"bob placed straight #{b1} at (5, 1, 0)"),
        (1, a1, f"alice undid vertical_catcher #{a1} (−10 L)"),
        (1, 0, "alice passed"),
    ]
    assert not any(text.endswith("'s turn") and not text.startswith("building") for _, _, text in told)
    indices = [e.index for e in t.game.story]
    assert indices == list(range(indices[0], indices[0] + len(indices)))
    assert t.game.clone().story == t.game.story
    for n in range(STORY_LENGTH):  # bob's turn first: each places a straight in their own strip
        who, x = ("bob", 4 + n % 4) if n % 2 == 0 else ("alice", n % 4)
        assert t.place(who, STRAIGHT, (x, n // 4 + 2, 3)).accepted
    assert len(t.game.story) == STORY_LENGTH and t.game.story[-1].index == indices[-1] + STORY_LENGTH
    assert t.game.story[-1].text.startswith("alice placed straight")


def test_cursor_commands_drive_the_ghost_and_commit_places_it():
    t = Table(names=("alice", "bob"))
    home = t.game.player(1).cursor
    assert home == replace(home, part_type=STRAIGHT, cell=(1, 3, 5), orientation=0, mode=CursorMode.MOVE)
    assert t.command("alice", K.SELECT_PART, part_type=ELBOW).accepted
    assert t.command("alice", K.TOGGLE_MODE).accepted
    assert t.game.player(1).cursor.mode is CursorMode.ROTATE
    assert t.command("alice", K.ROTATE, axis=1, turns=1).accepted
    assert t.command("alice", K.ROTATE, axis=1, turns=1).accepted
    assert t.game.player(1).cursor.orientation == o.quarter_turn(1, 2)
    assert t.command("bob", K.MOVE, delta=(0, 0, -1)).accepted  # off-turn preparation is fine
    for _ in range(5):
        assert t.command("alice", K.MOVE, delta=(0, 0, -1)).accepted
    committed = t.command("alice", K.COMMIT)
    part = t.game.world.parts[committed.part_id]
    assert (part.type.name, part.cell, part.orientation, part.owner) == ("elbow", (1, 3, 0), o.quarter_turn(1, 2), 1)
    assert part.directions == ((0, 0, -1), (-1, 0, 0))
    assert t.command("alice", K.CANCEL).accepted
    assert t.game.player(1).cursor == replace(home, part_type=ELBOW)


def test_cursor_views_show_legality_and_would_be_links():
    t = Table(names=("alice", "bob"))
    catcher = t.place("alice", VCATCH, (5, 3, 5)).part_id  # on bob's ghost's home cell
    views = {v.player: v for v in t.game.cursors()}
    assert views[1].legal is False and "bob" in views[1].reason
    assert views[2].cell == (5, 3, 5) and views[2].reason and not views[2].legal  # ghost sits on the catcher
    assert t.command("bob", K.MOVE, delta=(0, 0, -1)).accepted
    view = {v.player: v for v in t.game.cursors()}[2]
    assert view.legal and view.links == (Link(GHOST_ID, 0, catcher, 0),)
    assert t.game.check_commit(2).ok and not t.game.check_commit(1).ok and not t.game.check_commit(42).ok


def test_a_game_that_is_over_shows_no_ghosts():
    t = _raining()
    assert [v.player for v in t.game.cursors()] == [1, 2]  # building goes on in the rain: ghosts shown
    assert t.game.apply(ScoreReport(1.0, {1: 0.9, 2: 0.1}, 1.0, rain_over=True)).accepted
    assert t.game.phase is Phase.OVER and t.game.cursors() == []


def test_rain_rule_any_and_all():
    t = _building()
    assert t.command("bob", K.REQUEST_RAIN).accepted and t.game.raining
    assert t.game.rain_ends_at == 0.0 + t.game.config.rain_duration_s
    assert t.place("alice", TEE, (2, 2, 2)).accepted  # building goes on in the rain
    t = _building(rain_rule="all")
    assert t.command("bob", K.REQUEST_RAIN).accepted and t.game.phase is Phase.BUILDING
    assert t.command("alice", K.REQUEST_RAIN).accepted and t.game.phase is Phase.RAINING
    t = Table(names=("a", "b", "c"), min_players=3, rain_rule="all")
    t.command("a", K.REQUEST_RAIN)
    t.command("b", K.REQUEST_RAIN)
    assert t.game.phase is Phase.BUILDING
    assert t.command("c", K.LEAVE).accepted and t.game.phase is Phase.RAINING  # all who remain are ready


# --- the end of building -----------------------------------------------------------------


def test_pass_ends_the_turn_without_a_part_and_only_on_ones_turn():
    t = _building()
    revision = t.game.world_revision
    assert t.command("bob", K.PASS).code is R.NOT_YOUR_TURN
    passed = t.command("alice", K.PASS)
    assert passed.accepted and t.game.current_player == t.ids["bob"] and t.game.world_revision == revision
    assert "alice passed" in passed.events
    assert t.command("sam", K.PASS).code is R.NOT_SEATED


def test_a_whole_round_without_a_part_starts_the_rain():
    t = Table(names=("alice", "bob", "carol"), min_players=3, turn_timeout_s=10.0)
    assert t.command("alice", K.PASS).accepted
    assert t.place("bob", STRAIGHT, (3, 0, 0)).accepted  # a part: the round starts again
    assert t.command("carol", K.PASS).accepted
    assert t.command("alice", K.PASS).accepted
    assert t.game.phase is Phase.BUILDING
    # bob's turn times out: carol, alice and bob have now each let a turn go by.
    outcome = t.game.apply(Tick(10.0))
    assert outcome.accepted and t.game.phase is Phase.RAINING and t.game.rain_ends_at == 10.0 + 60.0
    assert any("a whole round passed" in e for e in outcome.events)


def test_away_turns_and_time_outs_count_as_passes():
    t = Table(names=("alice", "bob"), turn_timeout_s=5.0)
    assert t.game.apply(Tick(5.0)).accepted and t.game.phase is Phase.BUILDING  # alice timed out
    assert t.game.apply(Tick(5.1, away=(t.ids["bob"],))).accepted  # bob away: his turn passes
    assert t.game.phase is Phase.RAINING


def test_the_rain_starts_after_max_build_turns():
    t = Table(names=("alice", "bob"), max_build_turns=3)
    assert t.place("alice", STRAIGHT, (0, 0, 0)).accepted
    assert t.place("bob", STRAIGHT, (7, 0, 0)).accepted
    assert t.game.phase is Phase.BUILDING
    outcome = t.place("alice", STRAIGHT, (1, 0, 0))
    assert outcome.accepted and t.game.phase is Phase.RAINING
    assert any("3 building turns" in e for e in outcome.events)
    assert t.place("bob", STRAIGHT, (6, 0, 0)).accepted  # building goes on in the rain


def test_a_game_of_passes_ends_once_the_tally_comes():
    t = Table(names=("alice", "bob"))
    t.command("alice", K.PASS)
    t.command("bob", K.PASS)
    assert t.game.phase is Phase.RAINING
    assert t.game.apply(ScoreReport(70.0, {1: 0.5, 2: 0.5}, 1.0, rain_over=True)).accepted
    assert t.game.phase is Phase.OVER and t.game.draw


# --- scoring -------------------------------------------------------------------------
# Two players on 8 x 8: each zone is half the ground, so with 1.0 m³ delivered the
# fair share is 0.5 m³ each and a 25 % margin needs a score above 0.625 m³.


@pytest.mark.parametrize(
    ("volumes", "delivered", "winner"),
    [
        ({1: 0.63, 2: 0.37}, 1.0, 1),
        ({1: 0.30, 2: 0.70}, 1.0, 2),
        ({1: 0.62, 2: 0.38}, 1.0, 0),
        ({1: 0.5, 2: 0.5}, 1.0, 0),
        ({1: 0.04}, 0.04, 0),  # all to alice, but under the 0.05 m³ minimum
        ({1: 0.05}, 0.05, 1),
    ],
)
def test_win_needs_fair_share_plus_margin_and_the_minimum(volumes, delivered, winner):
    t = _raining()
    outcome = t.game.apply(ScoreReport(10.0, volumes, delivered, rain_over=True))
    assert outcome.accepted and t.game.phase is Phase.OVER
    assert t.game.winner == winner and t.game.draw == (winner == 0)
    if winner:
        assert t.game.result.startswith(("alice", "bob"))


@pytest.mark.parametrize("rain_over", [False, None])
def test_no_lead_before_the_tally_ends_the_game(rain_over):
    """Scores during the rain, however lopsided, change nothing: the verdict is the tally's (docs/rules.md)."""
    t = _raining(rain_duration_s=60.0)
    before = t.snapshot()
    for now in (5.0, 30.0, 59.9):
        assert not t.game.apply(ScoreReport(now, {1: 0.99, 2: 0.0}, 1.0, rain_over=rain_over)).accepted
    assert t.snapshot() == before and t.game.phase is Phase.RAINING


def test_the_early_leader_who_loses_the_tally_loses_the_game():
    t = _raining(rain_duration_s=60.0)
    assert not t.game.apply(ScoreReport(10.0, {1: 0.8, 2: 0.2}, 1.0, rain_over=False)).accepted
    assert t.game.apply(ScoreReport(62.0, {1: 3.0, 2: 7.0}, 10.0, rain_over=True, sim_time=66.5)).accepted
    assert t.game.winner == t.ids["bob"] and t.game.decided_sim_time == 66.5


def test_fair_share_follows_zone_area_with_three_players():
    # Three players on 8 columns: 2, 3 and 3 columns, so 16/64, 24/64, 24/64 of the ground.
    t = Table(names=("a", "b", "c"), min_players=3)
    fair = [s.fair_share for s in t.game.standings({}, delivered=1.6)]
    assert fair == pytest.approx([0.4, 0.6, 0.6])
    t.command("a", K.REQUEST_RAIN)
    # a needs more than 0.4 × 1.25 = 0.5 m³.
    a_wins = t.game.clone()
    assert t.game.apply(ScoreReport(1.0, {1: 0.5, 2: 0.55, 3: 0.55}, 1.6, rain_over=True)).accepted and t.game.draw
    assert a_wins.apply(ScoreReport(1.0, {1: 0.51, 2: 0.55, 3: 0.54}, 1.6, rain_over=True)).accepted
    assert a_wins.winner == 1


def test_an_undo_penalty_can_cost_the_win():
    t = Table(names=("alice", "bob"), undo_penalty_m3=0.02)
    t.place("alice", STRAIGHT, (0, 0, 0))
    t.place("bob", STRAIGHT, (7, 0, 0))
    t.command("alice", K.UNDO)
    t.command("alice", K.REQUEST_RAIN)
    wins = t.game.clone()
    assert t.game.apply(ScoreReport(1.0, {1: 0.64, 2: 0.36}, 1.0, rain_over=True)).accepted  # 0.62 < 0.625
    assert t.game.draw
    assert wins.apply(ScoreReport(1.0, {1: 0.65, 2: 0.35}, 1.0, rain_over=True)).accepted and wins.winner == 1


def test_at_the_end_of_the_rain_no_winner_is_a_draw():
    t = _raining(rain_duration_s=60.0)
    assert not t.game.apply(ScoreReport(59.9, {1: 0.6, 2: 0.4}, 1.0)).accepted
    ended = t.game.apply(ScoreReport(60.0, {1: 0.6, 2: 0.4}, 1.0))
    assert ended.accepted and t.game.draw and t.game.winner == 0 and "25%" in t.game.result


def test_no_scores_after_the_rain_ends_in_a_draw():
    t = _raining(rain_duration_s=60.0, score_wait_s=5.0, turn_timeout_s=0.0)
    assert not t.game.apply(Tick(64.9)).accepted
    assert t.game.apply(Tick(65.0)).accepted and t.game.draw and "no scores" in t.game.result


def test_a_simulation_still_reporting_after_the_rain_time_is_waited_for():
    """Slower than real time, the simulation's rain ends after the game's: while its Scores come, the game waits
    for its word that the rain is over, however late; it draws only once the simulation falls silent."""
    t = _raining(rain_duration_s=60.0, score_wait_s=5.0, turn_timeout_s=0.0)
    for now in (65.0, 100.0, 400.0):
        assert not t.game.apply(Tick(now, sim_reporting=True)).accepted and t.game.phase is Phase.RAINING
        assert not t.game.apply(ScoreReport(now, {1: 0.5, 2: 0.5}, 1.0, rain_over=False)).accepted
    ended = t.game.apply(ScoreReport(401.0, {1: 0.5, 2: 0.5}, 1.0, rain_over=True))
    assert ended.accepted and t.game.draw and "nobody beat their fair share" in t.game.result

    silent = _raining(rain_duration_s=60.0, score_wait_s=5.0, turn_timeout_s=0.0)
    assert not silent.game.apply(Tick(100.0, sim_reporting=True)).accepted
    assert silent.game.apply(Tick(100.1)).accepted and silent.game.draw and "no scores" in silent.game.result


def test_a_tick_journalled_before_sim_reporting_existed_reads_as_silent():
    body = action_to_dict(Tick(65.0, (2,)))
    del body["sim_reporting"]
    assert action_from_dict(body) == Tick(65.0, (2,), sim_reporting=False)


@pytest.mark.parametrize(
    ("volumes", "delivered", "code"),
    [
        ({1: math.nan}, 1.0, R.MALFORMED),
        ({1: -0.1}, 1.0, R.MALFORMED),
        ({1: 2.0}, 1.0, R.MALFORMED),
        ({3: 0.1}, 1.0, R.MALFORMED),  # sam is a spectator
        ({42: 0.1}, 1.0, R.MALFORMED),
        ({1: 0.1}, math.inf, R.MALFORMED),
        ([(1, 0.1)], 1.0, R.MALFORMED),
    ],
)
def test_bad_score_reports_change_nothing(volumes, delivered, code):
    t = _raining()
    before = t.snapshot()
    outcome = t.game.apply(ScoreReport(1.0, volumes, delivered))
    assert (outcome.accepted, outcome.code) == (False, code) and outcome.reason
    assert t.snapshot() == before


def test_scores_before_the_rain_are_ignored():
    t = _building()
    outcome = t.game.apply(ScoreReport(1.0, {1: 1.0}, 1.0))
    assert outcome.code is R.WRONG_PHASE and t.game.phase is Phase.BUILDING


# --- serialisation -------------------------------------------------------------------


def test_state_round_trips_through_json_and_behaves_the_same():
    t = _building(rain_rule="all", turn_timeout_s=7.0)
    t.command("bob", K.SELECT_PART, part_type=TEE)
    t.command("bob", K.ROTATE, axis=2, turns=-1)
    t.command("bob", K.TOGGLE_MODE)
    t.command("bob", K.REQUEST_RAIN)
    t.place("alice", ELBOW, (1, 1, 1), o.quarter_turn(0))
    t.command("sam", K.LEAVE)
    copy = Game.from_dict(json.loads(json.dumps(t.game.to_dict())))
    assert copy == t.game and copy.to_dict() == t.game.to_dict()
    assert copy.world.links() == t.game.world.links()
    for action in [Command(2, 99, K.COMMIT, now=1.0), Tick(20.0), Command(1, 99, K.UNDO, now=21.0)]:
        assert copy.apply(action) == t.game.apply(action)
    assert copy == t.game
    assert t.game.clone() == t.game and t.game.clone() is not t.game


def test_actions_round_trip():
    actions = [
        Join("alice", True, 1.5),
        Command(1, 7, K.PLACE, now=2.0, part_type=TEE, cell=(1, 2, 3), orientation=(0.0, 0.0, 0.0, 1.0)),
        Command(1, 8, K.MOVE, now=2.5, delta=(0, -1, 0)),
        Tick(3.0),
        ScoreReport(4.0, {1: 0.25, 2: 0.5}, 1.0),
    ]
    for a in actions:
        assert action_from_dict(json.loads(json.dumps(action_to_dict(a)))) == a
    with pytest.raises(ValueError):
        action_from_dict({"type": "teleport"})


def test_a_damaged_state_is_refused():
    data = _building().game.to_dict()
    with pytest.raises(ValueError):
        Game.from_dict(dict(data, format=99))
    with pytest.raises(ValueError):
        Game.from_dict({k: v for k, v in data.items() if k != "players"})


# --- random games to the end (open_spiel style) -----------------------------------


@pytest.mark.parametrize("seed", range(30))
def test_random_games_keep_the_invariants_and_replay_exactly(seed):
    game, accepted = play_random_game(seed)
    replayed = Game(game.config)
    for action in accepted:
        assert replayed.apply(action).accepted
    assert replayed == game
    assert Game.from_dict(json.loads(json.dumps(game.to_dict()))) == game


def test_the_simulations_rain_over_decides_the_end_not_the_wall_clock():
    # A slow simulation: the wall-clock rain time has long passed, but it has not finished its rain.
    t = _raining(rain_duration_s=60.0)
    even = {1: 0.5, 2: 0.5}
    assert not t.game.apply(ScoreReport(1000.0, even, 1.0, rain_over=False)).accepted
    assert t.game.phase is Phase.RAINING
    # A fast one says its rain is over before the game's clock does: the verdict comes at once.
    assert t.game.apply(ScoreReport(2.0, even, 1.0, rain_over=True)).accepted
    assert t.game.phase is Phase.OVER and t.game.draw


def test_a_score_report_round_trips_with_its_rain_over_flag():
    report = ScoreReport(3.0, {1: 0.25}, 0.5, rain_over=True)
    assert action_from_dict(action_to_dict(report)) == report
    old_row = {k: v for k, v in action_to_dict(report).items() if k != "rain_over"}
    assert action_from_dict(old_row).rain_over is None
