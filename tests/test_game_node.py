"""The game node in its own process, with players in theirs, over real DDS."""

from __future__ import annotations

import json
import math
import signal
import sys
import time
from pathlib import Path

import pytest
import yaml
from catchwater_msgs.msg import CommandResult, GameState, PlayerCommand, PlayerScore, RainControl, Scores, World
from catchwater_msgs.srv import JoinGame
from geometry_msgs.msg import Quaternion
from ros_fixtures import python_module, wait_until

from catchwater_game.players.client import GameClient
from catchwater_model import orientation
from catchwater_msgs_py import stamps, topics
from catchwater_msgs_py.codes import NO_SEAT, CommandKind, JoinCode, Phase, ResultCode
from catchwater_trust import auth, signing

PLAYER = str(Path(__file__).parent / "peers" / "scripted_player.py")
Y90 = orientation.quarter_turn(1, 1)  # straight: ±z → ±x
Y180 = orientation.quarter_turn(1, 2)  # elbow (+z, +x) → (−z, −x)


def game_argv(journal: Path, **params) -> list[str]:
    # Building starts as soon as two are seated (the lobby's waiting has its own tests in test_rules).
    values = {"journal_path": str(journal), "turn_timeout_s": 0.0, "start_delay_s": 0.0, **params}
    ros = [arg for k, v in values.items() for arg in ("-p", f"{k}:={v}")]
    return python_module("catchwater_game.server.node", "--ros-args", *ros)


def _plain_world(msg):
    return (
        msg.revision,
        sorted((p.id, p.type, tuple(p.cell), p.orientation, p.owner) for p in msg.parts),
        sorted((lk.part_a, lk.connector_a, lk.part_b, lk.connector_b) for lk in msg.links),
    )


@pytest.fixture
def game_topics(probe):

    return (
        probe.subscribe(World, topics.WORLD),
        probe.subscribe(GameState, topics.GAME_STATE),
        probe.subscribe(CommandResult, topics.COMMAND_RESULT),
    )


def test_two_players_build_catcher_elbow_straight_elbow_straight_to_the_ground(probe, spawn, tmp_path, game_topics):
    world, state, _ = game_topics
    spawn(game_argv(tmp_path / "journal.sqlite"), name="game")
    alice_plan = [
        ["vertical_catcher", [1, 2, 2], 0],
        ["elbow", [1, 2, 1], 0],
        ["straight", [2, 2, 1], Y90],
        ["elbow", [3, 2, 1], Y180],
        ["straight", [3, 2, 0], 0],
    ]
    bob_plan = [["straight", [6, 6, k], 0] for k in (0, 2, 4, 5)]
    alice = spawn([sys.executable, PLAYER, "alice", str(tmp_path / "keys"), json.dumps(alice_plan)], name="alice")
    state.wait_for(lambda s: any(p.name == "alice" for p in s.players), what="alice seated first")
    bob = spawn([sys.executable, PLAYER, "bob", str(tmp_path / "keys"), json.dumps(bob_plan)], name="bob")
    assert alice.wait_exit(90) == 0, alice.output()
    assert bob.wait_exit(90) == 0, bob.output()

    final = world.wait_for(lambda w: len(w.parts) == 9, what="all nine parts in World")
    ids = {tuple(p.cell): p.id for p in final.parts}
    catcher, elbow, straight, elbow2, down = (ids[tuple(c)] for _, c, _ in alice_plan)
    # Alternating turns: alice's parts are 1, 3, 5, 7, 9 and bob's in between.
    assert [catcher, elbow, straight, elbow2, down] == [1, 3, 5, 7, 9]
    assert sorted(ids[(6, 6, k)] for k in (0, 2, 4, 5)) == [2, 4, 6, 8]
    # Hand-worked links: catcher −z ↔ elbow +z; elbow +x ↔ straight (−x, its connector 1);
    # straight +x (connector 0) ↔ elbow2 −x (connector 1); elbow2 −z (0) ↔ down-pipe +z (0).
    expected = {(1, 0, 3, 0), (3, 1, 5, 1), (5, 0, 7, 1), (7, 0, 9, 0)}
    # Bob's straights at k = 4, 5 touch: (6,6,4) +z ↔ (6,6,5) −z.
    expected.add((6, 0, 8, 1))
    assert {(lk.part_a, lk.connector_a, lk.part_b, lk.connector_b) for lk in final.links} == expected
    assert final.revision == 9
    # World revisions arrive in order, one per placement, never going back.
    revisions = [w.revision for w in world.messages]
    assert revisions == sorted(revisions) and revisions[-1] == 9


