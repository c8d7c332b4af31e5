"""End to end in real processes: a thief's catcher over a victim's pipes the stolen rain home within seconds.

The game node, the sim node and two scripted players each run in their own process over real DDS. The
victim V places a catcher on its ground; the thief T places a catcher right above it and a four-part pipe
down to its own zone, then calls the rain (the game's default intensity). From the sim's FlowState: T's
pipe delivers within 5 s of the rain reaching T's catcher, and once steady T's ground gets >= 90 % of what
T's catcher collects, while V's catcher collects only what drips off the outside of T's.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from catchwater_msgs.msg import Cursor, FlowState, GameState, Scores, World
from flow_support import DOWN, EAST, WEST, orientation_for
from players_support import start_game
from ros_fixtures import python_module

from catchwater_game.players.client import Seat, world_from_msg
from catchwater_game.players.screen import Screen, render
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import CursorMode

pytestmark = pytest.mark.cpu_heavy

PLAYER = str(Path(__file__).parent / "peers" / "scripted_player.py")
SIZE = (4, 4, 4)
#: Simulated seconds of rain: a few seconds to fill the pipe, then eight of steady flow.
RAIN_S = 16.0
#: Wall-clock seconds for the players to build and for the sim (slower than real time on a busy
#: machine, and loading its numba kernels first) to rain for RAIN_S.
BUILD_S = 180.0
RAIN_WALL_S = 600.0

V_CATCHER = (1, 1, 0)
T_CATCHER = (1, 1, 3)
T_BOTTOM = (2, 1, 0)
V_PLAN = [
    ["vertical_catcher", list(V_CATCHER), 0],
    # Elsewhere on V's ground, out of the way: a column of straights.
    *(["straight", [0, 3, k], 0] for k in range(4)),
]
T_PLAN = [
    ["horizontal_catcher", list(T_CATCHER), orientation_for("horizontal_catcher", {0: EAST})],
    ["elbow", [2, 1, 3], orientation_for("elbow", {1: WEST, 0: DOWN})],
    *(["straight", [2, 1, k], 0] for k in (2, 1, 0)),
]


def start_sim(spawn):
    params = {"threads": 1, "particle_budget": 6000}  # the demo's budget for this 4 x 4 x 4 world
    args = [item for key, value in params.items() for item in ("-p", f"{key}:={value}")]
    return spawn(python_module("catchwater_sim.node", "--ros-args", *args), name="sim")


def _part(msg, pid: int):
    return next((p for p in msg.parts if p.part_id == pid), None)


@pytest.mark.timeout(BUILD_S * 2 + RAIN_WALL_S + 120)
def test_a_thief_pipes_the_victims_rain_home_within_seconds(probe, spawn, tmp_path, ros_env):

    world = probe.subscribe(World, topics.WORLD)
    state = probe.subscribe(GameState, topics.GAME_STATE)
    flows = probe.subscribe(FlowState, topics.FLOWS)
    scores = probe.subscribe(Scores, topics.SCORES)
    # The game waits for the sim's own end of the rain (a cold numba cache makes the sim lag the wall clock).
    game = start_game(spawn, tmp_path, size=list(SIZE), rain_duration_s=RAIN_S, score_wait_s=RAIN_WALL_S)
    sim = start_sim(spawn)
    keys = str(tmp_path / "keys")
    env = {**ros_env, "CATCHWATER_JOIN_TIMEOUT": str(BUILD_S)}  # the game node may start slowly
    victim = spawn([sys.executable, PLAYER, "victim", keys, json.dumps(V_PLAN)], name="victim", env=env)
    state.wait_for(lambda s: any(p.name == "victim" for p in s.players), BUILD_S, "the victim seated first")
    parts = len(V_PLAN) + len(T_PLAN)
    thief = spawn([sys.executable, PLAYER, "thief", keys, json.dumps(T_PLAN), str(parts)], name="thief", env=env)
    assert victim.wait_exit(BUILD_S) == 0, victim.output()
    assert thief.wait_exit(BUILD_S) == 0, thief.output()

    built = world.wait_for(lambda w: len(w.parts) == parts, 60.0, "every part in World")
    ids = {tuple(p.cell): p.id for p in built.parts}
    owners = {p.id: p.owner for p in built.parts}
    v, t = owners[ids[V_CATCHER]], owners[ids[T_CATCHER]]
    zones = {z.owner: (tuple(z.min_cell), tuple(z.max_cell)) for z in built.zones}
    assert zones[v] == ((0, 0), (2, 4)) and zones[t] == ((2, 0), (4, 4)), zones
    v_catcher, t_catcher, t_bottom = ids[V_CATCHER], ids[T_CATCHER], ids[T_BOTTOM]

    what = f"the rain over (sim log: {sim.log_path}, game log: {game.log_path})"
    scores.wait_for(lambda m: m.rain_time >= RAIN_S - 0.1, RAIN_WALL_S, what)
    history = [m for m in flows.messages if m.world_revision == built.revision and _part(m, t_catcher)]

    def first(rate_of) -> float:
        return next(m.sim_time for m in history if rate_of(m) > 0.0)

    def collecting(m) -> float:
        return _part(m, t_catcher).transducer_rate

    def delivering(m) -> float:
        return _part(m, t_bottom).outflow[1]  # the straight's downward connector, onto T's ground

    caught = first(collecting)
    delivered = first(delivering)
    assert delivered - caught <= 5.0, f"T's pipe first delivered {delivered - caught:.1f} s after its catcher caught"
    # Steady: from 8 s after the catch to the end of the rain (FlowState comes at an even 10 Hz).
    steady = [m for m in history if caught + 8.0 <= m.sim_time <= RAIN_S]
    assert len(steady) >= 30, f"only {len(steady)} FlowState messages in the steady window"
    collected = sum(collecting(m) for m in steady) / len(steady)
    received = sum(delivering(m) for m in steady) / len(steady)
    victims = sum(_part(m, v_catcher).transducer_rate for m in steady) / len(steady)
    # What V's catcher delivers to V's ground (a stray drop now and then: splashes off T's catcher).
    victims_out = sum(_part(m, v_catcher).outflow[0] for m in steady) / len(steady)
    rain = 10_000 * 1e-3 / 3600  # the game's default intensity on T's 1 m² catcher, m³/s
    print(
        f"T collects {collected * 1e3:.2f} L/s (rain {rain * 1e3:.2f}), receives {received * 1e3:.2f} L/s; "
        f"V's catcher {victims * 1e3:.3f} L/s in, {victims_out * 1e3:.3f} out; first delivery {delivered - caught:.2f} s after the catch"
    )
    assert 0.7 * rain <= collected <= 1.3 * rain
    assert received >= 0.9 * collected
    # V's catcher right below still gets what runs down the outside of T's: the rain that hits the rim of
    # T's bowl (its walls are about 8 % of the column's area) wets the wall and drips off underneath.
    assert victims <= 0.06 * collected
    assert victims_out <= 0.06 * collected
    # What T's screen said before committing that catcher, on this game's own World and GameState: the
    # rain it catches reaches T's ground, as the sim's flow network has just carried it there.
    line = _drains_to_as_ghost(built, state.messages[-1], t, ids[T_CATCHER])
    assert line == f"Drains to: your ground ({len(T_PLAN)} parts)", line


def _drains_to_as_ghost(world_msg, state_msg, player: int, part_id: int) -> str:
    """The keyboard's Drains to: line for ``player`` with a ghost where ``part_id`` stands (it removed)."""

    world = world_from_msg(world_msg)
    part = world.remove(part_id)
    me = next(p for p in state_msg.players if p.id == player)
    cursor = Cursor(player=player, part_type=part.type.code, cell=list(part.cell), orientation=part.orientation)
    seat = Seat(player, int(me.seat), None, False)
    screen = Screen(me.name, seat, state_msg, cursor, None, None, CursorMode.MOVE, world=world)
    body, _ = render(screen, now_s=0.0, width=200)
    return next(line for line in body if line.startswith("Drains to:"))
