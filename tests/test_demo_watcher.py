"""The demo's final table shows the score report that decided the game, even when the verdict arrives first.

The game node publishes its verdict (GameState, naming the deciding report's sim time) within a
millisecond of the sim's Scores, on another topic; the watcher may see the verdict first. A probe node
plays both peers here and makes that order certain: verdict, then the deciding report and a later one.
"""

from __future__ import annotations

import threading

import pytest
from catchwater_msgs.msg import GameState, PlayerScore, Scores, World
from ros_fixtures import signed, wait_until

from catchwater_game.ops.watcher import Watcher
from catchwater_msgs_py import topics

DECIDED_AT_S = 12.0


def _scores(sim_time: float, volume: float):

    players = [PlayerScore(player=1, volume=volume)]
    return Scores(sim_time=sim_time, rain_over=sim_time >= DECIDED_AT_S, players=players, game_id=77)


@pytest.fixture
def watcher():
    w = Watcher()
    yield w
    w.close()


def test_the_final_table_waits_for_the_report_that_decided_the_game(probe, watcher):

    scores_pub = probe.publisher(type(_scores(0.0, 0.0)), topics.SCORES)
    state_pub = probe.publisher(GameState, topics.GAME_STATE)
    world_pub = probe.publisher(World, topics.WORLD)
    probe.wait_for_subscribers(scores_pub)
    probe.wait_for_subscribers(world_pub)
    world_pub.publish(signed(World(size=[4, 4, 4], cell_size=1.0, game_id=77), topics.WORLD))  # the game's id
    wait_until(lambda: watcher.client.world is not None, what="the World at the watcher")
    scores_pub.publish(signed(_scores(DECIDED_AT_S - 0.1, 0.2087), topics.SCORES))
    wait_until(lambda: watcher.client.scores is not None, what="the first report at the watcher")

    verdict = GameState(phase=GameState.PHASE_OVER, draw=True, result="draw", decided_sim_time=DECIDED_AT_S)
    state_pub.publish(signed(verdict, topics.GAME_STATE))
    wait_until(watcher.over, what="the verdict at the watcher")

    def late_reports():
        scores_pub.publish(signed(_scores(DECIDED_AT_S, 0.2088), topics.SCORES))
        scores_pub.publish(signed(_scores(DECIDED_AT_S + 0.1, 0.2089), topics.SCORES))

    threading.Timer(0.3, late_reports).start()
    deciding = watcher.deciding_scores()
    assert deciding is not None and deciding.sim_time == DECIDED_AT_S
    assert "208.8" in next(line for line in watcher.final_table() if "volume" not in line and line.startswith("  "))
