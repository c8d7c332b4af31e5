"""A scripted player in its own OS process, speaking the real client interface.

    scripted_player.py NAME STATE_DIR PLAN_JSON [RAIN_AT_PARTS | pass]

PLAN_JSON is a list of placements [part, [i, j, k], orientation]. The player
joins, then on each of its turns places the next one; every answer is printed
as one JSON line. With RAIN_AT_PARTS it then waits for the world to hold that
many parts and requests the rain. With ``pass`` it passes each of its turns
after the plan (a round of passes starts the rain) until the game is over, and
prints the final result. Exits 0 when the plan is done and the world shows all
its parts, 1 on a refused placement, pass or rain request.
"""

from __future__ import annotations

import json
import os
import sys

from catchwater_game.players.client import GameClient
from catchwater_msgs_py import env
from catchwater_msgs_py.codes import CommandKind

TIMEOUT_S = 60.0


def main() -> int:
    name, state_dir, plan = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
    env.apply()
    with GameClient(name, state_dir=state_dir) as client:
        seat = client.join(float(os.environ.get("CATCHWATER_JOIN_TIMEOUT", TIMEOUT_S)))
        print(json.dumps({"joined": seat.player_id, "seat": seat.seat}), flush=True)
        if sys.argv[4:] == ["pass"]:  # ready at once: building starts when both are seated
            result = client.wait_result(client.simple(CommandKind.READY))
            print(json.dumps({"ready": result.accepted, "reason": result.reason}), flush=True)
        for part, cell, orient in plan:
            client.wait_for(client.is_my_turn, TIMEOUT_S)
            turn = client.game_state.turn
            result = client.wait_result(client.place(part, cell, orient))
            print(
                json.dumps(
                    {"part": part, "accepted": result.accepted, "reason": result.reason, "part_id": result.part_id}
                ),
                flush=True,
            )
            if not result.accepted:
                return 1
            client.wait_for(lambda t=turn: client.game_state.turn > t, TIMEOUT_S)
        mine = lambda: sum(p.owner == seat.player_id for p in client.world.parts) >= len(plan)  # noqa: E731
        client.wait_for(mine, TIMEOUT_S)
        if sys.argv[4:] == ["pass"]:
            return pass_until_over(client)
        if len(sys.argv) > 4:
            client.wait_for(lambda: len(client.world.parts) >= int(sys.argv[4]), TIMEOUT_S)
            result = client.wait_result(client.simple(CommandKind.REQUEST_RAIN))
            print(json.dumps({"rain": result.accepted, "reason": result.reason}), flush=True)
            if not result.accepted:
                return 1
    return 0


def pass_until_over(client: GameClient) -> int:
    building = lambda: client.is_my_turn() and not client.game_state.raining  # noqa: E731
    while not client.is_over():
        # In the rain a pass would only hand the turn round and round: the turn times out instead.
        if not client.wait_for(lambda: client.is_over() or building(), TIMEOUT_S):
            continue
        if client.is_over():
            break
        turn = client.game_state.turn
        result = client.wait_result(client.simple(CommandKind.PASS))
        print(json.dumps({"pass": result.accepted, "reason": result.reason}), flush=True)
        if not result.accepted and not client.is_over():
            return 1
        client.wait_for(lambda t=turn: client.is_over() or client.game_state.turn > t, TIMEOUT_S)
    state = client.game_state
    print(json.dumps({"over": True, "winner": state.winner, "result": state.result}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
