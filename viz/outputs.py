"""Where the recording goes: an .rrd file, a Rerun server, the native viewer, the web viewer — any mix.

All live viewing goes through one gRPC server inside the bridge, bound to
loopback unless multi-host play is chosen: the native viewer and the web
viewer are child processes of the bundled ``rerun`` binary that connect to
it (the SDK's own ``spawn`` and ``serve_web_viewer`` bind every interface,
so they are not used). ``--connect`` streams to a server someone else runs;
``--save`` writes a file that is finalised when the bridge closes.

What the bridge leaves on disk, and how it is compacted and recovered: :mod:`viz.rrd_files`.

A sink can die under the bridge (a server killed, a viewer closed): the
periodic :meth:`LiveOutputs.check` notices it through ``flush`` and says so
once, and logging to the other sinks goes on.
"""

from __future__ import annotations

import os
import socket
import subprocess
import time
import urllib.parse
from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path

import rerun as rr

from catchwater_msgs_py import env as cw_env
from viz import view_flags
from viz.live_stream import TwoStreams
from viz.rrd_files import keep_earlier_part, optimize_file, rerun_executable

LOOPBACK = "127.0.0.1"
ALL_INTERFACES = "0.0.0.0"  # only with an explicit --multi-host
DEFAULT_GRPC_PORT = view_flags.DEFAULT_GRPC_PORT
DEFAULT_WEB_PORT = view_flags.DEFAULT_WEB_PORT
#: The gRPC server's buffer for late viewers (view_flags.DEFAULT_SERVER_MEMORY_KIB; `up` sizes it to the table).
DEFAULT_SERVER_MEMORY_LIMIT = view_flags.server_memory_limit(2)
URL_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")
#: How long one health-check flush may block the bridge, seconds.
CHECK_FLUSH_TIMEOUT_S = 0.5
#: How long the closing flush may take before the file is finalised anyway, seconds.
CLOSE_FLUSH_TIMEOUT_S = 10.0
#: How long a started viewer gets to open its port, and to exit when asked, seconds.
VIEWER_START_TIMEOUT_S = 15.0
VIEWER_STOP_TIMEOUT_S = 5.0
_PORT_POLL_S = 0.05
#: The SDK's batcher: a chunk per entity at most this often while live, seconds. The web viewer's cost is
#: mostly per chunk: a live viewer at 640 × 400 in headless chromium (software GL, 2 cores shared with a demo
#: game) fell 41 s behind (median; 70 s at most) at 0.1 s, 30 s at 0.5 s, 6.7-8.8 s at 1 s, 13 s at 2 s
#: (bench/bench_live_viewer.py); 1 s also sends 240 kB/s instead of 610.
BATCHER_FLUSH_TICK_S = 1.0
#: The optimiser's ``preexec_fn``: killed when the bridge dies, so no optimiser writes on after it.


def batcher_config() -> rr.ChunkBatcherConfig:
    """How the bridge's recording streams batch rows into chunks (see BATCHER_FLUSH_TICK_S)."""
    return rr.ChunkBatcherConfig(flush_tick=timedelta(seconds=BATCHER_FLUSH_TICK_S))


def open_streams(outputs: Outputs, application_id: str, recording_id: str | None) -> TwoStreams:
    """The recording's two streams (viz.live_stream), each only where ``outputs`` has a sink for it: the
    file's, and the live viewers' (a server this bridge runs, or one it connects to). Both have one
    recording id, so a viewer of both shows one recording."""

    def stream() -> rr.RecordingStream:
        return rr.RecordingStream(application_id, recording_id=recording_id, batcher_config=batcher_config())

    full = stream() if outputs.save else None
    if full is not None and recording_id is None:
        recording_id = full.get_recording_id()
    live = stream() if (outputs.connect or outputs.serves) else None
    return TwoStreams(full, live)


class OutputError(ValueError):
    """The chosen outputs are inconsistent or impossible."""


def grpc_url(host: str, port: int) -> str:
    return f"rerun+http://{host}:{port}/proxy"


def web_viewer_url(host: str, web_port: int, grpc_port: int) -> str:
    """The address to open in a browser: the web viewer, told which gRPC server to read."""
    query = urllib.parse.quote(grpc_url(host, grpc_port), safe="")
    return f"http://{host}:{web_port}/?url={query}"


def _check_port(name: str, port: int) -> None:
    if not isinstance(port, int) or not 1 <= port <= 65535:
        raise OutputError(f"{name} must be a TCP port 1..65535, got {port!r}")


@dataclass(frozen=True)
class Outputs:
    """The output modes, as the ROS parameters / CLI flags of the same names give them."""

    spawn: bool = False
    web: bool = False
    connect: str = ""
    save: str = ""
    grpc_port: int = DEFAULT_GRPC_PORT
    web_port: int = DEFAULT_WEB_PORT
    multi_host: bool = False
    server_memory_limit: str = DEFAULT_SERVER_MEMORY_LIMIT

    def __post_init__(self):
        if not (self.spawn or self.web or self.connect or self.save):
            raise OutputError(
                "no output chosen: give at least one of --spawn, --web, --connect URL, --save PATH "
                "(or the ROS parameters spawn, web, connect, save)"
            )
        _check_port("grpc_port", self.grpc_port)
        _check_port("web_port", self.web_port)
        if self.web and self.web_port == self.grpc_port:
            raise OutputError(f"web_port and grpc_port must differ, both are {self.web_port}")
        if self.connect and not (self.connect.startswith(URL_SCHEMES) and self.connect.endswith("/proxy")):
            raise OutputError(
                f"connect URL {self.connect!r} must start with one of {URL_SCHEMES} and end in /proxy, "
                f"e.g. {grpc_url(LOOPBACK, DEFAULT_GRPC_PORT)}"
            )
        if self.save and Path(self.save).is_dir():
            raise OutputError(f"save path {self.save!r} is a directory; give a file name ending in .rrd")

    @property
    def bind(self) -> str:
        return ALL_INTERFACES if self.multi_host else LOOPBACK

    @property
    def serves(self) -> bool:
        """Whether the bridge hosts its own gRPC server (for the viewers it starts)."""
        return self.spawn or self.web

    @property
    def public_host(self) -> str:
        """The host name others use to reach this machine's servers."""
        return socket.gethostname() if self.multi_host else LOOPBACK


