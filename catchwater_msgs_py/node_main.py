"""The Jazzy ``main()`` every Catchwater node shares, written once.

Project environment first (loopback DDS unless ``--multi-host``; the
discovery choices ``--peers HOST,...`` and ``--discovery-server HOST[:PORT]``,
or ``--wan HOST:PORT`` for the internet, :mod:`catchwater_msgs_py.env`), then
``rclpy.init`` → node → spin until Ctrl-C or SIGTERM
(ExternalShutdownException), then a clean shutdown that cannot hang: the
executor that spun the node is shut down before the node is destroyed (a node
destroyed while anything else still uses it can wait for ever), a second
SIGINT or SIGTERM ends the process at once, and a shutdown still running
after :data:`SHUTDOWN_DEADLINE_S` ends it outright (exit status
:data:`EXIT_STUCK_SHUTDOWN` with a line on stderr, or SIGALRM). A program whose node has
a piece of work that ends (``catchwater bag play``) gives it as ``work``, run
in place of the spin, with the same start and shutdown. A bad parameter — the
node's constructor raising one of ``config_errors`` — exits with status 2 and
the reason on stderr instead of a traceback.

A process started as the launcher's warm spare (``CATCHWATER_STANDBY=1``) has
done its imports by the time it gets here; it joins the domain (``rclpy.init``
and a node of its own: the DDS participant comes with a context's first node,
not with ``rclpy.init``, and without that node a woken spare was first heard
0.4 s after waking on an idle machine, 2 s on a busy one, against 20 ms with
it), does the node's ``warm`` work, and waits for one JSON line on stdin
(environment variables to add) before it makes its node; end of input (the
launcher no longer needs it, or is gone) and it exits 0, its own node gone
within :data:`SPARE_EXIT_DEADLINE_S` (or ended as a stuck shutdown is). Its own node is the
node's ``standby`` where it has one (a small listening node, spun in a thread,
that hears what the node would first need from latched topics and hands it
to the node once it is made), else a placeholder; it goes once the node is made.
"""

from __future__ import annotations

import ctypes
import json
import os
import signal
import sys
import threading
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from catchwater_msgs_py import env

MULTI_HOST_FLAG = "--multi-host"
PEERS_FLAG = "--peers"
DISCOVERY_SERVER_FLAG = "--discovery-server"
WAN_FLAG = "--wan"
EXIT_BAD_PARAMETER = 2
#: Seconds a node's shutdown may take before the process ends outright (unless the node says otherwise).
SHUTDOWN_DEADLINE_S = 20.0
#: A spare that is not needed has nothing to finish: how long its own node may take to go. Its input ends
#: when the launcher goes, at the moment the kernel's parent-death SIGTERM comes, and a spare whose teardown
#: met that (Fast DDS spinning in DomainParticipant::set_listener) ran at full CPU for good.
SPARE_EXIT_DEADLINE_S = 5.0
EXECUTOR_SHUTDOWN_S = 2.0
EXIT_STUCK_SHUTDOWN = 70
#: The name a waiting warm spare shows in ps and /proc/PID/comm (its own name again once woken).
SPARE_NAME = b"cw-spare"
#: linux/prctl.h: set the calling thread's name (the main thread's is the process's).
PR_SET_NAME = 15


