"""The Jazzy ``main()`` every Catchwater node shares, written once.

Project environment first (loopback DDS unless ``--multi-host``; the
discovery choices ``--peers HOST,...`` and ``--discovery-server HOST[:PORT]``,
:mod:`catchwater_msgs_py.env`), then
``rclpy.init`` → node → spin until Ctrl-C or SIGTERM
(ExternalShutdownException), then a clean shutdown. A program whose node has
a piece of work that ends (``catchwater bag play``) gives it as ``work``, run
in place of the spin, with the same start and shutdown. A bad parameter — the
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
PEERS_FLAG = "--peers"
DISCOVERY_SERVER_FLAG = "--discovery-server"
EXIT_BAD_PARAMETER = 2


def take_flag(args: list[str], flag: str) -> str | None:
    """Remove ``flag VALUE`` or ``flag=VALUE`` from ``args``; the value, or None when absent.

    A flag without its value raises :class:`env.AddressError`."""
    for index, arg in enumerate(args):
        if arg == flag:
            if index + 1 >= len(args) or args[index + 1].startswith("--"):
                raise env.AddressError(f"{flag} needs a value")
            value = args[index + 1]
            del args[index : index + 2]
            return value
        if arg.startswith(flag + "="):
            del args[index]
            return arg[len(flag) + 1 :]
    return None


def run(
    make_node: Callable[[], object],
    program: str,
    config_errors: tuple[type[Exception], ...] = (),
    argv: list[str] | None = None,
    work: Callable[[object], None] | None = None,
) -> int:
    """Run one node to its end (``work(node)`` returning, or else shutdown); the process's exit status."""
    args = list(sys.argv if argv is None else argv)
    multi_host = MULTI_HOST_FLAG in args
    if multi_host:
        args.remove(MULTI_HOST_FLAG)
    try:
        peers, server = take_flag(args, PEERS_FLAG), take_flag(args, DISCOVERY_SERVER_FLAG)
        # None, not False, without the flag: then CATCHWATER_DDS_PROFILE=multihost in the environment is honoured.
        env.apply(multi_host=True if multi_host else None, peers=peers, discovery_server=server)
    except env.AddressError as exc:
        print(f"{program}: {exc}", file=sys.stderr)
        return EXIT_BAD_PARAMETER
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        if work is None:
            rclpy.spin(node)
        else:
            work(node)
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
