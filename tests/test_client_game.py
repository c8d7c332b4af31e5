"""The client library against the real game node: join and rejoin, signed sequenced commands, placing."""

from __future__ import annotations

import signal
import stat
import time

import pytest
from catchwater_msgs.msg import CommandResult, PlayerCommand
from players_support import joined, start_game, wait_phase
from ros_fixtures import wait_until

from catchwater_game.ops.launcher import entry_point
from catchwater_game.players.client import ClientError, GameClient, JoinRefused
from catchwater_model.parts import CATALOGUE
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import CommandKind, JoinCode, Phase, ResultCode


def test_join_keeps_the_key_on_disk_and_a_rejoin_gets_the_seat_back(spawn, tmp_path, clients):
    start_game(spawn, tmp_path)
    state = tmp_path / "state"
    alice = joined("alice", state)
    clients.append(alice)
    first = alice.seat
    assert (first.seat, first.spectator) == (0, False)
    key_file = state / "players" / "alice.key"
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600

    alice.close()
    clients.remove(alice)
    again = joined("alice", state)
    clients.append(again)
    assert (again.seat.player_id, again.seat.seat) == (first.player_id, first.seat)

    impostor = GameClient("alice", state_dir=tmp_path / "elsewhere")
    clients.append(impostor)
    with pytest.raises(JoinRefused) as refused:
        impostor.join()
    assert refused.value.code == JoinCode.NAME_TAKEN

    bob = joined("bob", state)
    clients.append(bob)
    assert bob.seat.seat == 1 and bob.seat.zone != again.seat.zone
    wait_phase(again, Phase.BUILDING)
    result = again.request(CommandKind.MOVE, delta=(0, 0, -1))
    assert result.accepted, result.reason


def test_a_tampered_or_replayed_command_is_refused_and_seq_keeps_rising_across_restarts(
    probe, spawn, tmp_path, clients
):

    start_game(spawn, tmp_path)
    seen = probe.subscribe(PlayerCommand, topics.COMMAND)
    answers = probe.subscribe(CommandResult, topics.COMMAND_RESULT)
    alice, bob = joined("alice", tmp_path / "state"), joined("bob", tmp_path / "state")
    clients += [alice, bob]
    wait_phase(alice, Phase.BUILDING)
    probe.wait_for_publishers(topics.COMMAND, 2)  # alice's command is taken off the (volatile) topic
    probe.wait_for_publishers(topics.COMMAND_RESULT)  # and the game's answers too

    seq = alice.move((0, 0, -1))
    assert alice.wait_result(seq).accepted
    original = seen.wait_for(lambda m: m.seq == seq, what="alice's command on the topic")
    publisher = probe.publisher(PlayerCommand, topics.COMMAND)
    probe.wait_for_subscribers(publisher)

    publisher.publish(original)  # the same bytes again: a replay
    replay = answers.wait_for(lambda r: r.seq == seq and not r.accepted, what="the replay's refusal")
    assert replay.code == ResultCode.STALE_SEQ

    forged = PlayerCommand(
        header=original.header, player=original.player, seq=seq + 1, kind=original.kind, delta=[0, 0, -1]
    )
    forged.mac = original.mac  # a MAC that was made for other bytes
    publisher.publish(forged)
    assert answers.wait_for(lambda r: r.seq == seq + 1, what="the forgery's refusal").code == ResultCode.BAD_MAC

    alice.close()
    clients.remove(alice)
    restarted = joined("alice", tmp_path / "state")
    clients.append(restarted)
    later = restarted.move((0, -1, 0))
    assert later > seq + 1 and restarted.wait_result(later).accepted


