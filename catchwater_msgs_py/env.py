"""The environment every Catchwater process runs ROS 2 in.

Local-only by default: discovery limited to localhost and the loopback Fast
DDS profile (dds/loopback.xml). Multi-host play is an explicit opt-in, by a
``--multi-host`` flag (passed here as ``multi_host=True``) or by
``CATCHWATER_DDS_PROFILE=multihost`` in the environment. A user's own
FASTRTPS_DEFAULT_PROFILES_FILE is respected. Call :func:`apply` before
``rclpy.init()``; the launcher passes the result on to child processes.
"""

from __future__ import annotations

import os
from importlib import resources

PROFILE_VARIABLE = "CATCHWATER_DDS_PROFILE"
PROFILES = ("loopback", "multihost")


def profile_path(name: str) -> str:
    if name not in PROFILES:
        raise ValueError(f"unknown DDS profile {name!r}; choose one of {PROFILES}")
    return str(resources.files("catchwater_msgs_py") / "dds" / f"{name}.xml")


def ros_environment(base: dict[str, str] | None = None, *, multi_host: bool | None = None) -> dict[str, str]:
    """A copy of ``base`` (default os.environ) with the project's ROS 2 settings filled in."""
    env = dict(os.environ if base is None else base)
    if multi_host is None:
        multi_host = env.get(PROFILE_VARIABLE, "loopback") == "multihost"
    profile = "multihost" if multi_host else "loopback"
    env[PROFILE_VARIABLE] = profile
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if "FASTRTPS_DEFAULT_PROFILES_FILE" not in env or env.get("CATCHWATER_OWNS_PROFILE") == "1":
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = profile_path(profile)
        env["CATCHWATER_OWNS_PROFILE"] = "1"
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET" if multi_host else "LOCALHOST"
    return env


def apply(*, multi_host: bool | None = None) -> None:
    """Set the project's ROS 2 environment in this process (before rclpy.init)."""
    os.environ.update(ros_environment(multi_host=multi_host))
