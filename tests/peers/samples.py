"""Deterministic, non-default instances of every catchwater_msgs type.

Every field gets a value derived from its name, so a message that arrives with
any field lost, truncated or swapped compares unequal. Used by both sides of
the cross-process interface test.
"""

from __future__ import annotations

import importlib
import zlib

import numpy as np

from catchwater_msgs_py.pointcloud import to_pointcloud2

MESSAGE_TYPES = [
    "CommandResult",
    "Cursor",
    "Cursors",
    "FlowState",
    "GameState",
    "Link",
    "Part",
    "PartFlow",
    "Player",
    "PlayerCommand",
    "PlayerScore",
    "RainControl",
    "Scores",
    "SimStats",
    "World",
    "Zone",
]
CLOUD_POINTS = 100_000


def get_message(type_name: str):
    """The class of 'pkg/Name' or 'pkg/msg/Name'."""
    pkg, *_, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _seed(name: str) -> int:
    return zlib.crc32(name.encode()) % 97 + 1


def _value(type_name: str, field: str, depth: int):
    s = _seed(field)
    base = type_name.split("[")[0]
    if base.startswith("sequence<"):
        inner = base[len("sequence<") : -1].split(",")[0]
        return [_value(inner, f"{field}{i}", depth + 1) for i in range(2)]
    if "[" in type_name:
        count = int(type_name.split("[")[1].rstrip("]"))
        return [_value(base, f"{field}{i}", depth + 1) for i in range(count)]
    if base in ("boolean",):
        return s % 2 == 0  # from the name, as every other value: some true, some false
    if base in ("float", "double"):
        return s + 0.25
    if base == "int8":
        return -(s % 100)
    if base.startswith("int"):
        return -s
    if base.startswith("uint") or base in ("octet", "byte", "char"):
        return s % 200
    if base == "string":
        return f"{field}-{s}-ünï"
    msg = get_message(base)()
    fill(msg, depth + 1)
    return msg


def fill(msg, depth: int = 0):
    for field, type_name in msg.get_fields_and_field_types().items():
        if depth > 3 and type_name.startswith("sequence<"):
            continue
        setattr(msg, field, _value(type_name, field, depth))
    return msg


def sample(name: str):
    cls = get_message(f"catchwater_msgs/msg/{name}")
    return fill(cls())


def sample_cloud():
    rng = np.random.default_rng(7)
    xyz = rng.random((CLOUD_POINTS, 3), dtype=np.float32) * 8
    speed = rng.random(CLOUD_POINTS, dtype=np.float32) * 9
    return to_pointcloud2(xyz, {"speed": speed}, stamp=12.5), xyz, speed


def to_plain(msg):
    """A comparable nested plain-Python form of a message (numpy arrays → lists)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: to_plain(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    if isinstance(msg, list | tuple):
        return [to_plain(m) for m in msg]
    if hasattr(msg, "tolist"):
        return msg.tolist()
    return msg
