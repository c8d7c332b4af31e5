"""A scripted player in its own OS process, speaking the real client interface.

    scripted_player.py NAME STATE_DIR PLAN_JSON [RAIN_AT_PARTS]

PLAN_JSON is a list of placements [part, [i, j, k], orientation]. The player
joins, then on each of its turns places the next one; every answer is printed
as one JSON line. With RAIN_AT_PARTS it then waits for the world to hold that
many parts and requests the rain. Exits 0 when the plan is done and the world
shows all its parts, 1 on a refused placement or rain request.
"""

from __future__ import annotations

import json
import os
import sys

from catchwater_game.client import GameClient
from catchwater_game.codes import CommandKind
from catchwater_msgs_py import env

TIMEOUT_S = 60.0


def main() -> int:
    name, state_dir, plan = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
    env.apply()
    with GameClient(name, state_dir=state_dir) as client:
        seat = client.join(float(os.environ.get("CATCHWATER_JOIN_TIMEOUT", TIMEOUT_S)))
        print(json.dumps({"joined": seat.player_id, "seat": seat.seat}), flush=True)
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
        if len(sys.argv) > 4:
            client.wait_for(lambda: len(client.world.parts) >= int(sys.argv[4]), TIMEOUT_S)
            result = client.wait_result(client.simple(CommandKind.REQUEST_RAIN))
            print(json.dumps({"rain": result.accepted, "reason": result.reason}), flush=True)
            if not result.accepted:
                return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
