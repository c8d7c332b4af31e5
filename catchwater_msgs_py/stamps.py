"""Header and time helpers: ROS builtin_interfaces/Time ↔ float seconds."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from std_msgs.msg import Header

from catchwater_msgs_py.topics import WORLD_FRAME

_NS = 1_000_000_000


def to_time(seconds: float) -> Time:
    """A Time from seconds ≥ 0 (nanoseconds rounded to nearest)."""
    if not math.isfinite(seconds) or seconds < 0:
        raise ValueError(f"time must be finite and non-negative, got {seconds!r}")
    ns = round(seconds * _NS)
    return Time(sec=ns // _NS, nanosec=ns % _NS)


def to_seconds(t: Time) -> float:
    return t.sec + t.nanosec / _NS


def header(stamp: Time | float, frame_id: str = WORLD_FRAME) -> Header:
    """A Header in ``frame_id``; ``stamp`` may be a Time or float seconds."""
    return Header(stamp=stamp if isinstance(stamp, Time) else to_time(stamp), frame_id=frame_id)


def now(node) -> Time:
    """The node's clock now, as a message Time."""
    return node.get_clock().now().to_msg()
