"""A receiver whose executor is busy for a while loses no Scores (catchwater_msgs_py.qos.reader).

The viz bridge's executor also logs particle frames; a played bag sends Scores at several times their
rate. Over real DDS (a publisher in another process), a subscriber whose first callback holds its
executor for 2 s must still get every one of 60 Scores sent at 60 Hz meanwhile; with the writer's own
depth of 10 as its history it gets only the first and the last ten (the check that the test can fail).
"""

from __future__ import annotations

import sys
import textwrap
import time

from catchwater_msgs.msg import Scores
from ros_fixtures import wait_until

from catchwater_msgs_py import qos, topics

COUNT = 60
PUBLISHER = textwrap.dedent(
    f"""
    import sys, time
    import rclpy
    from catchwater_msgs.msg import Scores
    from catchwater_msgs_py import qos, topics
    rclpy.init()
    node = rclpy.create_node("scores_burst")
    pub = node.create_publisher(Scores, topics.SCORES, qos.for_topic(topics.SCORES))
    deadline = time.monotonic() + 60
    while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.5)  # both readers matched on the writer's side; give their side the same
    for k in range({COUNT}):
        msg = Scores()
        msg.sim_time = float(k)
        pub.publish(msg)
        time.sleep(1 / 60)
    time.sleep(5)  # keep the writer (and its history) while the readers catch up
    """
)


def test_a_busy_receiver_gets_every_scores_sent_while_it_was_busy(probe, spawn):
    busy_ones = {"reader": [], "topic's own depth": []}

    def busy(label: str):
        def callback(msg):
            if not busy_ones[label] and label == "reader":
                time.sleep(2.0)  # the executor is held: the probe's single thread runs both callbacks
            busy_ones[label].append(msg.sim_time)

        return callback

    probe.node.create_subscription(Scores, topics.SCORES, busy("reader"), qos.reader(topics.SCORES))
    probe.node.create_subscription(Scores, topics.SCORES, busy("topic's own depth"), qos.for_topic(topics.SCORES))
    spawn([sys.executable, "-c", PUBLISHER], name="scores-burst")
    wait_until(lambda: len(busy_ones["reader"]) == COUNT, 20, f"all {COUNT} Scores at the reader")
    assert busy_ones["reader"] == [float(k) for k in range(COUNT)]
    # The same executor, the writer's depth: what came while it was held is lost but the newest ten.
    wait_until(lambda: busy_ones["topic's own depth"][-1:] == [COUNT - 1.0], 10, "the last Scores at the other")
    assert len(busy_ones["topic's own depth"]) < COUNT, busy_ones["topic's own depth"]
