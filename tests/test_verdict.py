"""The verdict measures what each structure carries home, not how soon: real game, sim and players over ROS 2.

The game node and the sim node run with their packaged defaults (the default 8 × 8 × 6 world, the default
rain, margin and rain time), the sim fast-forwarded (``speed``); two scripted players, each in its own process, build their plan and then pass,
so the rain starts by itself after a round of passes. V sits first (zone x 0–3), T second (x 4–7).

- Same rain, different pipes: V catches one of its own columns through a 2-part network, T one of its own
  through an 8-part network. Both carry the same water home; the game is a draw.
- The thief and the early leader: V catches its own column through a 2-part network; T steals one of V's
  columns through a 6-part network and catches two of its own through 8-part networks that hold their
  water for seconds. V leads while T's water is still in its pipes; T wins at the tally.

Every Scores of both games gives the two equal zones equal fair shares.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from catchwater_msgs.msg import GameState, Scores
from flow_support import DOWN, EAST, NORTH, SOUTH, WEST, orientation_for
from players_support import game_argv
from ros_fixtures import Probe, python_module

from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import Phase

pytestmark = pytest.mark.cpu_heavy

PLAYER = str(Path(__file__).parent / "peers" / "scripted_player.py")
#: The sims run ahead of the clock (SimConfig.speed): nobody watches, the players have passed before the rain,
#: and the water and the tally are the same at any speed. Two games on two cores get about 2x of the 3x asked.
SIM_SPEED = 3.0
#: Wall seconds for the whole game: building (two dozen turns), 60 s of rain (at real time, at worst), and the
#: tally; a cold numba cache adds the sim's compile.
GAME_WALL_S = 420.0


def _straight_down(x: int, y: int, top: int) -> list:
    return [["straight", [x, y, k], 0] for k in range(top, -1, -1)]


def _own_short(x: int, y: int) -> list:
    """A vertical catcher one cell up and a straight to the ground below it: 2 parts."""
    return [["vertical_catcher", [x, y, 1], 0], *_straight_down(x, y, 0)]


def _own_long(x: int, y: int) -> list:
    """A horizontal catcher at z 3 facing +y, three level straights, an elbow down, three straights: 8 parts,
    all over the column x."""
    return [
        ["horizontal_catcher", [x, y, 3], orientation_for("horizontal_catcher", {0: NORTH})],
        *(["straight", [x, y + j, 3], orientation_for("straight", {0: NORTH})] for j in (1, 2, 3)),
        ["elbow", [x, y + 4, 3], orientation_for("elbow", {1: SOUTH, 0: DOWN})],
        *_straight_down(x, y + 4, 2),
    ]


def _steal(y: int) -> list:
    """A horizontal catcher over V's column (3, y) at z 3, east into T's zone, north, down: 6 parts."""
    return [
        ["horizontal_catcher", [3, y, 3], orientation_for("horizontal_catcher", {0: EAST})],
        ["elbow", [4, y, 3], orientation_for("elbow", {1: WEST, 0: NORTH})],
        ["elbow", [4, y + 1, 3], orientation_for("elbow", {1: SOUTH, 0: DOWN})],
        *_straight_down(4, y + 1, 2),
    ]


class _Game:
    """One default game of two plans, started on ``env``'s domain with ``probe`` watching it."""

    def __init__(self, probe, spawn, where: Path, env: dict, v_plan: list, t_plan: list):

        where.mkdir()
        self.state = probe.subscribe(GameState, topics.GAME_STATE)
        self.scores = probe.subscribe(Scores, topics.SCORES)
        self.game = spawn(game_argv(where / "journal.sqlite"), name=f"{where.name}-game", env=env)
        sim = python_module("catchwater_sim.node", "--ros-args", "-p", f"speed:={SIM_SPEED}")
        self.sim = spawn(sim, name=f"{where.name}-sim", env=env)
        keys = str(where / "keys")
        env = {**env, "CATCHWATER_JOIN_TIMEOUT": "120"}
        self.v = spawn([sys.executable, PLAYER, "v", keys, json.dumps(v_plan), "pass"], name=f"{where.name}-v", env=env)
        self.state.wait_for(lambda s: any(p.name == "v" for p in s.players), 120, "V seated first")
        self.t = spawn([sys.executable, PLAYER, "t", keys, json.dumps(t_plan), "pass"], name=f"{where.name}-t", env=env)

    def finish(self):
        """Wait for the end: the final GameState, the players' ids and every Scores up to the tally."""
        what = f"the game over (game log {self.game.log_path}, sim log {self.sim.log_path})"
        final = self.state.wait_for(lambda s: s.phase == Phase.OVER, GAME_WALL_S, what)
        assert self.v.wait_exit(30) == 0, self.v.output()
        assert self.t.wait_exit(30) == 0, self.t.output()
        self.scores.wait_for(lambda m: m.rain_over, 30, "the tally's Scores at the probe")
        ids = {p.name: p.id for p in final.players}
        history = self.scores.messages
        return final, ids, history[: next(i for i, m in enumerate(history) if m.rain_over) + 1]


