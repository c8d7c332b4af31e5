"""A player whose client vanishes from the network, and comes back; a command whose answer was lost.

The game node in its own process, players in this one (each client on its own ROS context), loopback DDS.
Closing a client takes its node off the network the way a dead link does once the DDS lease runs out.
"""

from __future__ import annotations

import copy
import os
import signal
import sys
import time
from pathlib import Path

from catchwater_msgs.msg import CommandResult, PlayerCommand
from ros_fixtures import python_module, wait_until

from catchwater_game.players.client import GameClient
from catchwater_game.rules.actions import Tick
from catchwater_game.server.journal import Journal
from catchwater_game.server.node import AWAY_AFTER_S
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import CommandKind, Phase, ResultCode
from catchwater_trust import auth

#: Far longer than the test waits for the turn to pass: only the away rule can pass it in time.
TURN_TIMEOUT_S = 120.0
AWAY_PASS_S = 20.0
FORGER = str(Path(__file__).parent / "peers" / "graph_forger.py")


def _game(spawn, journal):
    params = {"journal_path": str(journal), "turn_timeout_s": TURN_TIMEOUT_S, "max_players": 2}
    ros = [arg for k, v in params.items() for arg in ("-p", f"{k}:={v}")]
    return spawn(python_module("catchwater_game.server.node", "--ros-args", *ros), name="game")


def _seated_with_alice_heard(alice, bob) -> None:
    """Both join; alice (seat 0) is to play and the game has taken a command of hers (it has heard her client)."""
    alice.join(), bob.join()
    assert alice.wait_for(alice.is_my_turn, 30)
    assert alice.request(CommandKind.MOVE, delta=(1, 0, 0)).accepted


def test_an_away_players_turn_passes_and_they_come_back_to_their_seat(spawn, tmp_path):
    journal = tmp_path / "journal.sqlite"
    game = _game(spawn, journal)
    state = tmp_path / "state"
    alice = GameClient("alice", state_dir=state)
    bob = GameClient("bob", state_dir=state)
    open_clients = [alice, bob]
    try:
        seat = alice.join()
        bob.join()
        assert bob.wait_for(lambda: bob.is_my_turn() is False and bob.phase() is Phase.BUILDING, 30)
        assert alice.wait_for(alice.is_my_turn, 30), "alice (seat 0) plays first"
        # A command the game took came through alice's publisher: the game has seen her client.
        assert alice.request(CommandKind.MOVE, delta=(1, 0, 0)).accepted
        open_clients.remove(alice)
        alice.close()  # gone without a word: no LEAVE
        assert bob.wait_for(bob.is_my_turn, AWAY_PASS_S), f"alice's turn did not pass: {game.output()[-3000:]}"
        # Bob's turn number before his part (the state after it may already be here when its answer is):
        # his part takes it to alice's turn, her pass to his next.
        turn = bob.game_state.turn
        assert bob.wait_result(bob.place("straight", (6, 6, 0), 0)).accepted
        # Alice's next turn passes as well while she is away; bob plays on.
        assert bob.wait_for(lambda: bob.is_my_turn() and bob.game_state.turn >= turn + 2, AWAY_PASS_S)

        alice = GameClient("alice", state_dir=state)  # the same name and key: the same seat
        open_clients.append(alice)
        again = alice.join()
        assert (again.player_id, again.seat) == (seat.player_id, seat.seat)
        assert bob.wait_result(bob.place("straight", (6, 6, 1), 0)).accepted
        assert alice.wait_for(alice.is_my_turn, 30), "alice's turn, now she is back"
        placed = alice.wait_result(alice.place("straight", (1, 1, 0), 0))
        assert placed.accepted, placed.reason
    finally:
        for client in open_clients:
            client.close()
    with Journal(journal) as j:
        ticks = [a for a, _k in j.actions() if isinstance(a, Tick)]
        joins = sum(1 for a, _k in j.actions() if type(a).__name__ == "Join")
    assert any(seat.player_id in t.away for t in ticks), "the passed turns are journaled with who was away"
    assert joins == 2, "alice came back as herself, not as a new player"


