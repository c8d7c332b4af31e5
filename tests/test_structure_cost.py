"""Building costs the builder nothing it does not move: issue 32's world (tests/structure_worlds.py).

On a 4 × 8 × 4 world of two zones under 30 s of the default rain, a structure that T builds inside its own
zone moves T's own rain within T's zone, so neither player's final volume may change by more than 1 %
against the control (T's one straight), and the water the ledger books as lost stays under 0.5 % of what
fell; two catchers over V's, piped home, give T at least 95 % of what they caught.

The sim is deterministic (its rain is seeded by the game, its frames are stepped in sim time), so the
figures of every structure come from the SPH and the flow network run in-process as the sim node runs them
(in a pool of worker processes, beside the real game below), and one real game — game node, sim node and
two scripted players, each its own process over ROS 2 — is played on the issue's worst structure (three
networks): its tally must be the in-process figures, and within the bounds.
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import pytest
import structure_worlds as sw
from catchwater_msgs.msg import GameState, Scores
from players_support import game_argv
from ros_fixtures import python_module

from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import Phase

pytestmark = pytest.mark.cpu_heavy

PLAYER = str(Path(__file__).parent / "peers" / "scripted_player.py")
RAIN_S = 30.0
#: Most a structure inside T's zone may change either player's final volume, against the control.
VOLUME_CHANGE = 0.01
#: Most of the fallen rain the ledger may book as lost.
LOST_SHARE = 0.005
#: Least share of what T's stealing catchers caught that must reach T's ground.
STOLEN_SHARE = 0.95
#: The real game's tally against the in-process figures (m³): the same frames, so the same bits but for
#: float rounding in the messages.
SAME_TALLY_M3 = 1e-9
STEAL_V = [*sw.V_PARTS, *sw.V_CATCHERS]
REAL = "three networks"
GAME_WALL_S = 360.0


@pytest.fixture(scope="module")
def runs():
    """Name → future Outcome of every structure, the control and the steal (with V's two catchers), started
    at once in two worker processes (the machine's two cores)."""
    jobs = {name: (parts, sw.V_PARTS) for name, parts in sw.STRUCTURES.items()}
    jobs["steal: control"] = (sw.TABLE[sw.CONTROL], STEAL_V)
    jobs["steal: two columns"] = ([*sw.TABLE[sw.CONTROL], *sw.STEAL], STEAL_V)
    with ProcessPoolExecutor(2, mp_context=get_context("spawn")) as pool:
        yield {name: pool.submit(sw.play, t, RAIN_S, 1, v) for name, (t, v) in jobs.items()}


@pytest.mark.timeout(GAME_WALL_S + 120)
def test_the_real_game_on_three_networks_tallies_what_the_water_model_does(probe, spawn, tmp_path, ros_env, runs):
    """First in the module: its real-time rain runs while the pool works out the other structures."""
    state = probe.subscribe(GameState, topics.GAME_STATE)
    scores = probe.subscribe(Scores, topics.SCORES)
    params = dict(size=list(sw.SIZE), rain_duration_s=RAIN_S, score_wait_s=GAME_WALL_S)
    params.update(min_players=2, max_players=2, start_delay_s=0.0, turn_timeout_s=0.0)
    game = spawn(game_argv(tmp_path / "journal.sqlite", **params), name="game")
    sim = spawn(python_module("catchwater_sim.node"), name="sim")
    keys, env = str(tmp_path / "keys"), {**ros_env, "CATCHWATER_JOIN_TIMEOUT": "120"}

    def player(name: str, parts: list):
        plan = json.dumps([[t, list(cell), o] for t, cell, o in parts])
        return spawn([sys.executable, PLAYER, name, keys, plan, "pass"], name=name, env=env)

    v = player("v", sw.V_PARTS)
    state.wait_for(lambda s: any(p.name == "v" for p in s.players), 120, "V seated first")
    t = player("t", sw.STRUCTURES[REAL])
    what = f"the game over (game log {game.log_path}, sim log {sim.log_path})"
    final = state.wait_for(lambda s: s.phase == Phase.OVER, GAME_WALL_S, what)
    assert v.wait_exit(30) == 0 and t.wait_exit(30) == 0, (v.output(), t.output())
    tally = scores.wait_for(lambda m: m.rain_over, 30, "the tally's Scores")
    ids = {p.name: p.id for p in final.players}
    got = {p.player: p.volume for p in tally.players}
    real = {"V": got[ids["v"]], "T": got[ids["t"]]}

    model, control = runs[REAL].result(), runs[sw.CONTROL].result()
    m = model.sheet
    print(
        f"\nreal game, {REAL}: V {real['V'] * 1e3:.2f} L, T {real['T'] * 1e3:.2f} L, fallen {tally.fallen * 1e3:.2f} L, "
        f"in flight {tally.in_flight * 1e3:.2f}, catchers {tally.in_catchers * 1e3:.2f}, pipes {tally.in_pipes * 1e3:.2f}, "
        f"lost {tally.lost * 1e3:.2f}, {tally.rain_time:.3f} s of rain, tally {tally.sim_time:.3f} s; in-process V "
        f"{m.player(sw.V).volume * 1e3:.2f} L, T {m.player(sw.T).volume * 1e3:.2f} L, fallen {m.fallen * 1e3:.2f} L, "
        f"in flight {m.in_flight * 1e3:.2f}, catchers {m.in_catchers * 1e3:.2f}, pipes {m.in_pipes * 1e3:.2f}, "
        f"lost {m.lost * 1e3:.2f}, tally {m.sim_time:.3f} s"
    )
    assert abs(real["V"] - model.sheet.player(sw.V).volume) <= SAME_TALLY_M3, (real, model.sheet)
    assert abs(real["T"] - model.sheet.player(sw.T).volume) <= SAME_TALLY_M3, (real, model.sheet)
    assert abs(tally.fallen - model.sheet.fallen) <= SAME_TALLY_M3
    for who, zone in (("V", sw.V), ("T", sw.T)):
        assert abs(real[who] / control.sheet.player(zone).volume - 1) <= VOLUME_CHANGE, (who, real, control.sheet)


@pytest.mark.parametrize("name", [n for n in sw.STRUCTURES if n != sw.CONTROL])
def test_a_structure_inside_its_owners_zone_changes_neither_players_volume(runs, name):
    sheet, control = runs[name].result().sheet, runs[sw.CONTROL].result().sheet
    change = {who: sheet.player(z).volume / control.player(z).volume - 1 for who, z in (("V", sw.V), ("T", sw.T))}
    print(f"\n{name}: V {change['V']:+.2%}, T {change['T']:+.2%}, lost {sheet.lost / sheet.fallen:.3%} of the fall")
    assert all(abs(c) <= VOLUME_CHANGE for c in change.values()), change
    assert sheet.lost <= LOST_SHARE * sheet.fallen, (sheet.lost, sheet.lost_out_of_bounds, sheet.lost_refused)
    assert control.lost <= LOST_SHARE * control.fallen


def test_two_stolen_columns_piped_home_give_the_thief_what_they_caught(runs):
    stolen, control = runs["steal: two columns"].result(), runs["steal: control"].result()
    gain = stolen.sheet.player(sw.T).volume - control.sheet.player(sw.T).volume
    loss = control.sheet.player(sw.V).volume - stolen.sheet.player(sw.V).volume
    print(
        f"\nsteal: T's catchers caught {stolen.caught * 1e3:.1f} L, T gained {gain * 1e3:.1f} L, V lost {loss * 1e3:.1f} L"
    )
    assert stolen.caught > 0.8 * 2 * RAIN_S * 10_000e-3 / 3600  # two 1 m² columns of the default rain
    assert gain >= STOLEN_SHARE * stolen.caught, (gain, stolen.caught)
