"""Debian's chromium, headless, driven over its DevTools pipe (``--remote-debugging-pipe``: JSON messages on
fds 3/4, no extra package), for the tests that look at the web viewer."""

from __future__ import annotations

import base64
import contextlib
import fcntl
import json
import os
import re
import select
import shutil
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from launch_support import group_running
from machine import CHROMIUM
from ros_fixtures import wait_until
from viz_support import TIMEOUT_S, project

from viz.blueprint import VIEW_WIDTH_FRACTION, camera

ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"
#: Software WebGL; WebGPU crashes headless here.
CHROMIUM_FLAGS = [
    "--headless=new", "--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist", "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--window-size=1280,800", "--remote-debugging-pipe",
]  # fmt: skip
#: The 3D view's part of the 1280 × 800 window (fractions): left of the side column, between the top bar and
#: the time panel.
VIEW_BOX = (0.0, 0.045, VIEW_WIDTH_FRACTION, 0.955)
RENDER_TIMEOUT_S = 120.0
SCREENSHOT_INTERVAL_S = 1.0


def _above_4(fd: int) -> int:
    """``fd`` moved to a number above 4 (close-on-exec, as os.pipe makes it)."""
    moved = fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 5)
    os.close(fd)
    return moved


class DevToolsPipe:
    """A headless chromium driven over --remote-debugging-pipe (NUL-separated JSON, we write fd 3, read fd 4)."""

    def __init__(self, profile: Path, log: Path, flags: list[str] | None = None):
        # Above fd 4, so that wiring them to fds 3/4 in the child cannot overwrite one with the other.
        to_child, self._write = (_above_4(fd) for fd in os.pipe())
        self._read, from_child = (_above_4(fd) for fd in os.pipe())

        def wire_fds():
            os.dup2(to_child, 3)
            os.dup2(from_child, 4)

        self._log = open(log, "wb")  # noqa: SIM115 — closed in close()
        argv = [str(CHROMIUM), *(flags or CHROMIUM_FLAGS), f"--user-data-dir={profile}", "about:blank"]
        self.proc = subprocess.Popen(argv, preexec_fn=wire_fds, close_fds=False, stdin=subprocess.DEVNULL,
                                     stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)  # fmt: skip
        os.close(to_child)
        os.close(from_child)
        self._buffer = b""
        self._id = 0

    def call(self, method: str, params: dict | None = None, session: str | None = None, timeout: float = 60.0):
        self._id += 1
        message = {"id": self._id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self._write, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            while b"\0" in self._buffer:
                raw, self._buffer = self._buffer.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._id:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply["result"]
            left = deadline - time.monotonic()
            if left <= 0 or self.proc.poll() is not None:
                raise AssertionError(f"chromium gave no answer to {method} (exit code {self.proc.poll()})")
            ready, _, _ = select.select([self._read], [], [], left)
            if ready:
                self._buffer += os.read(self._read, 1 << 20)

    def open(self, url: str) -> str:
        """Open ``url`` in a new tab; returns the session that drives it."""
        target = self.call("Target.createTarget", {"url": url})["targetId"]
        return self.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]

    def screenshot(self, session: str) -> bytes:
        return base64.b64decode(self.call("Page.captureScreenshot", {"format": "png"}, session=session)["data"])

    def close(self) -> None:
        """Kill the browser and its helpers (renderer, GPU, zygote: one process group), and wait until none runs:
        a helper left running would write to the profile while its folder is removed, and take CPU from what
        runs next."""
        os.close(self._write)
        os.close(self._read)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(timeout=10)
        wait_until(lambda: not group_running(self.proc.pid), 10.0, "chromium's helper processes to exit")
        self._log.close()


def view_pixels(points_m: np.ndarray, extent_m, shape: tuple[int, int]) -> np.ndarray:
    """Pixel coordinates (x right, y down) in a screenshot of ``shape`` (h, w) of world points seen by the camera
    the bridge frames for a world of ``extent_m``, inside the 3D view's :data:`VIEW_BOX`."""
    h, w = shape
    x0, y0, x1, y1 = VIEW_BOX
    left, top, width, height = x0 * w, y0 * h, (x1 - x0) * w, (y1 - y0) * h
    eye, target = camera(np.asarray(extent_m, float))
    ndc = project(np.asarray(points_m, float), eye, target, width / height)
    return np.stack([left + (ndc[:, 0] + 1) / 2 * width, top + (1 - ndc[:, 1]) / 2 * height], axis=1)


def water_pixels(pixels: np.ndarray) -> np.ndarray:
    """Pixels of the water's blue, lit or in shade, over the dark background: blue well above red and green."""
    r, g, b = (pixels[..., i].astype(np.int16) for i in range(3))
    return (b >= 90) & (b - r >= 60) & (b - g >= 25)


def listening_addresses(port: int) -> set[str]:
    """Local IPv4 addresses with a TCP socket listening on ``port`` (from /proc/net/tcp)."""
    found = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, _remote, state = line.split()[1:4]
        address, hex_port = local.split(":")
        if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
            found.add(".".join(str(b) for b in reversed(bytes.fromhex(address))))
    return found


def screenshot_when_rendered(url: str, tmp_path: Path, name: str, shows: Callable[[bytes], bool], what: str) -> bytes:
    """The first screenshot of ``url`` that ``shows`` what is awaited (``what``; fails at the deadline); the last one
    taken is kept as PNG under tmp_path and test-artifacts/."""
    browser = DevToolsPipe(tmp_path / f"{name}-profile", tmp_path / f"{name}-chromium.log")
    shots: list[bytes] = []
    try:
        tab = browser.open(url + "&renderer=webgl")

        def rendered():
            shots.append(browser.screenshot(tab))
            return shows(shots[-1])

        wait_until(rendered, RENDER_TIMEOUT_S, f"{what} in the browser ({name})",
                   SCREENSHOT_INTERVAL_S)  # fmt: skip
    finally:
        browser.close()
        if shots:
            ARTIFACTS.mkdir(exist_ok=True)
            (tmp_path / f"{name}.png").write_bytes(shots[-1])
            shutil.copy(tmp_path / f"{name}.png", ARTIFACTS / f"{name}.png")
    return shots[-1]


def viewer_url(proc) -> str:
    found = wait_until(lambda: re.search(r"(http://127\.0\.0\.1:\d+/\?url=\S+)", proc.output()), TIMEOUT_S,
                       f"the web viewer URL (log: {proc.log_path})")  # fmt: skip
    return found.group(1)
