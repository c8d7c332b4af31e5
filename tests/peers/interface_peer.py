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
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

sys.path.insert(0, os.path.dirname(__file__))
import samples  # noqa: E402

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


def main():
    mode = sys.argv[1]
    rclpy.init()
    node = rclpy.create_node(f"interface_peer_{mode}")
    try:
        if mode == "publish":
            publish(node)
        elif mode == "join":
            join(node)
        elif mode == "talk":
            talk(node, sys.argv[2])
        else:
            raise SystemExit(f"unknown mode {mode}")
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
