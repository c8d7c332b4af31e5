"""Counts the clouds that reach this host: the multi-host cloud test's sink.

    cloud_sink.py REPORT_JSON TOPIC [TOPIC ...]

Subscribes to each TOPIC (raw CDR, so Python does not unpack 160 KB a cloud) best-effort with a deep
history: what is counted is what the network delivered to this host, not what a reader that keeps only
the latest cloud (the viz bridge) chooses to draw. Rewrites REPORT_JSON every half second and at the end
(SIGINT/SIGTERM): per topic, the header stamps received (ns).
"""

from __future__ import annotations

import json
import os
import struct
import sys

import peer_env  # tests/peers, beside this script
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2

DEPTH = 100


def stamp_of(raw: bytes) -> int:
    """The header stamp of a CDR-serialised PointCloud2 in ns (4 bytes of encapsulation, then sec, nanosec)."""
    sec, nanosec = struct.unpack_from("<iI", raw, 4)
    return sec * 10**9 + nanosec


def main() -> int:
    peer_env.apply(sys.argv)
    report_path, names = sys.argv[1], sys.argv[2:]
    rclpy.init()
    node = rclpy.create_node("cloud_sink")
    got: dict[str, list[int]] = {name: [] for name in names}
    profile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT)
    for name in names:
        node.create_subscription(PointCloud2, name, lambda raw, n=name: got[n].append(stamp_of(raw)), profile, raw=True)

    def write():
        with open(report_path + ".tmp", "w") as f:
            json.dump(got, f)
        os.replace(report_path + ".tmp", report_path)

    node.create_timer(0.5, write)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        write()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
