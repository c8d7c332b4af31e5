"""A running game survives the death of its simulation: kill -9 the sim during the rain, start it
again, and the game is still decided by the simulation's own end of rain — not by the fallback."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest
from catchwater_msgs.msg import GameState, Scores
from ros_fixtures import python_module

from catchwater_game.players.client import GameClient
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import CommandKind, Phase

pytestmark = pytest.mark.cpu_heavy

RAIN_S = 6.0
STARTUP_S = 90.0


def _params(**values) -> list[str]:
    return ["--ros-args", *[arg for k, v in values.items() for arg in ("-p", f"{k}:={v}")]]


def _sim(spawn, state: Path, name: str):
    return spawn(
        python_module("catchwater_sim.node", *_params(threads=1, particle_budget=2000, state_file=str(state))),
        name=name,
    )


def test_the_game_goes_on_when_the_sim_is_killed_and_restarted_during_the_rain(probe, spawn, tmp_path):

    scores = probe.subscribe(Scores, topics.SCORES)
    states = probe.subscribe(GameState, topics.GAME_STATE)
    game = python_module(
        "catchwater_game.server.node",
        *_params(
            journal_path=str(tmp_path / "j.sqlite"),
            size="[4,4,3]",
            turn_timeout_s=0.0,
            start_delay_s=0.0,
            rain_duration_s=RAIN_S,
            rain_intensity_mm_per_h=100000.0,
            margin=10.0,
            min_delivered_m3=0.001,
            score_wait_s=600.0,
        ),
    )
    spawn(game, name="game")
    state_file = tmp_path / "sim-state.json"
    sim = _sim(spawn, state_file, "sim")
    alice, bob = GameClient("alice", state_dir=tmp_path / "keys"), GameClient("bob", state_dir=tmp_path / "keys")
    try:
        alice.join(), bob.join()
        assert alice.wait_result(alice.place("vertical_catcher", (1, 1, 2), 0)).accepted
        bob.wait_for(bob.is_my_turn, 10)
        assert bob.wait_result(bob.place("straight", (3, 1, 0), 0)).accepted
        assert alice.wait_result(alice.simple(CommandKind.REQUEST_RAIN)).accepted
        before = scores.wait_for(lambda m: m.fallen > 0 and 0 < m.rain_time < RAIN_S / 2, STARTUP_S, "rain in the sim")
        sim.kill(signal.SIGKILL)
        sim.wait_exit()
        scores.clear()
        _sim(spawn, state_file, "sim-restarted")
        after = scores.wait_for(what="scores from the restarted sim", timeout=STARTUP_S)
        assert after.sim_time >= before.sim_time and after.fallen >= before.fallen
        assert states.last.phase == Phase.RAINING
        over = states.wait_for(lambda s: s.phase == Phase.OVER, STARTUP_S, "the game decided")
        # Decided by the restarted simulation's end of rain, not by the game's no-scores fallback.
        assert over.draw and "nobody beat their fair share" in over.result, over.result
        assert max(m.rain_time for m in scores.messages) >= RAIN_S - 1e-6
    finally:
        alice.close()
        bob.close()