def _check_fair_shares(history) -> None:
    """Equal zones (each half of the ground) have equal fair shares in every Scores. Before building starts
    World carries no zones (the lobby's division is provisional: a sim scoring on it once published a whole
    ground for the first player seated), so those Scores name nobody."""
    assert history, "no Scores"
    first = next(i for i, m in enumerate(history) if m.players)
    assert all(not m.players and m.rain_time == 0 for m in history[:first])
    for m in history[first:]:
        fair = [p.fair_share for p in m.players]
        assert len(fair) == 2 and abs(fair[0] - fair[1]) <= 1e-9, (m.sim_time, fair)


def _ratios(m, ids) -> dict[str, float]:
    by_id = {p.player: p.ratio for p in m.players}
    return {name: by_id[pid] for name, pid in ids.items()}


@pytest.mark.timeout(GAME_WALL_S + 240)
def test_same_rain_through_pipes_of_any_length_draws_and_the_thief_wins_at_the_tally(
    probe, spawn, tmp_path, ros_env, second_env
):
    """Both games at once, each on a domain of its own (their rain is most of the wait)."""

    second = Probe("second_probe", domain_id=int(second_env["ROS_DOMAIN_ID"]))
    try:
        same = _Game(probe, spawn, tmp_path / "same", ros_env, _own_short(1, 1), _own_long(6, 1))
        theft = _Game(
            second,
            spawn,
            tmp_path / "theft",
            second_env,
            _own_short(1, 1),
            [*_steal(6), *_own_long(6, 0), *_own_long(7, 0)],
        )
        _check_draw(*same.finish())
        _check_theft(*theft.finish())
    finally:
        second.close()


def _check_draw(final, ids, history) -> None:
    """Same rain, different pipes: both carry the same water home."""
    tally = history[-1]
    print(f"same rain: tally at {tally.sim_time:.1f} s: {_ratios(tally, ids)}; {final.result}")
    assert tally.rain_over
    assert final.winner == 0 and final.result.startswith("draw"), final.result
    _check_fair_shares(history)


def _check_theft(final, ids, history) -> None:
    """The thief and the early leader: V leads while T's water is still in its pipes; T wins at the tally."""
    tally = history[-1]
    raining = [m for m in history if m.delivered >= 0.5 and not m.rain_over]
    early = [m for m in raining if _ratios(m, ids)["v"] > _ratios(m, ids)["t"]]
    print(
        f"theft: V led in {len(early)} of {len(raining)} rain reports (first at {early[0].sim_time if early else 0:.1f} s); "
        f"tally at {tally.sim_time:.1f} s: {_ratios(tally, ids)}; {final.result}"
    )
    assert early, "V never led: the test does not show the early lead it is about"
    assert final.winner == ids["t"], final.result
    assert final.decided_sim_time >= tally.rain_time
    _check_fair_shares(history)