class RawPlayer:
    """The test itself as a player: joins with its own key and crafts any command it likes."""

    def __init__(self, probe, name: str):

        self.probe = probe
        self.keys = auth.KeyPair()
        reply = probe.call(JoinGame, topics.JOIN, JoinGame.Request(name=name, client_public_key=list(self.keys.public)))
        assert reply.accepted, reply.reason
        self.id = reply.player_id
        self.key = self.keys.derive(bytes(reply.server_public_key), name)
        self.seq = 0
        self.pub = probe.publisher(PlayerCommand, topics.COMMAND)
        probe.wait_for_subscribers(self.pub)
        self.cls = PlayerCommand

    def command(self, kind, *, seq=None, sign=True, key=None, player=None, **fields):
        cmd = self.cls(player=self.id if player is None else player, kind=int(kind))
        if seq is None:
            self.seq += 1
        cmd.seq = self.seq if seq is None else seq
        for name, value in fields.items():
            setattr(cmd, name, value)
        if sign:
            auth.sign(cmd, key or self.key)
        return cmd

    def send(self, results, cmd):
        self.pub.publish(cmd)
        return results.wait_for(lambda r: r.player == cmd.player and r.seq == cmd.seq, what=f"result of seq {cmd.seq}")


def test_every_bad_command_gets_its_specific_code_and_changes_nothing(probe, spawn, tmp_path, game_topics):

    world, state, results = game_topics
    spawn(
        game_argv(
            tmp_path / "j.sqlite",
            command_burst=40,
            command_rate_per_s=0.01,
            rain_duration_s=1.0,
            score_wait_s=0.5,
            size="[4,4,4]",
        ),
        name="game",
    )
    probe.wait_for_node("game")
    alice = RawPlayer(probe, "alice")
    bob = RawPlayer(probe, "bob")
    state.wait_for(lambda s: s.phase == Phase.BUILDING, what="building phase")
    ok = alice.send(results, alice.command(CommandKind.PLACE, part_type=1, cell=[0, 0, 0], orientation=0))
    assert ok.accepted, ok.reason
    world.wait_for(lambda w: w.revision == 1)
    state.wait_for(lambda s: s.world_revision == 1, what="the GameState of revision 1")  # published after World
    # Now it is bob's turn; alice's part stands at (0, 0, 0).
    q = orientation.quaternion(5)
    cases = [
        (ResultCode.BAD_MAC, bob, bob.command(CommandKind.PLACE, part_type=1, cell=[1, 1, 1], key=b"x" * 32)),
        (ResultCode.BAD_MAC, bob, bob.command(CommandKind.PLACE, part_type=1, cell=[1, 1, 1], sign=False)),
        (ResultCode.UNKNOWN_PLAYER, bob, bob.command(CommandKind.PLACE, part_type=1, cell=[1, 1, 1], player=999)),
        (ResultCode.NOT_YOUR_TURN, alice, alice.command(CommandKind.PLACE, part_type=1, cell=[1, 1, 1])),
        (ResultCode.OCCUPIED, bob, bob.command(CommandKind.PLACE, part_type=1, cell=[0, 0, 0])),
        (ResultCode.OUT_OF_BOUNDS, bob, bob.command(CommandKind.PLACE, part_type=1, cell=[4, 0, 0])),
        (ResultCode.OUT_OF_BOUNDS, bob, bob.command(CommandKind.PLACE, part_type=1, cell=[0, -1, 0])),
        (ResultCode.UNKNOWN_PART, bob, bob.command(CommandKind.PLACE, part_type=99, cell=[1, 1, 1])),
        (
            ResultCode.INVALID_ORIENTATION,
            bob,
            bob.command(CommandKind.PLACE, part_type=1, cell=[1, 1, 1], orientation=24),
        ),
        (
            ResultCode.INVALID_ORIENTATION,
            bob,
            bob.command(
                CommandKind.PLACE,
                part_type=1,
                cell=[1, 1, 1],
                use_rotation=True,
                rotation=Quaternion(x=math.nan, y=0.0, z=0.0, w=1.0),
            ),
        ),
        (
            ResultCode.INVALID_ORIENTATION,
            bob,
            bob.command(
                CommandKind.PLACE,
                part_type=1,
                cell=[1, 1, 1],
                use_rotation=True,
                rotation=Quaternion(x=q[0] * 1.1, y=q[1] * 1.1, z=q[2] * 1.1, w=q[3] * 1.1),
            ),
        ),
        (
            ResultCode.INVALID_ORIENTATION,
            bob,
            bob.command(
                CommandKind.PLACE,
                part_type=1,
                cell=[1, 1, 1],
                use_rotation=True,
                rotation=Quaternion(x=0.0, y=0.0, z=math.sin(0.4), w=math.cos(0.4)),
            ),
        ),
        (ResultCode.MALFORMED, bob, bob.command(CommandKind.MOVE, delta=[1, 1, 0])),
        (ResultCode.MALFORMED, bob, bob.command(CommandKind.ROTATE, axis=3, turns=1)),
        (ResultCode.MALFORMED, bob, bob.command(77)),
        (ResultCode.NOTHING_TO_UNDO, bob, bob.command(CommandKind.UNDO)),
    ]
    for code, who, cmd in cases:
        before_world, before_state = world.last, state.last
        got = who.send(results, cmd)
        assert (got.accepted, ResultCode(got.code)) == (False, code), (code.name, got.reason)
        assert got.reason, f"{code.name} without a reason"
        assert got.world_revision == 1
        assert _plain_world(world.last) == _plain_world(before_world)
        assert state.last is before_state, f"{code.name} republished the game state"
    # Stale and duplicate sequence numbers (a replayed signed command).
    good = bob.command(CommandKind.MOVE, delta=[1, 0, 0])
    assert bob.send(results, good).accepted
    results.clear()
    assert ResultCode(bob.send(results, good).code) == ResultCode.STALE_SEQ
    assert (
        ResultCode(bob.send(results, bob.command(CommandKind.MOVE, delta=[1, 0, 0], seq=1)).code)
        == ResultCode.STALE_SEQ
    )
    # Flood: the token bucket (40 deep, refilled at 0.01/s, so a slow machine's sends do not refill it) runs dry,
    # while building (once the short rain is over, commands are refused as GAME_OVER first).
    codes = [ResultCode(alice.send(results, alice.command(CommandKind.TOGGLE_MODE)).code) for _ in range(45)]
    assert ResultCode.RATE_LIMITED in codes and codes[0] == ResultCode.OK
    # Rain: the first request starts it, the second is refused.
    assert bob.send(results, bob.command(CommandKind.REQUEST_RAIN)).accepted
    state.wait_for(lambda s: s.raining, what="raining")
    rain = probe.subscribe(RainControl, topics.RAIN).wait_for(lambda m: m.raining, what="the latched RainControl")
    assert rain.world_revision == world.last.revision == 1, "the rain names the world revision it falls on"
    got = bob.send(results, bob.command(CommandKind.REQUEST_RAIN))  # alice has spent her tokens
    assert ResultCode(got.code) == ResultCode.RAIN_ALREADY, got.reason
    # The rain ends with no scores: the game is over (a draw), and says so to commands.
    state.wait_for(lambda s: s.phase == Phase.OVER, what="game over", timeout=30)
    got = bob.send(results, bob.command(CommandKind.PLACE, part_type=1, cell=[2, 2, 2]))
    assert ResultCode(got.code) == ResultCode.GAME_OVER, got.reason
    assert world.last.revision == 1


