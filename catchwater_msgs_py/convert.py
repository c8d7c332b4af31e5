"""Orientation index ↔ geometry_msgs/Quaternion, on top of catchwater_game.orientation."""

from __future__ import annotations

from geometry_msgs.msg import Quaternion

from catchwater_game import orientation


def quaternion_msg(index: int) -> Quaternion:
    x, y, z, w = orientation.quaternion(index)
    return Quaternion(x=x, y=y, z=z, w=w)


def index_from_quaternion_msg(q: Quaternion) -> int:
    """The orientation index of ``q``; raises InvalidOrientation unless it is one of the 24."""
    return orientation.from_quaternion((q.x, q.y, q.z, q.w))
