"""pytest plugin: isolate each test run's ROS 2 graph, logs and Rerun home.

Loaded from tests/conftest.py; test support, so it lives with the tests, not in
a runtime package. At import — before any test imports rclpy — it gives the
run its own ROS_DOMAIN_ID, keeps discovery on loopback with the project's
Fast DDS profile, and points ROS_LOG_DIR and HOME at a temporary folder, so
concurrent runs on one machine never see each other and nothing is written to
the user's home.

Fixtures:
- ``ros_env``: the environment dict for child processes.
- ``probe``: an rclpy node in the test process, spun on a background thread,
  with helpers to subscribe, publish, call services and wait for nodes.
- ``spawn``: start a command in its own OS process (logs captured), stopped
  with SIGTERM → SIGKILL at the end of the test.
- ``signed(msg, topic)``: a message signed with the key of the node that owns
  the topic, for tests that play that node.
Every wait is on an observed condition with a deadline; nothing sleeps to
synchronise.
"""

from __future__ import annotations

import atexit
import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from catchwater_game.ops.launcher import die_with_parent
from catchwater_msgs_py import env as cw_env
from catchwater_msgs_py import qos as cw_qos
from catchwater_msgs_py import shm_segments
from catchwater_trust import signing

_RUN_DIR = Path(tempfile.mkdtemp(prefix="catchwater-test-"))


#: Domain ids a test run may take: Fast DDS port arithmetic allows 0..232; 0..101 were measured safe.
_DOMAIN_IDS = range(1, 101)
#: The lock held for this run's domain id, kept open (and so held) until the process exits.
_domain_lock = None


def _lock_domain_id(start: int) -> tuple[int, object]:
    """A domain id no other test run on this machine holds, from ``start`` on, and the open file whose
    exclusive lock holds it (released by the OS when the file closes, however the run ends)."""
    lock_dir = Path(tempfile.gettempdir())
    for step in range(len(_DOMAIN_IDS)):
        domain = _DOMAIN_IDS[(start + step) % len(_DOMAIN_IDS)]
        handle = open(lock_dir / f"catchwater-test-domain-{domain}.lock", "a")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError(f"every test domain id {_DOMAIN_IDS.start}..{_DOMAIN_IDS.stop - 1} is held by another run")


def _pick_domain_id(first: int | None = None) -> int:
    """This run's domain id, held for the whole run, starting from one spread by pid (or at ``first``), so
    that concurrent runs never see each other's nodes."""
    global _domain_lock
    start = os.getpid() % len(_DOMAIN_IDS) if first is None else _DOMAIN_IDS.index(first)
    domain, _domain_lock = _lock_domain_id(start)
    atexit.register(_domain_lock.close)
    return domain


os.environ["ROS_DOMAIN_ID"] = os.environ.get("CATCHWATER_TEST_DOMAIN_ID") or str(_pick_domain_id())
os.environ["ROS_LOG_DIR"] = str(_RUN_DIR / "ros_log")
os.environ["HOME"] = str(_RUN_DIR / "home")
os.environ["XDG_CONFIG_HOME"] = str(_RUN_DIR / "home" / ".config")
os.environ["XDG_CACHE_HOME"] = str(_RUN_DIR / "home" / ".cache")
os.environ.pop("CATCHWATER_DDS_PROFILE", None)
os.environ.update(cw_env.ros_environment(multi_host=False))
(_RUN_DIR / "home").mkdir(parents=True, exist_ok=True)

DEFAULT_TIMEOUT = 30.0


