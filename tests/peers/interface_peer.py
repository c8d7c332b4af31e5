"""A second OS process for the interface tests.

Modes:
  publish   publish samples.sample(T) of every message type on /itest/<T>
            (latched) and a 100k-point cloud on /itest/cloud, until killed
  join      serve JoinGame on /itest/join: echoes the name length as player id
            and returns the client key reversed as the server key
  talk TOPIC  publish std_msgs/String 'domain <id>' on TOPIC at 20 Hz
"""

from __future__ import annotations

import os
import sys

import rclpy
import samples  # beside this script
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from catchwater_msgs_py import node_main  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def publish(node):
    from sensor_msgs.msg import PointCloud2

    pubs = []
    for name in samples.MESSAGE_TYPES:
        pub = node.create_publisher(samples.get_message(f"catchwater_msgs/msg/{name}"), f"/itest/{name}", LATCHED)
        pub.publish(samples.sample(name))
        pubs.append(pub)
    cloud_pub = node.create_publisher(PointCloud2, "/itest/cloud", LATCHED)
    cloud, _, _ = samples.sample_cloud()
    cloud_pub.publish(cloud)
    node.keep = pubs + [cloud_pub]


def join(node):
    from catchwater_msgs.srv import JoinGame

    def handle(req, resp):
        resp.accepted = True
        resp.code = JoinGame.Response.OK
        resp.player_id = len(req.name)
        resp.seat = 1
        resp.zone.owner = resp.player_id
        resp.zone.max_cell = [4, 8]
        resp.server_public_key = list(reversed(list(req.client_public_key)))
        resp.reason = f"welcome {req.name}"
        return resp

    node.keep = node.create_service(JoinGame, "/itest/join", handle)


def talk(node, topic):
    from std_msgs.msg import String

    pub = node.create_publisher(String, topic, 10)
    text = f"domain {os.environ['ROS_DOMAIN_ID']}"
    node.keep = (pub, node.create_timer(0.05, lambda: pub.publish(String(data=text))))


def main() -> int:
    mode = sys.argv[1]
    setups = {"publish": publish, "join": join, "talk": lambda node: talk(node, sys.argv[2])}
    if mode not in setups:
        raise SystemExit(f"unknown mode {mode}")

    def make_node():
        node = rclpy.create_node(f"interface_peer_{mode}")
        setups[mode](node)
        return node

    return node_main.run(make_node, "interface_peer", argv=sys.argv[:1])


if __name__ == "__main__":
    sys.exit(main())