def _two_in_the_rain(tmp_path, state):
    """alice and bob, joined (in that order) to the game node under test, once alice's rain has started."""

    alice, bob = GameClient("alice", state_dir=tmp_path / "keys"), GameClient("bob", state_dir=tmp_path / "keys")
    try:
        alice.join(), bob.join()
        assert alice.wait_result(alice.simple(CommandKind.REQUEST_RAIN)).accepted
        state.wait_for(lambda s: s.phase == Phase.RAINING, what="the rain")
    except BaseException:
        alice.close(), bob.close()
        raise
    return alice, bob


@pytest.mark.parametrize("raining", [True, False], ids=["raining-then-silent", "reporting-without-rain"])
def test_a_simulation_reporting_past_the_rain_time_is_waited_for_and_a_silent_one_is_not(
    probe, spawn, tmp_path, game_topics, raining
):
    """The simulation's signed Scores keep coming, its rain not yet over, for twice ``score_wait_s`` past the
    game's rain time: the game waits. Then they stop: the game draws once they have been silent that long.
    A simulation whose reports keep coming but never rain (it missed the rain) is as good as silent."""

    wait_s = 2.0
    world, state, _ = game_topics
    spawn(game_argv(tmp_path / "j.sqlite", rain_duration_s=1.0, score_wait_s=wait_s, size="[4,4,3]"), name="game")
    sim = signing.Signer(signing.SIM)
    scores = probe.publisher(Scores, topics.SCORES)
    alice, bob = _two_in_the_rain(tmp_path, state)
    rained_at = time.time()
    try:
        seats = [alice.seat, bob.seat]
        game_id = world.wait_for().game_id  # the sim's reports name the game they simulate
        sim_time = 0.0

        def report() -> None:
            nonlocal sim_time, last_sent
            sim_time += 0.1
            rain_time = min(sim_time, 0.5) if raining else 0.0
            msg = Scores(sim_time=sim_time, rain_time=rain_time, rain_over=False, game_id=game_id)
            msg.players = [PlayerScore(player=seat.player_id, volume=0.0, fair_share=0.0, ratio=0.0) for seat in seats]
            msg.header = stamps.header(sim_time)
            scores.publish(sim.sign(msg, topics.SCORES))
            last_sent = time.monotonic()

        last_sent = time.monotonic()
        if not raining:  # reports all along: the draw comes anyway, score_wait_s after the rain time
            over = wait_until(lambda: report() or _over(state), 30.0, "a draw though the reports keep coming", 0.1)
            assert over.draw and "no scores from the simulation" in over.result, over.result
            return
        while time.time() < rained_at + 1.0 + 2 * wait_s:
            report()
            time.sleep(0.1)
        assert all(s.phase != Phase.OVER for s in state.messages), [s.result for s in state.messages]
        over = state.wait_for(lambda s: s.phase == Phase.OVER, 30.0, "a draw once the simulation is silent")
        assert over.draw and "no scores from the simulation" in over.result, over.result
        decided_at = next(at for at, s in state.arrivals if s.phase == Phase.OVER)
        assert decided_at >= last_sent + wait_s, "the game drew before the simulation had been silent that long"
    finally:
        alice.close()
        bob.close()


