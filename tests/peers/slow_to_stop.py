"""A node whose destroy_node takes SECONDS (argv[1]) to finish: stands for a shutdown that hangs.

    slow_to_stop.py SECONDS DEADLINE

Run through node_main.run like every Catchwater node, with a shutdown deadline of DEADLINE seconds;
prints "up" once made.
"""

from __future__ import annotations

import sys
import time

from rclpy.node import Node

from catchwater_msgs_py import node_main


class SlowToStop(Node):
    def __init__(self):
        super().__init__("slow_to_stop")
        print("up", flush=True)

    def destroy_node(self):
        print("stopping slowly", flush=True)
        time.sleep(float(sys.argv[1]))
        return super().destroy_node()


if __name__ == "__main__":
    sys.exit(node_main.run(SlowToStop, "slow_to_stop", argv=sys.argv[:1], shutdown_deadline_s=float(sys.argv[2])))