def closing_logger(node_name: str):
    """The logger for what a node says while it closes (console and log file, not /rosout): a stop signal has
    already shut down the context that /rosout is published through ("publisher's context is invalid")."""
    return rclpy.logging.get_logger(f"{node_name}_closing")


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
    shutdown_deadline_s: float = SHUTDOWN_DEADLINE_S,
    warm: Callable[[], None] | None = None,
    standby: Callable[[], Node] | None = None,
) -> int:
    """Run one node to its end (``work(node)`` returning, or else shutdown); the process's exit status.
    ``shutdown_deadline_s``: how long its shutdown may take (a node that finishes a file on the way out
    gives more than the default). ``warm``: what a warm spare does before it waits (loading what the
    node's first work would load), so that a restart does not wait for it. ``standby``: makes the node a
    warm spare listens with while it waits; its ``hand_over(node)`` is called once the node is made."""
    args = list(sys.argv if argv is None else argv)
    multi_host = MULTI_HOST_FLAG in args
    if multi_host:
        args.remove(MULTI_HOST_FLAG)
    try:
        peers, server = take_flag(args, PEERS_FLAG), take_flag(args, DISCOVERY_SERVER_FLAG)
        wan = take_flag(args, WAN_FLAG)
        # None, not False, without the flag: then CATCHWATER_DDS_PROFILE=multihost in the environment is honoured.
        env.apply(multi_host=True if multi_host else None, peers=peers, discovery_server=server, wan=wan)
    except env.AddressError as exc:
        print(f"{program}: {exc}", file=sys.stderr)
        return EXIT_BAD_PARAMETER
    rclpy.init(args=args)
    woken, listener = _woken_if_spare(warm, standby)
    if not woken:  # not needed: its own node goes under a deadline too (a launcher killed: module docstring)
        _shut_down(program, None, listener, min(shutdown_deadline_s, SPARE_EXIT_DEADLINE_S))
        return 0
    node = None
    executor = SingleThreadedExecutor()
    try:
        node = make_node()
        if listener is not None:  # a woken spare's own node (module docstring)
            listener.hand_over(node)
            listener.destroy_node()
        if work is None:
            executor.add_node(node)
            executor.spin()
        else:
            work(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except config_errors as exc:
        print(f"{program}: bad parameter: {exc}", file=sys.stderr)
        return EXIT_BAD_PARAMETER
    except Exception:
        if rclpy.ok():
            raise
        # A stop signal came while the node was being made: rclpy's handler shut the context down, so
        # the next call on it failed. That is a stop like any other, not a crash.
    finally:
        _shut_down(program, executor, node, shutdown_deadline_s)
    return 0


def _woken_if_spare(warm: Callable[[], None] | None, standby: Callable[[], Node] | None) -> tuple[bool, Node | None]:
    """(False, its own node) when this process is a warm spare that will not be needed; (True, the node it waited
    with: its standby or a placeholder) once woken; (True, None) at once for any other process."""
    if os.environ.pop(env.STANDBY_VARIABLE, "") != "1":
        return True, None
    if warm is not None:
        warm()
    with open("/proc/self/comm", "rb") as f:
        name = f.read().strip()
    _set_name(SPARE_NAME)
    listener = None
    # A stop signal while its node and executor are being made waits until they are: rclpy's handler ends the
    # context, and an executor it caught half made printed a traceback when collected.
    stops = {signal.SIGINT, signal.SIGTERM}
    signal.pthread_sigmask(signal.SIG_BLOCK, stops)
    try:
        listener = _Placeholder() if standby is None else standby()
        listening = _Listening(listener)
    except Exception:
        if rclpy.ok():
            raise
        return False, listener  # the context ended all the same (a signal that came before the block)
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, stops)
    try:
        line = sys.stdin.readline()
    finally:
        listening.stop()
    if not line:
        return False, listener
    _set_name(name)
    # Its input was only for the word to wake: a spare is told by a pipe on stdin (tests/launch_support.py).
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.close(null)
    added = json.loads(line)
    os.environ.update({str(k): str(v) for k, v in added.items()})
    return True, listener


class _Placeholder(Node):
    """A warm spare's node when its program has no standby: it only brings the DDS participant up."""

    def __init__(self) -> None:
        super().__init__(f"cw_spare_{os.getpid()}")

    def hand_over(self, node) -> None:
        pass


class _Listening:
    """Spins a spare's own node in a thread until :meth:`stop` (the main thread meanwhile blocks on stdin)."""

    SPIN_S = 0.05
    #: Callbacks run at most when it stops (a standby reads two latched topics: a handful are waiting at most).
    DRAIN_CALLBACKS = 16

    def __init__(self, node: Node) -> None:
        self._stopped = threading.Event()
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(node)
        self._thread = threading.Thread(target=self._spin, name="standby", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while not self._stopped.is_set() and rclpy.ok():
                self._executor.spin_once(timeout_sec=self.SPIN_S)
        except ExternalShutdownException:
            pass  # a stop signal while it waits: the main thread's wait ends the process as before

    def stop(self) -> None:
        self._stopped.set()
        self._thread.join()
        # What its readers hold and the spin has not taken yet is taken now, for the hand-over: the thread can
        # stop between a message's arrival (acknowledged to its writer) and the spin that would take it.
        try:
            for _ in range(self.DRAIN_CALLBACKS):
                if not rclpy.ok():
                    break
                self._executor.spin_once(timeout_sec=0.0)
        except ExternalShutdownException:
            pass
        self._executor.shutdown(timeout_sec=EXECUTOR_SHUTDOWN_S)


def _set_name(name: bytes) -> None:
    ctypes.CDLL(None).prctl(PR_SET_NAME, ctypes.c_char_p(name[:15]), 0, 0, 0)


def _shut_down(program: str, executor, node, deadline_s: float) -> None:
    """Executor, then node, then rclpy; a second signal or the deadline ends the process (module docstring).

    Both ends work without Python: a teardown stuck in native code holds the GIL, so no Python handler or
    timer thread would run. A second SIGINT or SIGTERM takes its default action (the kernel ends the
    process), and SIGALRM (default action: end the process) fires just after the deadline; a timer thread
    says why first when it can."""

    def now(why: str) -> None:
        print(f"{program}: {why}; exiting now", file=sys.stderr, flush=True)
        os._exit(EXIT_STUCK_SHUTDOWN)

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)
    signal.alarm(int(deadline_s) + 1)
    deadline = threading.Timer(deadline_s, now, (f"shutdown still running after {deadline_s:g} s",))
    deadline.daemon = True
    deadline.start()
    try:
        if executor is not None:
            executor.shutdown(timeout_sec=EXECUTOR_SHUTDOWN_S)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    finally:
        deadline.cancel()
        signal.alarm(0)
