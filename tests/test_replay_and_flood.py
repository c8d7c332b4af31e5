"""Replay protection across a restart of the game node, and players answered through a flood, over real DDS."""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path

from catchwater_msgs.msg import CommandResult, PlayerCommand
from catchwater_msgs.srv import JoinGame
from players_support import joined, start_game, wait_phase
from ros_fixtures import wait_until

from catchwater_game.server import node as game_node
from catchwater_game.server.journal import Journal
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import NO_SEAT, JoinCode, Phase, ResultCode
from catchwater_trust import auth, signing

#: How often a replay goes out again until its answer is heard.
RESEND_S = 1.0
FLOODER = str(Path(__file__).parent / "peers" / "flooder.py")


def _signed_answer(results, cmd, after: int = 0, resend=None):
    """The game's signed answer to ``cmd``; ``resend`` publishes it again each second until one comes (a
    replay after a restart: until both ends of both matches are made, the command or its answer is lost)."""
    key = signing.Verifier(signing.GAME)
    sent_at = [time.monotonic()]

    def find():
        mine = [
            r
            for r in results.messages[after:]
            if (r.player, r.seq) == (cmd.player, cmd.seq) and key.problem(r, topics.COMMAND_RESULT) is None
        ]
        if not mine and resend is not None and time.monotonic() - sent_at[0] > RESEND_S:
            resend(cmd)
            sent_at[0] = time.monotonic()
        return mine[0] if mine else None

    return wait_until(find, what=f"the game's answer to seq {cmd.seq}")


def test_a_refused_but_verified_command_replayed_after_a_game_restart_is_stale(probe, spawn, tmp_path, clients):

    seen = probe.subscribe(PlayerCommand, topics.COMMAND)
    results = probe.subscribe(CommandResult, topics.COMMAND_RESULT)
    server = start_game(spawn, tmp_path, name="game-first")
    alice, bob = joined("alice", tmp_path / "state"), joined("bob", tmp_path / "state")
    clients += [alice, bob]
    wait_phase(alice, Phase.BUILDING)
    # The commands below are recorded off the (volatile) topic: both ends of each match must be made, the
    # players' writers too, or a command goes out before its writer knows the probe's reader and is lost to it.
    probe.wait_for_publishers(topics.COMMAND, 2)
    wait_until(lambda: all(c._commands.get_subscription_count() >= 2 for c in (alice, bob)), 30, "writers matched")
    # Bob's off-turn PLACE: signed, verified, refused (what a bot sends routinely just after its move).
    off_turn = bob.wait_result(bob.place("straight", (3, 3, 0), 0))
    assert off_turn.code == ResultCode.NOT_YOUR_TURN
    moved = alice.wait_result(alice.move((0, 0, -1)))  # and one accepted command, for comparison
    assert moved.accepted
    recorded = [
        seen.wait_for(lambda m, s=s: m.seq == s, what="the command on the topic") for s in (off_turn.seq, moved.seq)
    ]

    server.kill(signal.SIGKILL)
    server.wait_exit()
    stale_state = alice.game_state
    start_game(spawn, tmp_path, name="game-again")
    assert alice.wait_for(lambda: alice.game_state is not stale_state and alice.connected(), 60), "no restarted server"

    replayer = probe.publisher(PlayerCommand, topics.COMMAND)
    for cmd in recorded:
        before = len(results.messages)
        replayer.publish(cmd)
        answer = _signed_answer(results, cmd, after=before, resend=replayer.publish)
        assert (answer.accepted, answer.code) == (False, ResultCode.STALE_SEQ), answer.reason
    # Nothing changed, and the players go on.
    assert alice.game_state.current_player == alice.seat.player_id and alice.world.revision == 0
    assert alice.wait_result(alice.place("straight", (0, 0, 0), 0)).accepted
    assert bob.wait_result(bob.place("straight", (6, 6, 0), 0)).accepted


