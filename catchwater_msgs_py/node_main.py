"""The Jazzy ``main()`` every Catchwater node shares, written once.

Project environment first (loopback DDS unless ``--multi-host``), then
``rclpy.init`` → node → spin until Ctrl-C or SIGTERM
(ExternalShutdownException), then a clean shutdown. A bad parameter — the
node's constructor raising one of ``config_errors`` — exits with status 2 and
the reason on stderr instead of a traceback.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException

from catchwater_msgs_py import env

MULTI_HOST_FLAG = "--multi-host"
EXIT_BAD_PARAMETER = 2


def run(
    make_node: Callable[[], object],
    program: str,
    config_errors: tuple[type[Exception], ...] = (),
    argv: list[str] | None = None,
) -> int:
    """Run one node to its end; the process's exit status."""
    args = list(sys.argv if argv is None else argv)
    multi_host = MULTI_HOST_FLAG in args
    if multi_host:
        args.remove(MULTI_HOST_FLAG)
    env.apply(multi_host=multi_host)
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except config_errors as exc:
        print(f"{program}: bad parameter: {exc}", file=sys.stderr)
        return EXIT_BAD_PARAMETER
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