def _check_free(bind: str, port: int, what: str) -> None:
    """Fail now, with the port named, rather than have the server thread die in the background."""
    with socket.socket() as s:
        try:
            s.bind((bind, port))
        except OSError as exc:
            raise OutputError(f"{what} port {port} on {bind} is not free ({exc.strerror}); choose another") from None


def _wait_for_port(host: str, port: int, proc: subprocess.Popen, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while True:
        with socket.socket() as s:
            if s.connect_ex((host, port)) == 0:
                return
        if proc.poll() is not None:
            raise OutputError(f"the web viewer exited with code {proc.returncode} before serving port {port}")
        if time.monotonic() > deadline:
            raise OutputError(f"the web viewer did not open port {port} within {timeout:.0f} s")
        time.sleep(_PORT_POLL_S)


class LiveOutputs:
    """The sinks of one recording and the viewer processes started for it.

    No layout is given with the sinks: the scene sends the one framed on the world once the World is known
    (:meth:`viz.scene.Scene.world`). A default given here as well would be a second layout in every recording,
    and a viewer opening the file may take either (a 4 × 4 world was then framed as an 8 × 8 one)."""

    def __init__(self, rec: TwoStreams, outputs: Outputs):
        self._rec = rec
        self.outputs = outputs
        self._viewers: dict[str, subprocess.Popen] = {}
        self._reported: set[str] = set()
        self.web_url: str | None = None
        self._closed = False
        if outputs.serves:
            _check_free(outputs.bind, outputs.grpc_port, "gRPC server (grpc_port)")
        if outputs.web:
            _check_free(outputs.bind, outputs.web_port, "web viewer (web_port)")
        if outputs.save:
            path = Path(outputs.save)
            path.parent.mkdir(parents=True, exist_ok=True)
            if os.environ.get(cw_env.RESTARTED_VARIABLE):
                keep_earlier_part(path)  # a launcher restarted this bridge: add to its recording
            rec.full.set_sinks(rr.FileSink(path))
        live_sinks = []
        if outputs.connect:
            live_sinks.append(rr.GrpcSink(outputs.connect))
        if outputs.serves:
            live_sinks.append(
                rr.GrpcServerSink(
                    bind_ip=outputs.bind, port=outputs.grpc_port, server_memory_limit=outputs.server_memory_limit
                )
            )
        if live_sinks:
            rec.live.set_sinks(*live_sinks)
        try:
            if outputs.web:
                self._start_web()
            if outputs.spawn:
                self._start_native()
        except BaseException:
            self.close()
            raise

    def _popen(self, name: str, argv: list[str], **kwargs) -> subprocess.Popen:
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, **kwargs)
        self._viewers[name] = proc
        return proc

    def _start_web(self) -> None:
        o = self.outputs
        own_server = grpc_url(o.public_host, o.grpc_port)
        proc = self._popen(
            "web",
            [rerun_executable(), "--serve-web", "--bind", o.bind, "--web-viewer-port", str(o.web_port), own_server],
        )
        _wait_for_port(LOOPBACK, o.web_port, proc, VIEWER_START_TIMEOUT_S)
        self.web_url = web_viewer_url(o.public_host, o.web_port, o.grpc_port)

    def _start_native(self) -> None:
        # Its own session: the viewer window outlives the bridge, with what it has received.
        o = self.outputs
        self._popen(
            "native",
            [rerun_executable(), "--bind", o.bind, "--connect", grpc_url(LOOPBACK, o.grpc_port)],
            start_new_session=True,
        )

    def check(self) -> list[str]:
        """Flush, and return problems not reported before: a failed sink, a viewer that exited."""
        found: dict[str, str] = {}
        try:
            self._rec.flush(timeout_sec=CHECK_FLUSH_TIMEOUT_S)
        except RuntimeError as exc:
            found["sink"] = f"a Rerun sink failed ({exc}); logging goes on to the other outputs, ROS side unaffected"
        for name, proc in self._viewers.items():
            if proc.poll() is not None:
                found[name] = f"the {name} viewer exited with code {proc.returncode}"
        fresh = [text for key, text in found.items() if key not in self._reported]
        self._reported.update(found)
        return fresh

    def close(self) -> list[str]:
        """Flush everything (the .rrd gets its footer, then its chunks compacted) and stop the web viewer; the
        native window stays. Returns what was done to the saved file, in words."""
        if self._closed:
            return []
        self._closed = True
        try:
            self._rec.flush(timeout_sec=CLOSE_FLUSH_TIMEOUT_S)
        except RuntimeError:
            pass  # a dead network sink; the file sink has still been flushed
        self._rec.disconnect()
        web = self._viewers.get("web")
        if web is not None and web.poll() is None:
            web.terminate()
            try:
                web.wait(timeout=VIEWER_STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                web.kill()
                web.wait()
        return [optimize_file(Path(self.outputs.save))] if self.outputs.save else []