def _over(state):
    """The first GameState of the game over, or None."""
    return next((s for s in state.messages if s.phase == Phase.OVER), None)


def test_a_verdict_signed_in_another_game_does_not_decide_this_one(probe, spawn, tmp_path, game_topics):
    """Scores are signed with the sim's key, which outlives a game (the key directory); a tally captured in
    game A and published during game B's rain must not end B: the report names the game it was simulated
    in (World.game_id, made with each journal), and B's game node drops A's."""

    world, state, _ = game_topics
    a = spawn(game_argv(tmp_path / "a.sqlite", size="[4,4,3]"), name="game-a")
    game_a = world.wait_for(what="game A's World").game_id
    a.stop()
    world.clear()
    b = spawn(game_argv(tmp_path / "b.sqlite", size="[4,4,3]"), name="game-b")
    sim = signing.Signer(signing.SIM)
    scores = probe.publisher(Scores, topics.SCORES)
    alice, bob = _two_in_the_rain(tmp_path, state)
    try:
        seats = [alice.seat, bob.seat]
        game_b = world.wait_for().game_id
        assert game_a != game_b and 0 not in (game_a, game_b)

        def tally(game_id: int):
            msg = Scores(sim_time=70.0, rain_time=60.0, rain_over=True, delivered=1.0, game_id=game_id)
            msg.players = [PlayerScore(player=seats[0].player_id, volume=1.0), PlayerScore(player=seats[1].player_id)]
            msg.header = stamps.header(70.0)
            return sim.sign(msg, topics.SCORES)

        probe.wait_for_subscribers(scores)
        scores.publish(tally(game_a))  # A's tally, as captured: alice wins it with everything
        wait_until(lambda: "belongs to another game" in b.output(), 20, "game B to drop game A's tally")
        assert all(s.phase == Phase.RAINING for s in state.messages[-1:]), state.messages[-1]
        scores.publish(tally(game_b))  # the same tally of B's own game decides it: the check is the game id
        over = state.wait_for(lambda s: s.phase == Phase.OVER, 20, "B's own tally to decide B")
        assert over.winner == seats[0].player_id
    finally:
        alice.close()
        bob.close()


