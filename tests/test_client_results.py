"""What the client believes of its commands: a refusal of a replayed copy never overwrites an acceptance.

An outsider can replay a player's accepted command; the game answers the copy STALE_SEQ, signed, for the
same seq. The player's client had the acceptance already and must keep it (its recorded result once
flipped to refused). The answers here are real signed CommandResults, put through the client's own gate.
"""

from __future__ import annotations

from catchwater_msgs.msg import CommandResult

from catchwater_game.players.client import GameClient, Seat
from catchwater_model.world import Zone
from catchwater_msgs_py import stamps, topics
from catchwater_trust import signing


def _result(player: int, seq: int, accepted: bool, code: int):

    msg = CommandResult(player=player, seq=seq, accepted=accepted, code=code, reason="" if accepted else "stale")
    msg.header = stamps.header(1.0)
    return signing.Signer(signing.GAME).sign(msg, topics.COMMAND_RESULT)


def test_a_stale_seq_answer_to_a_replay_does_not_overwrite_the_acceptance(tmp_path):

    client = GameClient("alice", state_dir=tmp_path)
    try:
        client.seat = Seat(3, 0, Zone(3, (0, 0), (4, 8)), False)
        client._on_result(_result(3, 41, True, CommandResult.OK))
        client._on_result(_result(3, 41, False, CommandResult.STALE_SEQ))
        assert client.result(41).accepted
        client._on_result(_result(3, 42, False, CommandResult.NOT_YOUR_TURN))  # a refusal of its own stands
        client._on_result(_result(3, 42, True, CommandResult.OK))  # and a later acceptance (a resend) wins
        assert client.result(42).accepted
    finally:
        client.close()
