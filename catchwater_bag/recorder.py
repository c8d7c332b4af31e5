"""``catchwater record``: the game's topics, as they appear, into a rosbag2-compatible MCAP bag.

rosbag2 is not on PyPI, so this is the project's own recorder, writing what ``ros2 bag record -s mcap``
would (:mod:`catchwater_bag.bag`). Subscriptions take the raw CDR bytes (``raw=True``): nothing is
deserialised, so recording costs little CPU and stores the bytes exactly as published. The graph is
polled every :data:`DISCOVERY_PERIOD_S` for new topics. Each topic is subscribed with the project's QoS
for it (:mod:`catchwater_msgs_py.qos`: latched topics transient-local, so their current value is recorded
even if it was published before the recorder started) with a deeper history, so a busy moment does not
drop reliable messages.

Anyone on the domain can publish anything, so the recorder bags only the game's own topics
(:data:`catchwater_msgs_py.topics.TYPES`), each as its own type (a publisher of another type on a game
topic does not match; an invented topic is refused with a warning), and at most
:data:`MAX_BYTES_PER_S` of each topic a second (the particle clouds :data:`MAX_CLOUD_BYTES_PER_S`), a
token bucket with one second's burst: a message beyond it is counted and not written. A default game
sends about 0.1 MB/s of state and 4.8 MB/s of clouds (10 000 points × 16 bytes at 30 frames a second).

SIGINT and SIGTERM close the bag cleanly (summary, footer, ``metadata.yaml``); after a kill -9, recover
the file with ``catchwater bag recover``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile

from catchwater_bag import schemas
from catchwater_bag.bag import INFINITE, BagError, BagWriter
from catchwater_msgs_py import node_main, qos, topics
from catchwater_trust.budget import TokenBucket

NODE_NAME = "recorder"
#: How often the graph is searched for new topics, seconds.
DISCOVERY_PERIOD_S = 0.25
#: History kept per subscription: reliable topics are never dropped while the writer catches up.
RECORD_DEPTH = 200
#: Most bytes a second one topic may add to the bag, and the particle clouds' (see the module docstring).
MAX_BYTES_PER_S = 1_000_000
MAX_CLOUD_BYTES_PER_S = 10_000_000


def qos_dict(profile: QoSProfile) -> dict:
    """A QoS profile as rosbag2 writes it into ``offered_qos_profiles``."""

    def duration(d) -> dict:
        ns = int(d.nanoseconds)
        return dict(INFINITE) if ns <= 0 or ns >= 2**63 - 1 else {"sec": ns // 10**9, "nsec": ns % 10**9}

    return {
        "history": profile.history.name.lower(),
        "depth": int(profile.depth),
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": duration(profile.deadline),
        "lifespan": duration(profile.lifespan),
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": duration(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def recording_qos(name: str) -> QoSProfile:
    """What the recorder asks for on the game's topic ``name``: the project's profile, deeper."""
    base = qos.for_topic(name)
    reliability, durability = base.reliability, base.durability
    depth = 1 if durability == DurabilityPolicy.TRANSIENT_LOCAL else RECORD_DEPTH
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability, durability=durability)


class Recorder(Node):
    """Subscribes to every topic under ``namespace`` and writes each message's bytes to one bag."""

    def __init__(self, output: Path, namespace: str = topics.NAMESPACE, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._prefix = namespace.rstrip("/") + "/"
        self.bag = BagWriter(output)
        self._recording: dict[str, object] = {}
        self._budgets: dict[str, TokenBucket] = {}
        self._refused: set[str] = set()
        self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self._discover()
        self.get_logger().info(f"recording every {self._prefix}* topic of the game to {self.bag.path}")

    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if not name.startswith(self._prefix) or name in self._recording or name in self._refused:
                continue
            type_name = topics.TYPES.get(name)
            if type_name is None:
                self._refuse(name, "not one of the game's topics")
                continue
            if type_name not in types:
                continue  # only a writer of another type so far: it cannot match, the game's may come
            try:
                msg_type = schemas.message_class(type_name)
            except schemas.SchemaError as exc:
                self._refuse(name, str(exc))
                continue
            offered = [i.qos_profile for i in self.get_publishers_info_by_topic(name) if i.topic_type == type_name]
            if not offered:
                continue  # only subscribers so far: nothing to record, and no QoS to match yet
            try:
                self.bag.add_topic(name, type_name, qos_dict(offered[0]))
            except LookupError as exc:
                self._refuse(name, str(exc))
                continue
            rate = MAX_CLOUD_BYTES_PER_S if name == topics.PARTICLES else MAX_BYTES_PER_S
            self._budgets[name] = TokenBucket(rate)
            self._recording[name] = self.create_subscription(
                msg_type, name, self._callback(name), recording_qos(name), raw=True
            )
            self.get_logger().info(f"recording {name} ({type_name})")

    def _refuse(self, name: str, why: str) -> None:
        self._refused.add(name)
        self.get_logger().warning(f"not recording {name}: {why}")

    def _callback(self, topic: str):
        budget = self._budgets[topic]
        first = True

        def on_message(data: bytes, info: dict) -> None:
            nonlocal first
            if not budget.take(len(data)):
                return
            received = int(info.get("received_timestamp") or time.time_ns())
            self.bag.write(topic, data, received, int(info.get("source_timestamp") or received))
            if first:  # subscribing is not matching: this says the topic's data is in the bag
                first = False
                self.get_logger().info(f"first {topic} message recorded")

        return on_message

    def destroy_node(self) -> None:
        """Finish the bag (summary, footer, metadata.yaml), then leave the graph."""
        self.bag.close()
        counts = self.bag.counts()
        over = {name: b.refused for name, b in self._budgets.items() if b.refused}
        node_main.closing_logger(self.get_name()).info(
            f"bag closed: {sum(counts.values())} messages on {len(counts)} topics in {self.bag.path}; "
            f"{sum(over.values())} beyond the byte limits {over}"
        )
        super().destroy_node()


def default_output(runs_dir: Path = Path("runs")) -> Path:
    return runs_dir / time.strftime("%Y%m%d-%H%M%S") / "bag"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="catchwater record", description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=None, help="bag directory to create (default runs/<time>/bag)")
    parser.add_argument("--multi-host", action="store_true", help="discover peers on the network, not only here")
    args, ros = parser.parse_known_args(argv)
    output = args.output if args.output is not None else default_output()
    if output.exists() and any(output.iterdir()):
        print(f"catchwater record: {output} already exists and is not empty; give a new directory", file=sys.stderr)
        return 2
    host = [node_main.MULTI_HOST_FLAG] if args.multi_host else []
    return node_main.run(lambda: Recorder(output), "catchwater record", (BagError,), ["catchwater-record", *host, *ros])


if __name__ == "__main__":
    sys.exit(main())
