"""``catchwater bag play BAG [--rate R]``: re-publish a recorded session onto its topics with its timing.

Every topic of the bag gets a publisher of its recorded type, with the project's QoS for it (latched
topics stay latched, so a viewer that joins later still gets the world), or, for a topic the project does
not know, the reliability and durability the bag says it was offered with. Messages go out as the
recorded CDR bytes, in log-time order, each at its recorded offset from the first divided by ``rate``.

Nothing else may publish the same topics meanwhile: play a bag with no game or simulation running.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from catchwater_bag import bag, schemas
from catchwater_msgs_py import node_main, qos

NODE_NAME = "bag_player"
#: Seconds between creating the publishers and the first message, for subscribers to match them.
DEFAULT_START_DELAY_S = 1.0
#: Depth of each publisher's history for a topic the project does not know.
DEFAULT_DEPTH = 10


def playback_qos(topic: str, recorded: list[dict]) -> QoSProfile:
    """The project's QoS for ``topic``, else the recorded offer's reliability and durability."""
    try:
        return qos.for_topic(topic)
    except KeyError:
        offered = recorded[0] if recorded else {}
        reliable = offered.get("reliability", "reliable") == "reliable"
        latched = offered.get("durability", "volatile") == "transient_local"
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=1 if latched else DEFAULT_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )


def play(node, bag_path: Path, rate: float = 1.0, start_delay_s: float = DEFAULT_START_DELAY_S) -> dict[str, int]:
    """Publish every message of the bag from ``node`` at its recorded pace; returns messages sent per topic."""
    if not rate > 0:
        raise ValueError(f"rate must be positive, got {rate!r}")
    publishers = {}
    for topic, info in bag.topics(bag_path).items():
        publishers[topic] = node.create_publisher(
            schemas.message_class(info["type"]), topic, playback_qos(topic, info["qos"])
        )
    time.sleep(start_delay_s)
    sent = dict.fromkeys(publishers, 0)
    first_ns = None
    started = time.monotonic()
    for message in bag.read(bag_path):
        if first_ns is None:
            first_ns = message.log_time_ns
        due = started + (message.log_time_ns - first_ns) / 1e9 / rate
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        publishers[message.topic].publish(message.data)
        sent[message.topic] += 1
    return sent


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="catchwater bag play", description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path, help="bag directory (or its .mcap file)")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed: 2 plays twice as fast")
    parser.add_argument("--start-delay", type=float, default=DEFAULT_START_DELAY_S, help="seconds before the first")
    parser.add_argument("--multi-host", action="store_true", help="discover peers on the network, not only here")
    args = parser.parse_args(argv)
    if not args.rate > 0:
        parser.error(f"--rate must be positive, got {args.rate}")
    try:
        bag.topics(args.bag)
    except bag.BagError as exc:
        print(f"catchwater bag play: {exc}", file=sys.stderr)
        return 2

    def play_all(node) -> None:
        sent = play(node, args.bag, args.rate, args.start_delay)
        print(f"played {sum(sent.values())} messages on {len(sent)} topics from {args.bag}", flush=True)
        time.sleep(args.start_delay)  # reliable messages still in flight reach their readers

    host = [node_main.MULTI_HOST_FLAG] if args.multi_host else []
    argv = ["catchwater-bag-play", *host]
    return node_main.run(lambda: rclpy.create_node(NODE_NAME), "catchwater bag play", argv=argv, work=play_all)


if __name__ == "__main__":
    sys.exit(main())
