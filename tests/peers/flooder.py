"""A flood of commands, in its own OS process.

    flooder.py PLAYER_ID RATE_HZ DURATION_S [READY_FILE] [--mode forged|replay|spectator] [--state DIR]

``RATE_HZ`` commands a second for ``DURATION_S`` from one DDS writer, paced on the monotonic clock:

* ``forged`` (no key): PlayerCommands for ``PLAYER_ID`` (a real player's id: the costly case, every one
  needs a MAC check) with a random MAC; a tenth of them name an unknown player instead.
* ``replay`` (no key): the first command of ``PLAYER_ID`` seen on the topic, published again and again
  (verified, then STALE_SEQ every time).
* ``spectator``: joins as the spectator "flood" (keys in ``--state``) and sends its own validly signed
  MOVEs, each a new seq the rules refuse.

Prints one JSON line with what it sent.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

import rclpy
from catchwater_msgs.msg import PlayerCommand
from rclpy.executors import SingleThreadedExecutor

from catchwater_game.players.client import GameClient
from catchwater_msgs_py import env, qos, topics
from catchwater_msgs_py.codes import CommandKind


def _paced(send, rate: float, duration: float) -> dict:
    sent, period, start = 0, 1.0 / rate, time.monotonic()
    while time.monotonic() - start < duration:
        send(sent)
        sent += 1
        pause = start + sent * period - time.monotonic()
        if pause > 0:
            time.sleep(pause)
    elapsed = time.monotonic() - start
    return {"sent": sent, "elapsed_s": round(elapsed, 3), "rate_hz": round(sent / elapsed, 1)}


def _wait(predicate, what: str, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise SystemExit(f"flooder: no {what} after {timeout:.0f} s")
        time.sleep(0.02)


def _keyless(player: int, rate: float, duration: float, ready: Path | None, replay: bool) -> dict:
    rclpy.init()
    node = rclpy.create_node("flooder")
    pub = node.create_publisher(PlayerCommand, topics.COMMAND, qos.for_topic(topics.COMMAND))
    captured: list = []
    if replay:
        node.create_subscription(
            PlayerCommand, topics.COMMAND,
            lambda m: captured or m.player != player or m.kind == PlayerCommand.HEARTBEAT or captured.append(m),
            qos.for_topic(topics.COMMAND),
        )  # fmt: skip
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
    _wait(lambda: pub.get_subscription_count() >= 1, "game reading the command topic")
    if replay:
        _wait(lambda: captured, f"command of player {player} to capture")
    if ready is not None:
        ready.write_text("flooding\n")

    def forged(n: int) -> None:
        cmd = PlayerCommand(player=player if n % 10 else 4_000_000 + n, seq=n + 1, kind=PlayerCommand.MOVE)
        cmd.delta = [0, 0, 1]
        cmd.mac = list(os.urandom(32))
        pub.publish(cmd)

    sent = _paced((lambda n: pub.publish(captured[0])) if replay else forged, rate, duration)
    if replay:
        executor.shutdown()  # the spin ends before the node goes
        spinner.join()
    node.destroy_node()
    rclpy.try_shutdown()
    return sent


def _spectator(rate: float, duration: float, ready: Path | None, state: Path) -> dict:

    client = GameClient("flood", spectator=True, state_dir=state, node_prefix="flooder")
    try:
        client.join()
        _wait(lambda: client._commands.get_subscription_count() >= 1, "game reading the command topic")
        if ready is not None:
            ready.write_text("flooding\n")
        seqs = [0]  # the last MOVE's seq (not the client's last: a heartbeat after it takes a later one)
        sent = _paced(lambda n: seqs.__setitem__(0, client.send(CommandKind.MOVE, delta=(0, 0, 1))), rate, duration)
        return {**sent, "player": client.seat.player_id, "last_seq": seqs[0]}
    finally:
        client.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("player", type=int)
    parser.add_argument("rate", type=float)
    parser.add_argument("duration", type=float)
    parser.add_argument("ready", nargs="?", type=Path)
    parser.add_argument("--mode", choices=("forged", "replay", "spectator"), default="forged")
    parser.add_argument("--state", type=Path, help="key folder of the spectator")
    args = parser.parse_args()
    env.apply()
    if args.mode == "spectator":
        sent = _spectator(args.rate, args.duration, args.ready, args.state or Path(os.getcwd()))
    else:
        sent = _keyless(args.player, args.rate, args.duration, args.ready, args.mode == "replay")
    print(json.dumps(sent), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
