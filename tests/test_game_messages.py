"""The game's outgoing messages (catchwater_game.server.messages) carry the rules' state whole: what the sim
reads back from a World is the game's world, and a GameState differs exactly when the state does."""

from __future__ import annotations

import pytest
from rules_support import play_random_game

from catchwater_game.rules.actions import Join
from catchwater_game.rules.config import GameConfig
from catchwater_game.rules.game import Game
from catchwater_game.server import messages
from catchwater_msgs_py.codes import NO_SEAT
from catchwater_sim.messages import world_spec


@pytest.mark.parametrize("seed", range(3))
def test_the_sim_reads_the_games_world_back_from_the_world_message(seed):
    game, _ = play_random_game(seed)
    msg = messages.world(game, game.config.size, 1.0)
    spec = world_spec(msg)
    assert spec.revision == game.world_revision
    assert set(spec.parts) == set(game.world.parts.values())
    assert sorted(spec.links) == sorted(game.world.links())
    assert list(spec.zones) == list(game.zones())


def test_a_game_state_differs_exactly_when_the_lobby_changes():
    game = Game(GameConfig(min_players=3, max_players=4))
    game.apply(Join("ada", False, 0.0))
    before = messages.game_state(game)
    assert messages.game_state(game) == before, "the same state builds the same message"
    game.apply(Join("bo", False, 1.0))  # the ground is re-divided: ada's zone shrinks
    after = messages.game_state(game)
    assert after != before
    assert [p.name for p in after.players] == ["ada", "bo"]
    assert after.players[0].zone != before.players[0].zone


def test_a_spectator_shows_no_seat_and_no_ground():
    game = Game(GameConfig())
    game.apply(Join("watcher", True, 0.0))
    (player,) = messages.game_state(game).players
    assert player.seat == NO_SEAT
    assert (player.zone.owner, list(player.zone.min_cell), list(player.zone.max_cell)) == (0, [0, 0], [0, 0])
