"""A node whose destroy_node takes SECONDS (argv[1]) to finish: stands for a shutdown that hangs.

    slow_to_stop.py SECONDS DEADLINE

Run through node_main.run like every Catchwater node, with a shutdown deadline of DEADLINE seconds;
prints "up" once it spins (from its first timer callback: a signal while the node is still being made is
a stop before there is anything to destroy, and the tests here mean to stop a running node).
"""

from __future__ import annotations

import sys
import time

from rclpy.node import Node

from catchwater_msgs_py import node_main


class SlowToStop(Node):
    def __init__(self):
        super().__init__("slow_to_stop")
        self._up = self.create_timer(0.01, self._say_up)

    def _say_up(self):
        self._up.cancel()
        print("up", flush=True)

    def destroy_node(self):
        print("stopping slowly", flush=True)
        time.sleep(float(sys.argv[1]))
        return super().destroy_node()


if __name__ == "__main__":
    sys.exit(node_main.run(SlowToStop, "slow_to_stop", argv=sys.argv[:1], shutdown_deadline_s=float(sys.argv[2])))