def test_kill_9_mid_game_loses_nothing_accepted(probe, spawn, tmp_path, game_topics):
    world, state, results = game_topics
    journal = tmp_path / "journal.sqlite"
    game = spawn(game_argv(journal), name="game")
    probe.wait_for_node("game")
    alice, bob = RawPlayer(probe, "alice"), RawPlayer(probe, "bob")
    for who, cell in ((alice, [0, 0, 0]), (bob, [5, 5, 0]), (alice, [0, 0, 1])):
        assert who.send(results, who.command(CommandKind.PLACE, part_type=1, cell=cell)).accepted
    before = world.wait_for(lambda w: w.revision == 3)
    before_state = state.wait_for(lambda s: s.turn == 3)
    game.kill(signal.SIGKILL)
    game.wait_exit()
    world.clear(), state.clear()
    spawn(game_argv(journal), name="game-restarted")
    after = world.wait_for(what="World from the restarted game node")
    after_state = state.wait_for(what="GameState from the restarted node")
    assert _plain_world(after) == _plain_world(before)
    assert (after_state.turn, after_state.current_player, [p.name for p in after_state.players]) == (
        before_state.turn,
        before_state.current_player,
        ["alice", "bob"],
    )
    # Keys survived: bob's next command (same key, higher seq) is accepted by the new process.
    probe.wait_for_subscribers(bob.pub)
    got = bob.send(results, bob.command(CommandKind.PLACE, part_type=1, cell=[5, 5, 1]))
    assert got.accepted, got.reason
    assert world.wait_for(lambda w: w.revision == 4).revision == 4


def test_a_full_gallery_gives_the_place_held_longest_to_a_newcomer_and_keeps_the_seats(
    probe, spawn, tmp_path, game_topics
):
    """Anyone can join as a spectator, so places cannot be first come, first kept: a newcomer always gets
    one, the spectator who held theirs longest is forgotten, and the gallery never takes a seat."""

    _, state, _ = game_topics
    spawn(game_argv(tmp_path / "j.sqlite", max_spectators=2, max_players=3, min_players=3), name="game")

    def join(name, spectator):
        request = JoinGame.Request(name=name, spectator=spectator, client_public_key=list(auth.KeyPair().public))
        return JoinCode(probe.call(JoinGame, topics.JOIN, request, timeout=60).code).name

    assert [join(f"watcher{n}", True) for n in range(4)] == ["OK"] * 4
    listed = state.wait_for(
        lambda s: sorted(p.name for p in s.players) == ["watcher2", "watcher3"], what="only the newest two listed"
    )
    assert all(p.seat == NO_SEAT for p in listed.players)
    assert join("player", False) == "OK"  # a full gallery takes no seat from a new player
    assert join("watcher0", True) == "OK"  # a forgotten spectator's name is free again


def test_a_silent_spectator_is_forgotten_and_one_that_heartbeats_keeps_its_place(probe, spawn, tmp_path, game_topics):
    """A spectator whose client is gone (no signed heartbeat for spectator_expiry_s) gives up its place:
    the game forgets it. One whose client heartbeats keeps its place well past the expiry."""

    _, state, _ = game_topics
    expiry = 2.0
    spawn(game_argv(tmp_path / "j.sqlite", max_spectators=2, spectator_expiry_s=expiry), name="game")

    def join(name):
        request = JoinGame.Request(name=name, spectator=True, client_public_key=list(auth.KeyPair().public))
        assert JoinCode(probe.call(JoinGame, topics.JOIN, request, timeout=60).code) is JoinCode.OK

    join("ghost")  # and silent from then on
    ghost_at = time.monotonic()
    watcher = GameClient("watcher", spectator=True, state_dir=tmp_path / "keys")
    try:
        watcher.join(30)
        joined_at = time.monotonic()
        state.wait_for(lambda s: [p.name for p in s.players] == ["watcher"], timeout=30, what="the ghost forgotten")
        assert time.monotonic() - ghost_at >= expiry - 0.5  # not before its expiry
        wait_until(lambda: time.monotonic() - joined_at > 3 * expiry, 30, "three expiries")
        join("late")  # heartbeating, the watcher still holds its place
        state.wait_for(lambda s: [p.name for p in s.players] == ["watcher", "late"], what="watcher and late")
    finally:
        watcher.close()


def test_packaged_parameters_file_configures_the_node(probe, spawn, tmp_path, game_topics):

    params = Path(__file__).parents[1] / "catchwater_game" / "game.yaml"
    values = yaml.safe_load(params.read_text())["game"]["ros__parameters"]
    world, state, _ = game_topics
    spawn(
        python_module(
            "catchwater_game.server.node",
            "--ros-args",
            "--params-file",
            str(params),
            "-p",
            f"journal_path:={tmp_path / 'j.sqlite'}",
        ),
        name="game",
    )
    got = world.wait_for(what="World")
    assert list(got.size) == values["size"] and got.cell_size == values["cell_size"]
    assert state.wait_for().margin == values["margin"]


def test_bad_parameter_is_refused_with_its_name(spawn, tmp_path):
    proc = spawn(game_argv(tmp_path / "j.sqlite", margin=-1.0), name="game")
    assert proc.wait_exit(30) == 2
    assert "margin" in proc.output()
