"""A greedy bot in its own process that also writes down what it saw, for the multi-host tests and bench.

    lan_bot.py NAME STATE_DIR REPORT_JSON SEED RAIN_AFTER MAX_PARTS THINK_S

Plays through the real client (catchwater_game.players.bots.BotPlayer) until the game is over, then writes
REPORT_JSON (also when stopped before the end): its player id and when it got its seat; every answer the
server gave it (seq, accepted, code, part id, revision); when each command was sent; when each World revision
and each GameState (its turn) arrived; and when its command link to the server came and went (the client's
DDS match). All times are this machine's wall clock, which every "host" shares.
"""

from __future__ import annotations

import json
import random
import sys
import threading
import time

import peer_env  # tests/peers, beside this script

from catchwater_game.players import bots
from catchwater_game.players.client import GameClient
from catchwater_msgs_py import topics

LINK_POLL_S = 0.02


def main() -> int:
    peer_env.apply(sys.argv)
    name, state_dir, report_path = sys.argv[1], sys.argv[2], sys.argv[3]
    seed, rain_after, max_parts = (int(v) for v in sys.argv[4:7])
    think_s = float(sys.argv[7])
    client = GameClient(name, state_dir=state_dir, node_prefix="bot")
    sent: dict[int, float] = {}
    worlds: list[tuple[int, float]] = []
    states: list[tuple[int, float]] = []
    links: list[tuple[float, bool]] = []
    send = client.send

    def timed_send(kind, **fields):
        at = time.time()
        seq = send(kind, **fields)
        sent[seq] = at
        return seq

    client.send = timed_send
    client.listen(topics.WORLD, lambda msg: worlds.append((int(msg.revision), time.time())))
    client.listen(topics.GAME_STATE, lambda msg: states.append((int(msg.turn), time.time())))
    done = threading.Event()

    def watch_link():
        state = None
        while not done.is_set():
            now = client.connected()
            if now != state:
                links.append((time.time(), now))
                state = now
            done.wait(LINK_POLL_S)

    report = {"player": None, "joined_at": None, "result": None}

    def write_report() -> None:
        """What it saw so far: at the game's end, or when stopped before it (a test that gave up on it)."""
        results = {
            str(seq): [bool(r.accepted), int(r.code), int(r.part_id), int(r.world_revision)]
            for seq, r in client.results().items()
        }
        report.update(
            results=results, sent={str(k): v for k, v in sent.items()}, worlds=worlds, states=states, links=links
        )
        with open(report_path, "w") as f:
            json.dump(report, f)

    try:
        seat = client.join(60.0)
        report.update(player=seat.player_id, joined_at=time.time())
        print(f"{name}: joined as player {seat.player_id}", flush=True)
        watcher = threading.Thread(target=watch_link, daemon=True)
        watcher.start()
        player = bots.BotPlayer(
            client,
            bots.greedy_strategy,
            random.Random(seed),
            rain_after=rain_after,
            max_parts=max_parts,
            think_s=think_s,
            log=lambda line: print(f"{time.time():.3f} {name}: {line}", flush=True),
        )
        final = player.play()
        done.set()
        watcher.join()
        report["result"] = final.result if final is not None else None
        print(f"{name}: game over: {report['result']}", flush=True)
    finally:
        done.set()
        write_report()
        client.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
