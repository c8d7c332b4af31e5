"""A hostile participant against the real game, sim and players over DDS: every attack refused or ignored.

The attacker (tests/peers/attacker.py) is its own process with no key but the one it joins with as a
spectator; it listens to everything from the start, so it can replay, reorder and bit-flip what the
rightful nodes send. Two legitimate players (clients in this process) play on, and the game reaches its
end on the simulation's signed word.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from catchwater_msgs.msg import CommandResult
from catchwater_msgs.srv import JoinGame
from players_support import joined, start_game, wait_phase
from ros_fixtures import python_module, wait_until

from catchwater_game.players.client import ClientError, GameClient
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import CommandKind, JoinCode, Phase, ResultCode
from catchwater_trust import auth, signing

ATTACKER = str(Path(__file__).parent / "peers" / "attacker.py")
#: Seconds for the attacker to finish a phase, and for the sim to start (numba, on a shared machine).
PHASE_S = 120.0
SIM_START_S = 180.0


def start_sim(spawn, tmp_path: Path):
    params = {"threads": 1, "particle_budget": 2000, "frame_rate_hz": 20.0, "state_file": str(tmp_path / "sim.json")}
    args = [item for key, value in params.items() for item in ("-p", f"{key}:={value}")]
    return spawn(python_module("catchwater_sim.node", "--ros-args", *args), name="sim")


def _run_phase(work: Path, phase: str) -> list[dict]:
    (work / phase).write_text("go\n")
    done = work / f"{phase}.done"
    wait_until(done.exists, PHASE_S, f"the attacker's {phase} phase")
    return json.loads(done.read_text())


def _plain(world) -> tuple:
    return (world.revision, sorted((p.id, p.type, tuple(p.cell), p.orientation, p.owner) for p in world.parts))


def test_every_attack_is_refused_or_ignored_and_the_game_reaches_its_end(probe, spawn, tmp_path, clients):

    work = tmp_path / "attack"
    work.mkdir()
    results = probe.subscribe(CommandResult, topics.COMMAND_RESULT)
    game = start_game(
        spawn,
        tmp_path,
        size="[4,4,3]",
        rain_duration_s=6.0,
        score_wait_s=600.0,
        min_delivered_m3=0.01,
        rain_intensity_mm_per_h=10000.0,
    )
    sim = start_sim(spawn, tmp_path)
    attacker = spawn([sys.executable, ATTACKER, str(work)], name="attacker")
    wait_until((work / "attacker.ready").exists, PHASE_S, "the attacker to listen")
    alice, bob = joined("alice", tmp_path / "state"), joined("bob", tmp_path / "state")
    clients += [alice, bob]
    wait_phase(alice, Phase.BUILDING)
    assert alice.request(CommandKind.MOVE, delta=(0, 0, -1)).accepted
    assert alice.wait_result(alice.place("straight", (0, 0, 0), 0)).accepted
    assert bob.wait_result(bob.place("straight", (3, 3, 0), 0)).accepted
    last = bob.request(CommandKind.MOVE, delta=(0, 0, -1))
    assert last.accepted
    results.wait_for(lambda r: (r.player, r.seq) == (last.player, last.seq), what="the probe hearing bob's answer")
    wait_until(lambda: alice.world is not None and alice.world.revision == 2, what="world revision 2 at alice")
    # GameState follows World (a signature later): both clients must hold the state of revision 2 too.
    wait_until(
        lambda: all(c.game_state is not None and c.game_state.world_revision == 2 for c in (alice, bob)),
        what="the GameState of revision 2 at both clients",
    )
    world_before, state_before = _plain(alice.world), alice.game_state

    # The sim must be listening before the forgeries (a late joiner sees only each writer's last sample).
    wait_until(lambda: "world revision 2" in sim.output(), SIM_START_S, "the sim holding world revision 2")
    results.clear()  # from here on, an answer for a (player, seq) is the answer to an attack
    attempts = _run_phase(work, "building")
    answers = {}

    game_key = signing.Verifier(signing.GAME)

    asked: dict[tuple, int] = {}

    def answer(attempt):
        """The game's answer to ``attempt``: the n-th signed answer for its (player, seq) for the n-th attempt
        with that pair (the probe hears the attacker's forged CommandResults too: they do not count)."""
        key = (attempt["player"], attempt["seq"])
        n = asked[key] = asked.get(key, 0) + 1

        def nth():
            mine = [
                r
                for r in results.messages
                if (r.player, r.seq) == key and game_key.problem(r, topics.COMMAND_RESULT) is None
            ]
            return mine[n - 1] if len(mine) >= n else None

        return wait_until(nth, what=f"an answer to {attempt}").code

    for attempt in attempts:
        if "seq" in attempt:
            answers[attempt["attack"]] = ResultCode(answer(attempt)).name
        elif "code" in attempt:
            answers[attempt["attack"]] = JoinCode(attempt["code"]).name
    print(json.dumps(answers, indent=1))
    assert answers == {
        "join as 'aIice'": "NAME_TAKEN",
        "join as 'a1ice'": "NAME_TAKEN",
        "join as 'eve'": "BAD_KEY",
        "unsigned command with a 70 000-byte frame id": "MALFORMED",
        f"signed kind {CommandKind.LEAVE} with a NaN rotation (spectator)": "INVALID_ORIENTATION",
        f"signed kind {CommandKind.PLACE} with a NaN rotation (spectator)": "INVALID_ORIENTATION",
        f"signed kind {CommandKind.MOVE} with a NaN rotation (spectator)": "INVALID_ORIENTATION",
        "forged command (zero MAC) for a seated player": "BAD_MAC",
        "command for a seated player signed with mallory's key": "BAD_MAC",
        "replay of a legitimate command": "STALE_SEQ",
        "reordered: an older legitimate command after newer ones": "STALE_SEQ",
        "bit flip in a legitimate command's kind": "BAD_MAC",
        "bit flip in a legitimate command's seq": "BAD_MAC",
        "bit flip in a legitimate command's delta": "BAD_MAC",
        "bit flip in a legitimate command's mac": "BAD_MAC",
    }
    # Latched topics keep one sample per reader, so a burst of forgeries may reach a reader as fewer
    # messages; what must hold is that some arrived, all were dropped, and the state held is the game's:
    # the game published nothing since, so any forgery taken would be what the clients hold now.
    wait_until(lambda: alice.gate.dropped.get(topics.WORLD, 0) >= 1, what="alice dropping bad Worlds")
    wait_until(lambda: bob.gate.dropped.get(topics.GAME_STATE, 0) >= 1, what="bob dropping bad GameStates")
    wait_until(
        lambda: alice.gate.dropped.get(topics.COMMAND_RESULT, 0) + bob.gate.dropped.get(topics.COMMAND_RESULT, 0) >= 2,
        what="the forged CommandResults dropped",
    )
    print("dropped at alice:", alice.gate.dropped, "at bob:", bob.gate.dropped)
    assert _plain(alice.world) == _plain(bob.world) == world_before
    for client in (alice, bob):
        state = client.game_state
        assert (state.phase, state.turn, state.current_player) == (
            state_before.phase,
            state_before.turn,
            state_before.current_player,
        )
    assert game.alive() and sim.alive(), game.output()[-3000:] + sim.output()[-3000:]

    # The rain, and the attacks on what the sim and the game say during it.
    assert alice.wait_for(lambda: alice.is_my_turn(), 30)
    assert alice.request(CommandKind.REQUEST_RAIN).accepted
    wait_until(lambda: alice.scores is not None and alice.flows is not None, SIM_START_S, "the sim's Scores and flows")
    rain_attempts = _run_phase(work, "raining")
    assert [a["attack"] for a in rain_attempts][:2] == [
        "forged Scores: the first seat (not the sim's word) collects 500 m3",
        "Scores with rain_over and sim_time NaN",
    ]
    assert alice.wait_for(alice.is_over, SIM_START_S), f"the game did not end: {alice.game_state}"
    final = alice.game_state
    assert "500.000" not in final.result and final.decided_sim_time > 0, final.result
    assert game.alive() and sim.alive() and attacker.wait_exit(PHASE_S) == 0, attacker.output()[-3000:]
    # The receivers said what they dropped, naming the topic.
    game_log, sim_log = game.output(), sim.output()
    assert "dropped a message on /catchwater/scores" in game_log
    assert "dropped a message on /catchwater/world" in sim_log
    assert "dropped a message on /catchwater/rain" in sim_log
    # The three forged Scores were dropped (reliable, depth 10: all arrive); of FlowState (depth 1) at most the
    # one forgery: the sim's own messages all verify.
    assert alice.gate.dropped.get(topics.SCORES, 0) == 3, alice.gate.dropped
    assert alice.gate.dropped.get(topics.FLOWS, 0) <= 1, alice.gate.dropped


def test_a_join_answered_by_an_impostor_service_is_refused_by_the_client(probe, tmp_path):
    """Anyone can offer the join service; the client believes only an answer with the game's published key."""

    signing.publish_server_key(auth.KeyPair().public)  # the (real) game's key, as a game node writes it
    impostor = auth.KeyPair()

    def answer(request, response):
        response.accepted, response.player_id, response.seat = True, 1, 0
        response.server_public_key = list(impostor.public)
        return response

    probe.node.create_service(JoinGame, topics.JOIN, answer)
    client = GameClient("alice", state_dir=tmp_path / "state")
    try:
        with pytest.raises(ClientError, match="not the game's"):
            client.join(30.0)
        assert client.seat is None
    finally:
        client.close()
