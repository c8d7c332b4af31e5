"""Unit quaternion (x, y, z, w) → geometry_msgs/Quaternion (the orientation table lives in catchwater_model)."""

from __future__ import annotations

from collections.abc import Sequence

from geometry_msgs.msg import Quaternion


def quaternion_msg(q: Sequence[float]) -> Quaternion:
    x, y, z, w = q
    return Quaternion(x=x, y=y, z=z, w=w)
