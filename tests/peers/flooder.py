"""A keyless flood of commands, in its own OS process.

    flooder.py PLAYER_ID RATE_HZ DURATION_S [READY_FILE]

Publishes PlayerCommands for ``PLAYER_ID`` (a real player's id: the costly
case, every one needs a MAC check) with a random MAC, ``RATE_HZ`` a second
for ``DURATION_S``, from one DDS writer, paced on the monotonic clock. A
tenth of them name an unknown player instead. Prints one JSON line with
what it sent.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import rclpy
from catchwater_msgs.msg import PlayerCommand

from catchwater_msgs_py import env, qos, topics


def main() -> int:
    player, rate, duration = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
    ready = Path(sys.argv[4]) if len(sys.argv) > 4 else None
    env.apply()
    rclpy.init()
    node = rclpy.create_node("flooder")
    pub = node.create_publisher(PlayerCommand, topics.COMMAND, qos.for_topic(topics.COMMAND))
    deadline = time.monotonic() + 60
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.02)
    if ready is not None:
        ready.write_text("flooding\n")
    sent, period, start = 0, 1.0 / rate, time.monotonic()
    while time.monotonic() - start < duration:
        cmd = PlayerCommand(player=player if sent % 10 else 4_000_000 + sent, seq=sent + 1, kind=PlayerCommand.MOVE)
        cmd.delta = [0, 0, 1]
        cmd.mac = list(os.urandom(32))
        pub.publish(cmd)
        sent += 1
        pause = start + sent * period - time.monotonic()
        if pause > 0:
            time.sleep(pause)
    elapsed = time.monotonic() - start
    print(json.dumps({"sent": sent, "elapsed_s": round(elapsed, 3), "rate_hz": round(sent / elapsed, 1)}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
