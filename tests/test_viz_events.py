"""The event log's lines come from what changed, once each, with the server's reasons."""

from __future__ import annotations

from catchwater_msgs.msg import CommandResult, GameState, Part, Player, World

from viz.events import INFO, WARN, EventTracker


def _state(phase=GameState.PHASE_LOBBY, players=(), **kw):
    return GameState(phase=phase, players=[Player(id=i, name=n, seat=s, active=a) for i, n, s, a in players], **kw)


ADA = (1, "ada", 0, True)
BO = (2, "bo", 1, True)


def test_joins_leaves_phases_and_rain_are_announced_once():
    t = EventTracker()
    assert [e.text for e in t.game_state(_state(players=[ADA]))] == ["ada joined at seat 0"]
    assert t.game_state(_state(players=[ADA])) == []  # latched repeat
    texts = [e.text for e in t.game_state(_state(GameState.PHASE_BUILDING, [ADA, BO], current_player=1, turn=1))]
    assert texts == ["bo joined at seat 1", "building started", "turn 1: ada to play"]
    texts = [
        e.text
        for e in t.game_state(
            _state(GameState.PHASE_RAINING, [ADA, (2, "bo", 1, False)], current_player=1, turn=1, raining=True)
        )
    ]
    assert texts == ["bo left", "rain started"]
    assert [e.text for e in t.game_state(_state(GameState.PHASE_RAINING, [ADA], raining=False))] == ["rain stopped"]


def test_the_winner_is_announced_once():
    t = EventTracker()
    t.game_state(_state(GameState.PHASE_RAINING, [ADA, BO]))
    over = _state(GameState.PHASE_OVER, [ADA, BO], winner=2, result="bo collected 40 % above fair share")
    # The headline: the table does not wrap, and the panel shows the result line.
    assert [e.text for e in t.game_state(over)] == ["bo wins"]
    assert t.game_state(over) == []
    draw = EventTracker()
    assert [e.text for e in draw.game_state(_state(GameState.PHASE_OVER, [ADA], draw=True))][-1] == "the game is a draw"


def test_placements_and_removals_name_the_owner_part_and_cell():
    t = EventTracker()
    t.game_state(_state(players=[ADA, BO]))
    world = World(parts=[Part(id=4, type=2, cell=[1, 2, 3], owner=2)])
    assert [(e.level, e.text) for e in t.world(world)] == [(INFO, "bo placed elbow #4 at (1, 2, 3)")]
    assert t.world(world) == []
    assert [e.text for e in t.world(World())] == ["elbow #4 at (1, 2, 3) removed (was bo's)"]


def test_a_rejection_carries_its_reason_and_code_and_acceptances_are_silent():
    t = EventTracker()
    t.game_state(_state(players=[ADA]))
    reject = CommandResult(player=1, kind=5, accepted=False, code=CommandResult.OCCUPIED, reason="cell taken")
    (event,) = t.command_result(reject)
    assert event.level == WARN and event.text == "ada's COMMIT rejected (OCCUPIED): cell taken"
    assert t.command_result(CommandResult(player=1, kind=5, accepted=True)) == []
    (odd,) = t.command_result(CommandResult(player=9, kind=200, accepted=False, code=250))
    assert odd.text == "player 9's code 200 rejected (code 250): no reason given"