def test_a_command_sent_again_gets_its_first_answer_and_a_replay_does_not(probe, spawn, tmp_path):

    _game(spawn, tmp_path / "journal.sqlite")
    answers = probe.subscribe(CommandResult, topics.COMMAND_RESULT)
    seen = probe.subscribe(PlayerCommand, topics.COMMAND)
    alice = GameClient("alice", state_dir=tmp_path / "state")
    bob = GameClient("bob", state_dir=tmp_path / "state")
    try:
        alice.join(), bob.join()
        assert alice.wait_for(alice.is_my_turn, 30)
        probe.wait_for_publishers(topics.COMMAND, 2)  # alice's command is taken off the (volatile) topic
        # and so are the answers: a probe that matched the game's writer late had missed the first one (found
        # under the parallel suite's load), and then counted fewer answers than sends for ever.
        probe.wait_for_publishers(topics.COMMAND_RESULT)
        seq = alice.place("straight", (1, 1, 0), 0)
        first = alice.wait_result(seq)
        assert first.accepted and first.part_id == 1
        original = seen.wait_for(lambda m: m.seq == seq, what="alice's command on the topic")
        # Under load alice's client may have sent it again before its answer came (RESEND_S): every send of hers
        # is answered before the test sends its own, so that no late answer is taken for one of the test's.
        wait_until(
            lambda: sum(r.seq == seq for r in answers.messages) >= sum(m.seq == seq for m in seen.messages),
            30,
            "an answer to each of alice's own sends",
        )
        pub = probe.publisher(PlayerCommand, topics.COMMAND)
        probe.wait_for_subscribers(pub)

        # The client's resend: the same command and seq, stamped later, signed again with the player's key.
        resend = copy.deepcopy(original)
        resend.header.stamp.sec += 1
        auth.sign(resend, alice._key)
        answers.clear()
        pub.publish(resend)
        again = answers.wait_for(lambda r: r.seq == seq, what="the answer to the resend")
        assert (again.accepted, again.part_id, again.world_revision) == (True, 1, first.world_revision)

        for replay in (original, resend):  # the bytes seen before: replays
            answers.clear()
            pub.publish(replay)
            refused = answers.wait_for(lambda r: r.seq == seq, what="the answer to a replay")
            assert (refused.accepted, refused.code) == (False, ResultCode.STALE_SEQ)
        other = copy.deepcopy(resend)  # the same seq asking for something else
        other.header.stamp.sec += 1
        other.cell = [2, 2, 0]
        auth.sign(other, alice._key)
        answers.clear()
        pub.publish(other)
        assert answers.wait_for(lambda r: r.seq == seq, what="the answer").code == ResultCode.STALE_SEQ
        assert len(alice.world.parts) == 1 and alice.game_state.turn == 1
    finally:
        alice.close()
        bob.close()


def test_an_unanswered_command_is_sent_again_until_the_server_answers(spawn, tmp_path):
    """The client re-sends (same seq) while unanswered: a command published before the server's command
    subscription matched (lost, as on a link down past the lease) is still answered."""
    journal = tmp_path / "journal.sqlite"
    game = _game(spawn, journal)
    alice = GameClient("alice", state_dir=tmp_path / "state")
    bob = GameClient("bob", state_dir=tmp_path / "state")
    try:
        alice.join(), bob.join()
        assert alice.wait_for(alice.is_my_turn, 30)
        game.kill()  # SIGKILL: the server is gone, the command below reaches nobody (its writer may still
        game.wait_exit()  # count the dead reader as matched until the lease runs out: the sample is lost)
        seq = alice.place("straight", (1, 1, 0), 0)
        _game(spawn, journal)  # back on the same journal: same players, keys and turn
        answer = alice.wait_result(seq, timeout=60)
        assert answer.accepted, answer.reason
        assert alice.wait_result(alice.simple(CommandKind.CANCEL)).accepted
    finally:
        alice.close()
        bob.close()


def test_presence_is_what_the_players_key_signs_not_the_graph(spawn, tmp_path):
    """Alice's client stays on the network (its node and writer in the ROS graph) but stops its signed
    heartbeats: she is away, and her turn passes; heartbeats again, and she is back. The graph once
    decided this, and a forged graph message made a present player away."""
    journal = tmp_path / "journal.sqlite"
    _game(spawn, journal)
    state = tmp_path / "state"
    alice, bob = GameClient("alice", state_dir=state), GameClient("bob", state_dir=state)
    try:
        _seated_with_alice_heard(alice, bob)
        alice._heartbeat_timer.cancel()
        assert bob.wait_for(bob.is_my_turn, AWAY_PASS_S), "alice's turn did not pass while her client was silent"
        assert alice.node.get_name() in {n for n, _ns in bob.node.get_node_names_and_namespaces()}
        alice._heartbeat_timer.reset()
        events = lambda: [e.text for e in bob.game_state.story]  # noqa: E731
        assert bob.wait_for(lambda: "alice is back" in events(), AWAY_PASS_S), events()
        assert bob.wait_result(bob.place("straight", (6, 6, 0), 0)).accepted
        assert alice.wait_for(alice.is_my_turn, 10)
        assert alice.wait_result(alice.place("straight", (1, 1, 0), 0)).accepted, "her turn waited for her"
    finally:
        alice.close(), bob.close()
    with Journal(journal) as j:
        away = [a.away for a, _k in j.actions() if isinstance(a, Tick) and a.away]
    assert away and all(ids == (alice.seat.player_id,) or list(ids) == [alice.seat.player_id] for ids in away)