def test_players_are_all_answered_through_a_keyless_flood_and_joins_are_limited(probe, spawn, tmp_path, clients):

    start_game(spawn, tmp_path, max_spectators=4, join_burst=5, join_rate_per_s=0.001)
    alice, bob = joined("alice", tmp_path / "state"), joined("bob", tmp_path / "state")
    clients += [alice, bob]
    wait_phase(alice, Phase.BUILDING)
    ready = tmp_path / "flooding"
    flooder = spawn([sys.executable, FLOODER, str(alice.seat.player_id), "1000", "12", str(ready)], name="flooder")
    wait_until(ready.exists, 60, "the flood to start")

    answered = 0
    for turn in range(6):
        player = alice if turn % 2 == 0 else bob
        assert player.wait_result(player.move((0, 0, -1))).accepted
        column = (0, 0, turn // 2) if player is alice else (6, 6, turn // 2)
        assert player.wait_result(player.place("straight", column, 0)).accepted
        answered += 2
    assert flooder.wait_exit(120) == 0, flooder.output()
    sent = json.loads(flooder.output().strip().splitlines()[-1])
    print(f"flood {sent}; legitimate commands answered {answered}/{answered}")

    # Joins the rules refuse (a taken name, a full table) spend nothing: an outsider cannot use up the budget.
    def join(name, spectator=True):
        request = JoinGame.Request(name=name, spectator=spectator, client_public_key=list(auth.KeyPair().public))
        return JoinCode(probe.call(JoinGame, topics.JOIN, request).code).name

    assert {join("alice", spectator=False) for _ in range(20)} == {"NAME_TAKEN"}
    assert join("late", spectator=False) == "TABLE_FULL"
    # The gallery's budget (join_burst 5) is its own (the players' two joins spent the seats'), and only joins
    # that are taken spend it; the gallery keeps its four newest.
    codes = [join(f"watcher{n}") for n in range(7)]
    print("spectator joins:", codes)
    assert codes == ["OK"] * 5 + ["RATE_LIMITED"] * 2
    wait_until(
        lambda: (
            sorted(p.name for p in alice.game_state.players if p.seat == NO_SEAT)
            == [f"watcher{n}" for n in (1, 2, 3, 4)]
        ),
        30,
        "the gallery's four newest listed",
    )


def test_seated_players_are_answered_through_replayed_and_refused_floods_that_get_a_bounded_share(
    probe, spawn, tmp_path, clients
):
    """A captured command of alice's replayed at 1 kHz (STALE_SEQ each time) and a spectator's own signed
    commands at 1 kHz (each refused): every seated player's command is answered, the floods get no more
    answers than their budgets allow, and every refused seq is spent in the journal all the same.
    bench/bench_flood.py --mode replay --mode spectator times the same floods."""

    results = probe.subscribe(CommandResult, topics.COMMAND_RESULT)
    journal = tmp_path / "journal.sqlite"
    start_game(spawn, tmp_path)
    alice, bob = joined("alice", tmp_path / "state"), joined("bob", tmp_path / "state")
    clients += [alice, bob]
    wait_phase(alice, Phase.BUILDING)
    probe.wait_for_publishers(topics.COMMAND_RESULT)
    floods, seconds = {}, 10

    def flood(mode):
        ready = tmp_path / f"flooding-{mode}"
        argv = [sys.executable, FLOODER, str(alice.seat.player_id), "1000", str(seconds), str(ready)]
        floods[mode] = spawn([*argv, "--mode", mode, "--state", str(tmp_path / "keys")], name=mode)
        return ready

    captured = flood("replay")
    deadline = time.monotonic() + 60
    while not captured.exists():  # the replayer captures the first of alice's commands it sees
        assert time.monotonic() < deadline, "the replayer captured none of alice's commands"
        for step in ((1, 0, 0), (-1, 0, 0)):  # within the rules' command rate (10/s)
            moved = alice.wait_result(alice.move(step))
            assert moved.accepted, moved.reason
            alice.wait_for(captured.exists, 0.5)
    wait_until(flood("spectator").exists, 60, "the spectator's flood to start")
    turns, placed_by = 0, {alice.seat.player_id: 0, bob.seat.player_id: 0}
    # Each player's commands stay within the rules' burst (20) without waiting: 8 turns each at most. Whose
    # turn it is comes from the game: on a loaded machine the flood can keep a seated player's heartbeats from
    # the game for the 3 s that make him away, and his turn passes (a known gap: docs/security.md).
    while turns < 2 or (turns < 16 and all(proc.alive() for proc in floods.values())):
        wait_until(lambda: alice.is_my_turn() or bob.is_my_turn(), 30, "a seated player's turn")
        player = alice if alice.is_my_turn() else bob
        turn = player.game_state.turn
        n = placed_by[player.seat.player_id]
        assert player.wait_result(player.move((1, 0, 0) if n % 2 == 0 else (-1, 0, 0))).accepted
        cell = (n % 4, n // 4, 0) if player is alice else (n % 4 + 4, n // 4 + 4, 0)
        placed = player.wait_result(player.place("straight", cell, 0))
        assert placed.accepted, placed.reason
        placed_by[player.seat.player_id] += 1
        wait_until(lambda p=player, t=turn: p.game_state.turn > t, 30, "the next turn")
        turns += 1
    sent = {}
    for mode, proc in floods.items():
        assert proc.wait_exit(60) == 0, proc.output()
        sent[mode] = json.loads(proc.output().strip().splitlines()[-1])
    spectator, last_seq = sent["spectator"]["player"], sent["spectator"]["last_seq"]
    # Every refused seq is spent durably, answered or not (one journal write a batch).
    wait_until(lambda: Journal(journal).spent_seqs().get(spectator) == last_seq, 30, "the spectator's last seq spent")

    stale = sum(1 for r in results.messages if r.player == alice.seat.player_id and r.code == ResultCode.STALE_SEQ)
    refused = sum(1 for r in results.messages if r.player == spectator)
    longest = max(figures["elapsed_s"] for figures in sent.values()) + 5.0  # the floods and the last answers
    stale_budget = game_node.STALE_BURST_PER_PLAYER + game_node.STALE_ANSWERS_PER_PLAYER_PER_S * longest
    refused_budget = game_node.REFUSED_BURST_PER_PLAYER + game_node.REFUSED_ANSWERS_PER_PLAYER_PER_S * longest
    print(f"floods {sent}; answered: {stale} replays (budget {stale_budget:.0f}), {refused} refusals "
          f"(budget {refused_budget:.0f})")  # fmt: skip
    assert sent["replay"]["sent"] > 5 * stale_budget and sent["spectator"]["sent"] > 5 * refused_budget, sent
    assert 0 < stale <= stale_budget and 0 < refused <= refused_budget