def test_place_puts_the_part_in_the_world_and_passes_the_turn(spawn, tmp_path, clients):
    start_game(spawn, tmp_path)
    alice, bob = joined("alice", tmp_path / "state"), joined("bob", tmp_path / "state")
    clients += [alice, bob]
    wait_phase(alice, Phase.BUILDING)
    assert alice.is_my_turn() and not bob.is_my_turn()

    early = bob.wait_result(bob.place("straight", (5, 5, 0), 0))
    assert (early.accepted, early.code) == (False, ResultCode.NOT_YOUR_TURN)
    assert bob.last_rejection.seq == early.seq

    result = alice.wait_result(alice.place("elbow", (1, 2, 0), 5))
    assert result.accepted, result.reason
    assert alice.wait_for(lambda: alice.world is not None and alice.world.revision >= result.world_revision, 10)
    (part,) = [p for p in alice.world.parts if p.id == result.part_id]
    assert (part.type, list(part.cell), part.orientation, part.owner) == (
        CATALOGUE["elbow"].code,
        [1, 2, 0],
        5,
        alice.seat.player_id,
    )
    assert bob.wait_for(bob.is_my_turn, 10)


def test_the_game_goes_on_when_the_game_server_is_killed_and_restarted(spawn, tmp_path, clients):
    server = start_game(spawn, tmp_path, name="game-first")
    alice, bob = joined("alice", tmp_path / "state"), joined("bob", tmp_path / "state")
    clients += [alice, bob]
    wait_phase(alice, Phase.BUILDING)
    placed = alice.wait_result(alice.place("straight", (0, 0, 0), 0))
    assert placed.accepted

    server.kill(signal.SIGKILL)
    server.wait_exit()
    with pytest.raises(ClientError):
        bob.request(CommandKind.PLACE, timeout=1.0, part_type=1, cell=(6, 6, 0))  # nobody answers meanwhile
    stale_state = bob.game_state
    start_game(spawn, tmp_path, name="game-again")
    # The restarted server republishes its latched state from the journal: then it is matched.
    assert bob.wait_for(lambda: bob.game_state is not stale_state and bob.connected(), 30), "no restarted server"
    assert bob.game_state.current_player == bob.seat.player_id
    result = bob.wait_result(bob.place("straight", (6, 6, 0), 0))
    assert result.accepted, result.reason  # no rejoin: the journal kept bob's key, seat and turn
    assert result.world_revision == placed.world_revision + 1


def test_a_killed_bot_restarts_rejoins_its_seat_and_plays_on(spawn, tmp_path, clients):

    start_game(spawn, tmp_path)
    alice = joined("alice", tmp_path / "alice")
    clients.append(alice)
    bot_argv = entry_point(
        "catchwater",
        "catchwater_game.ops.cli",
        "bot",
        "--name",
        "robo",
        "--strategy",
        "greedy",
        "--state-dir",
        str(tmp_path / "robo"),
    )
    bot = spawn(bot_argv, name="robo-first")
    wait_phase(alice, Phase.BUILDING)
    robo = next(pid for pid, name in alice.player_names().items() if name == "robo")

    def robo_parts() -> int:
        world = alice.world
        return 0 if world is None else sum(1 for p in world.parts if p.owner == robo)

    assert alice.wait_result(alice.place("straight", (0, 0, 0), 0)).accepted
    assert alice.wait_for(lambda: robo_parts() == 1, 30), bot.output()[-2000:]
    bot.kill(signal.SIGKILL)
    bot.wait_exit()

    assert alice.wait_result(alice.place("straight", (0, 1, 0), 0)).accepted  # robo's turn now, robo is gone
    again = spawn(bot_argv, name="robo-again")
    wait_until(lambda: f"joined as player {robo}" in again.output(), 60, "robo back in its seat, not a new player")
    # Silent for 3 s, robo was away and its turn may have passed to alice: she plays on until robo has.
    deadline, column = time.monotonic() + 30, 2
    while robo_parts() < 2:
        assert time.monotonic() < deadline, again.output()[-2000:]
        if alice.is_my_turn():
            result = alice.wait_result(alice.place("straight", (0, column, 0), 0))
            # Her state can be a turn behind: robo, back, may have got the turn as she sent it.
            assert result.accepted or result.code == ResultCode.NOT_YOUR_TURN, result.reason
            column += int(result.accepted)
        alice.wait_for(lambda: robo_parts() == 2 or alice.is_my_turn(), 5)