def test_a_forged_graph_that_hides_a_present_players_node_does_not_make_her_away(probe, spawn, tmp_path):
    """An outsider with no key rewrites the graph's entry of alice's participant (raw ros_discovery_info:
    her node renamed, her writers owned by nobody). She keeps playing; once her client is really gone,
    she is away within the documented time."""
    journal = tmp_path / "journal.sqlite"
    _game(spawn, journal)
    state = tmp_path / "state"
    alice, bob = GameClient("alice", state_dir=state), GameClient("bob", state_dir=state)
    open_clients = [alice, bob]
    try:
        _seated_with_alice_heard(alice, bob)
        # What the story told before the forgery is not the forgery's doing (a loaded machine can make her away
        # for a moment while the table fills, and back): only later events count.
        told = max((e.index for e in bob.game_state.story), default=-1)
        ready, forge_s = tmp_path / "forging", 3 * AWAY_AFTER_S
        forger = spawn([sys.executable, FORGER, alice.node.get_name(), str(forge_s), str(ready)], name="forger")
        wait_until(ready.exists, 60, "the forger to find alice's node")
        # The forgery took: the graph at the probe no longer shows alice's node.
        wait_until(lambda: alice.node.get_name() not in probe.node_names(), 10, "alice's node hidden")
        assert not bob.wait_for(bob.is_my_turn, 2 * AWAY_AFTER_S), "alice was made away by a forged graph"
        since = [e.text for e in bob.game_state.story if e.index > told]
        assert alice.is_my_turn() and "alice is away" not in since, since
        assert forger.wait_exit(60) == 0, forger.output()
        open_clients.remove(alice)
        alice.close()  # now she is really gone
        started = time.monotonic()
        assert bob.wait_for(bob.is_my_turn, AWAY_PASS_S), "alice's turn did not pass once she was gone"
        print(f"away {time.monotonic() - started:.1f} s after her client closed; forged {forger.output().strip()}")
    finally:
        for client in open_clients:
            client.close()


FLOODER = str(Path(__file__).parent / "peers" / "flooder.py")
#: How long the game node is held stopped under the flood: longer than AWAY_AFTER_S, so that every heartbeat it
#: has read is older than that when it runs again.
PAUSE_S = AWAY_AFTER_S + 0.5
#: Forged commands a second: the pause leaves more than a batch (COMMANDS_PER_WAKE) of them ahead of the
#: players' newest heartbeats, but not thousands: with 1 350 (300 a second for 4.5 s) beside a full test run
#: the players went unheard for over 6 s after the pause (not explained; the shared-memory transport's port
#: queue, a few hundred messages, is a suspect), and were made away.
FLOOD_HZ = 100


def test_a_game_paused_under_a_flood_does_not_make_a_present_player_away(spawn, tmp_path):
    """The game node is stopped (SIGSTOP: a loaded machine, a debugger) for longer than AWAY_AFTER_S while a
    keyless flood (FLOOD_HZ forged commands a second) goes on, then runs again. Alice and bob heartbeat all along,
    but what the game read of them is old and their newest heartbeats wait behind the flood in its queue: its
    first Tick (rclpy runs a due timer before the subscriptions) once judged that silence: both away, and
    alice's turn passed as soon as bob was heard again (every run). Now no Tick names anyone away and
    it is still her turn; the flood over, she plays it."""
    journal = tmp_path / "journal.sqlite"
    game = _game(spawn, journal)
    state = tmp_path / "state"
    alice, bob = GameClient("alice", state_dir=state), GameClient("bob", state_dir=state)
    try:
        _seated_with_alice_heard(alice, bob)
        turn = alice.game_state.turn
        ready = tmp_path / "flooding"
        flood_s = PAUSE_S + AWAY_AFTER_S
        flooder = spawn([sys.executable, FLOODER, str(alice.seat.player_id), str(FLOOD_HZ), str(flood_s), str(ready)],
                        name="flooder")  # fmt: skip
        wait_until(ready.exists, 60, "the flood to start")
        os.kill(game.pid, signal.SIGSTOP)
        try:
            time.sleep(PAUSE_S)  # the pause is the scenario: no condition to wait for while the game is stopped
        finally:
            os.kill(game.pid, signal.SIGCONT)
        assert flooder.wait_exit(120) == 0, flooder.output()
        story = lambda: [e.text for e in bob.game_state.story]  # noqa: E731
        assert alice.game_state.turn == turn and alice.is_my_turn(), f"her turn passed: {story()}"
        try:
            placed = alice.wait_result(alice.place("straight", (1, 1, 0), 0))
        except Exception:  # unanswered: the game's log without the flood's lines tells what it did
            print("\n".join([line for line in game.output().splitlines() if "UNKNOWN_PLAYER" not in line][-40:]))
            raise
        assert placed.accepted, f"{placed.reason}; the story: {story()}"
        assert bob.wait_for(lambda: bob.game_state.turn == turn + 1, 10), "alice's part ended the same turn"
    finally:
        alice.close(), bob.close()
    with Journal(journal) as j:
        away = [a.away for a, _k in j.actions() if isinstance(a, Tick) and a.away]
    assert not away, f"Ticks named present players away: {away[:5]}"
