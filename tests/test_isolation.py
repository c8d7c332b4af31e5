"""Two runs with different ROS_DOMAIN_IDs do not see each other's messages."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ros_fixtures import wait_until
from std_msgs.msg import String

PEER = str(Path(__file__).parent / "peers" / "interface_peer.py")


def test_other_domain_is_invisible(probe, spawn, ros_env):
    own = int(os.environ["ROS_DOMAIN_ID"])
    other = (own + 50) % 100 + 1
    topic = "/itest/chatter"
    heard = probe.subscribe(String, topic, 10)
    # A talker in another domain, started first, then one in ours: we must hear only ours.
    spawn([sys.executable, PEER, "talk", topic], name="foreign", env={**ros_env, "ROS_DOMAIN_ID": str(other)})
    spawn([sys.executable, PEER, "talk", topic], name="own")
    heard.wait_for(lambda m: m.data == f"domain {own}", what="our own domain's talker")
    # Keep listening until well after the foreign talker has had time to be discovered.
    wait_until(lambda: len(heard.messages) >= 40, what="40 messages from our own talker")
    assert {m.data for m in heard.messages} == {f"domain {own}"}
