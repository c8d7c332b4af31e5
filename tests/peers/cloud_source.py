"""Clouds shaped like the simulation's, at a fixed rate, from one host: the multi-host cloud test's source.

    cloud_source.py TOPIC POINTS RATE_HZ COUNT REPORT_JSON

Waits for the game's GameState to say it rains and for a subscriber to match, then publishes COUNT
PointCloud2 messages of POINTS points (x, y, z, speed as float32, the particles' layout) on TOPIC with
the particles topic's QoS, at RATE_HZ on a fixed schedule; each header stamp is its own (the sink counts
stamps). Writes REPORT_JSON: the stamps published (ns) and the rate reached.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import peer_env  # tests/peers, beside this script
import rclpy
from catchwater_msgs.msg import GameState
from sensor_msgs.msg import PointCloud2  # noqa: F401 (the type to_pointcloud2 builds)

from catchwater_msgs_py import pointcloud, qos, topics

START_TIMEOUT_S = 300.0


def main() -> int:
    peer_env.apply(sys.argv)
    topic, points, rate, count, report_path = (
        sys.argv[1],
        int(sys.argv[2]),
        float(sys.argv[3]),
        int(sys.argv[4]),
        sys.argv[5],
    )
    rclpy.init()
    node = rclpy.create_node("cloud_source")
    raining = []
    node.create_subscription(
        GameState, topics.GAME_STATE, lambda m: raining.append(m.raining), qos.reader(topics.GAME_STATE)
    )
    pub = node.create_publisher(PointCloud2, topic, qos.for_topic(topics.PARTICLES))
    deadline = time.monotonic() + START_TIMEOUT_S
    while not (raining and raining[-1] and pub.get_subscription_count() > 0):
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() > deadline:
            print("no rain or no subscriber in time", file=sys.stderr)
            return 1
    rng = np.random.default_rng(1)
    xyz = rng.uniform(0.0, 4.0, (points, 3)).astype(np.float32)
    speed = rng.uniform(0.0, 5.0, points).astype(np.float32)
    cloud = pointcloud.to_pointcloud2(xyz, {"speed": speed}, frame_id=topics.WORLD_FRAME)
    stamps = []
    start = time.monotonic()
    for k in range(count):
        time.sleep(max(0.0, start + k / rate - time.monotonic()))  # the publishing schedule, not a synchronisation
        stamp = time.time_ns()
        cloud.header.stamp.sec, cloud.header.stamp.nanosec = divmod(stamp, 10**9)
        pub.publish(cloud)
        stamps.append(stamp)
    elapsed = time.monotonic() - start
    with open(report_path, "w") as f:
        json.dump({"stamps": stamps, "rate_hz": (count - 1) / elapsed if count > 1 else 0.0, "bytes": points * 16}, f)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