def wait_until(
    predicate: Callable[[], object], timeout: float = DEFAULT_TIMEOUT, what: str = "condition", interval: float = 0.02
):
    """Poll ``predicate`` until it returns a truthy value (returned) or fail after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:.1f} s waiting for {what}")
        time.sleep(interval)


class Collector:
    """Messages received on one subscription, safe to read from the test thread."""

    def __init__(self):
        self._lock = threading.Lock()
        self._messages: list = []
        self._times: list[float] = []

    def __call__(self, msg):
        now = time.monotonic()
        with self._lock:
            self._messages.append(msg)
            self._times.append(now)

    @property
    def messages(self) -> list:
        with self._lock:
            return list(self._messages)

    @property
    def arrivals(self) -> list[tuple[float, object]]:
        """(time.monotonic() when the callback ran, message), oldest first: for tests of timing."""
        with self._lock:
            return list(zip(self._times, self._messages, strict=True))

    @property
    def last(self):
        with self._lock:
            return self._messages[-1] if self._messages else None

    def clear(self) -> None:
        with self._lock:
            self._messages.clear()
            self._times.clear()

    def wait_for(
        self,
        predicate: Callable[[object], bool] = lambda m: True,
        timeout: float = DEFAULT_TIMEOUT,
        what: str = "a matching message",
    ):
        """The first message (oldest first) that satisfies ``predicate``."""

        def find():
            for m in self.messages:
                if predicate(m):
                    return (m,)
            return None

        return wait_until(find, timeout, what)[0]


#: Seconds a Probe.call waits for a reply before it sends its request again.
CALL_RESEND_S = 2.0


class Probe:
    """A test-side ROS 2 node on its own context, spinning in a background thread."""

    def __init__(self, name: str = "test_probe", domain_id: int | None = None):
        """On the run's ROS_DOMAIN_ID, or on ``domain_id`` (a second game's: the second_env fixture)."""

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):

        try:
            self._executor.spin()
        except (ExternalShutdownException, self._rclpy.executors.ShutdownException):
            pass

    def subscribe(self, msg_type, topic: str, qos=None) -> Collector:

        collector = Collector()
        self.node.create_subscription(msg_type, topic, collector, qos or cw_qos.reader(topic))
        return collector

    def publisher(self, msg_type, topic: str, qos=None):

        return self.node.create_publisher(msg_type, topic, qos or cw_qos.for_topic(topic))

    def node_names(self) -> set[str]:
        return {name for name, _ns in self.node.get_node_names_and_namespaces()}

    def wait_for_node(self, name: str, timeout: float = DEFAULT_TIMEOUT) -> None:
        wait_until(lambda: name in self.node_names(), timeout, f"node {name!r} to be discovered")

    def wait_for_subscribers(self, publisher, count: int = 1, timeout: float = DEFAULT_TIMEOUT) -> None:
        wait_until(
            lambda: publisher.get_subscription_count() >= count,
            timeout,
            f"{count} subscriber(s) on {publisher.topic_name}",
        )

    def wait_for_publishers(self, topic: str, count: int = 1, timeout: float = DEFAULT_TIMEOUT) -> None:
        """Until this probe's subscription on ``topic`` has matched ``count`` publishers: on a volatile topic
        it does not hear what a publisher sent before they matched."""
        (subscription,) = [s for s in self.node.subscriptions if s.topic_name == topic]
        wait_until(lambda: subscription.get_publisher_count() >= count, timeout, f"{count} publisher(s) on {topic}")

    def call(self, srv_type, name: str, request, timeout: float = DEFAULT_TIMEOUT):
        """The reply to ``request``, sent again every CALL_RESEND_S until one comes (as GameClient.join does):
        a server that has not yet matched this client's reply reader answers into the void, so the first
        call to a node just started can go unanswered. Only for idempotent requests (a join with one key)."""
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise AssertionError(f"service {name} not available after {timeout} s")
            deadline = time.monotonic() + timeout
            futures = [client.call_async(request)]
            resend_at = time.monotonic() + CALL_RESEND_S
            while not any(f.done() for f in futures):
                now = time.monotonic()
                if now > deadline:
                    raise AssertionError(f"timed out after {timeout:.1f} s waiting for a reply from {name}")
                if now >= resend_at:
                    futures.append(client.call_async(request))
                    resend_at = now + CALL_RESEND_S
                time.sleep(0.02)  # polls the futures the spin thread completes, as wait_until does
            return next(f for f in futures if f.done()).result()
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self._executor.shutdown(timeout_sec=2)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5)


class Proc:
    """A child process of a test, with its output in a log file."""

    def __init__(self, argv: list[str], log_path: Path, env: dict[str, str], cwd: str | None = None):
        self.argv = argv
        self.log_path = log_path
        self._log = open(log_path, "wb")
        # Its own session (a test stops the whole group), and stopped by the kernel if the test run itself
        # dies: a run killed from outside must not leave nodes publishing into a domain a later run takes.
        self.popen = subprocess.Popen(
            argv,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            env=env,
            cwd=cwd,
            start_new_session=True,
            preexec_fn=die_with_parent,
        )

    @property
    def pid(self) -> int:
        return self.popen.pid

    def output(self) -> str:
        """Everything the process wrote so far (also after :meth:`stop`)."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def alive(self) -> bool:
        return self.popen.poll() is None

    def wait_exit(self, timeout: float = DEFAULT_TIMEOUT) -> int:
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{self.argv} still running after {timeout} s:\n{self.output()[-3000:]}") from None

    def kill(self, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to the whole process group (the child and anything it started)."""
        if self.alive():
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, timeout: float = 10.0) -> int | None:
        if self.alive():
            self.kill(signal.SIGINT)
            try:
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.kill(signal.SIGKILL)
                self.popen.wait(timeout=5)
        self._log.close()
        return self.popen.returncode


_SIGNERS: dict = {}


def signed(msg, topic: str):
    """``msg`` signed as the node that owns ``topic`` would sign it, with this run's keys (the key
    directory under the run's HOME, shared by every process of the run): for a test that plays the
    game or the simulation. Unsigned topics pass through."""

    role = signing.SIGNER_OF.get(topic)
    if role is None:
        return msg
    if role not in _SIGNERS:
        _SIGNERS[role] = signing.Signer(role)
    return _SIGNERS[role].sign(msg, topic)


def python_module(module: str, *args: str) -> list[str]:
    """argv running ``python -m module args`` with this (the venv's) interpreter."""
    return [sys.executable, "-m", module, *args]


@pytest.fixture
def ros_env() -> dict[str, str]:
    return dict(os.environ)


@pytest.fixture
def second_env(ros_env, tmp_path):
    """The run's environment on a second domain id of its own, with a HOME (so a key directory) of its
    own: for a test that plays two games at once without either seeing the other."""
    domain, handle = _lock_domain_id(_DOMAIN_IDS.index(int(ros_env["ROS_DOMAIN_ID"])) + 1)
    home = tmp_path / "second-home"
    home.mkdir()
    try:
        yield {**ros_env, "ROS_DOMAIN_ID": str(domain), "HOME": str(home), "XDG_STATE_HOME": str(home / "state")}
    finally:
        handle.close()


@pytest.fixture
def probe():
    p = Probe()
    yield p
    p.close()


@pytest.fixture
def spawn(tmp_path, ros_env):
    """``spawn(argv, name=...) -> Proc``; every process is stopped at teardown, its log kept in tmp_path."""
    procs: list[Proc] = []

    def start(argv: list[str], name: str | None = None, env: dict[str, str] | None = None) -> Proc:
        label = name or Path(argv[0]).name
        proc = Proc(argv, tmp_path / f"{label}-{len(procs)}.log", env or ros_env)
        procs.append(proc)
        return proc

    yield start
    for proc in reversed(procs):
        proc.stop()


def _clean_shared_memory() -> str:
    """Remove the Fast DDS segments killed processes left in /dev/shm (catchwater_msgs_py.shm_segments): the
    tests kill nodes on purpose, and a machine that runs the suite all day would otherwise fill its memory."""
    found = shm_segments.clean_zombies()
    if isinstance(found, str):
        return found
    return f"{found.zombie_segments} zombie Fast DDS segment(s) removed, {found.segments_in_use} in use"


#: Before the run: what earlier runs (or games) on this machine left.
_SHM_BEFORE = _clean_shared_memory()


def pytest_report_header(config):
    return [
        f"catchwater: ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} run dir {_RUN_DIR}",
        f"catchwater: shared memory before the run: {_SHM_BEFORE}",
    ]


def pytest_terminal_summary(terminalreporter):
    terminalreporter.write_line(f"catchwater: shared memory after the run: {_clean_shared_memory()}")
