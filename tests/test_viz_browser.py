"""The web viewer in a real browser: Debian's chromium, headless, renders the scene the bridge serves.

Chromium is driven over its DevTools pipe (``--remote-debugging-pipe``: JSON
messages on fds 3/4, no extra package): open the viewer URL the bridge
printed, then take screenshots until the particles — all at rest, so all the
slow colour of the ramp — fill a clear share of the 3D view, or fail at the
deadline. The PNG is kept under test-artifacts/ and tmp_path.
"""

from __future__ import annotations

import base64
import io
import json
import os
import re
import select
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_viz_bridge import TIMEOUT_S, feeder, start_viz
from test_viz_resilience import free_ports

from catchwater_msgs_py.testing import python_module, wait_until
from viz import colours

pytestmark = pytest.mark.browser

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"
#: Software WebGL; WebGPU crashes headless here.
CHROMIUM_FLAGS = [
    "--headless=new", "--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist", "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--window-size=1280,800", "--remote-debugging-pipe",
]  # fmt: skip
#: Share of the 3D view's pixels that must show particle colour: far above noise, well below full cover.
MIN_PARTICLE_SHARE = 0.05
MAX_PARTICLE_SHARE = 0.9
#: Particles per frame and their drawn radius (m): enough to cover a clear share of the view, not all of it.
POINTS = 8000
PARTICLE_RADIUS_M = 0.08
#: Frames per second of the feeder here: the picture needs a few, the browser needs the CPU.
FEED_RATE_HZ = 5
#: Per-channel tolerance for a pixel to count as the particle colour (edge blending, shading).
COLOUR_TOLERANCE = 40
#: The 3D view's part of the default layout: left 3/4, between the top bar and the time panel (fractions).
VIEW_BOX = (0.0, 0.08, 0.72, 0.85)
RENDER_TIMEOUT_S = 120.0
SCREENSHOT_INTERVAL_S = 1.0


class DevToolsPipe:
    """A headless chromium driven over --remote-debugging-pipe (NUL-separated JSON, we write fd 3, read fd 4)."""

    def __init__(self, profile: Path, log: Path):
        to_child, self._write = os.pipe()
        self._read, from_child = os.pipe()

        def wire_fds():
            os.dup2(to_child, 3)
            os.dup2(from_child, 4)

        self._log = open(log, "wb")  # noqa: SIM115 — closed in close()
        self.proc = subprocess.Popen([str(CHROMIUM), *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "about:blank"],
                                     preexec_fn=wire_fds, close_fds=False, stdin=subprocess.DEVNULL,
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
        os.close(self._write)
        os.close(self._read)
        self.proc.kill()
        self.proc.wait(timeout=10)
        self._log.close()


def particle_share(png: bytes) -> float:
    """Share of the 3D view's pixels within tolerance of the slow particle colour."""
    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)
    h, w, _ = pixels.shape
    x0, y0, x1, y1 = VIEW_BOX
    view = pixels[int(y0 * h) : int(y1 * h), int(x0 * w) : int(x1 * w)]
    close = np.all(np.abs(view - np.array(colours.SLOW, np.int16)) <= COLOUR_TOLERANCE, axis=2)
    return float(close.mean())


def listening_addresses(port: int) -> set[str]:
    """Local IPv4 addresses with a TCP socket listening on ``port`` (from /proc/net/tcp)."""
    found = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, _remote, state = line.split()[1:4]
        address, hex_port = local.split(":")
        if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
            found.add(".".join(str(b) for b in reversed(bytes.fromhex(address))))
    return found


def screenshot_when_rendered(url: str, tmp_path: Path, name: str) -> bytes:
    """The first screenshot of ``url`` whose 3D view shows the particles (fails at the deadline); kept as PNG."""
    browser = DevToolsPipe(tmp_path / f"{name}-profile", tmp_path / f"{name}-chromium.log")
    shots: list[bytes] = []
    try:
        tab = browser.open(url + "&renderer=webgl")

        def rendered():
            shots.append(browser.screenshot(tab))
            return particle_share(shots[-1]) >= MIN_PARTICLE_SHARE

        wait_until(
            rendered, RENDER_TIMEOUT_S, f"the particles to appear in the browser ({name})", SCREENSHOT_INTERVAL_S
        )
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


@pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is absent (scripts/ensure-browser.sh installs it)")
def test_the_web_viewer_shows_the_particles_live_and_from_the_saved_recording(tmp_path, spawn, ros_env):
    web_port, grpc_port = free_ports(2)
    rrd = tmp_path / "browser.rrd"
    viz = start_viz(spawn, ros_env, "--web", "--web-port", str(web_port), "--grpc-port", str(grpc_port),
                    "--save", str(rrd), "--ros-args", "-p", f"particle_radius:={PARTICLE_RADIUS_M}")  # fmt: skip
    url = viewer_url(viz)
    assert f":{web_port}/" in url and f"%3A{grpc_port}%2Fproxy" in url
    assert listening_addresses(web_port) == {"127.0.0.1"}
    assert listening_addresses(grpc_port) == {"127.0.0.1"}
    source = feeder(spawn, 1, 10, "--speed", "0", "--points", str(POINTS), "--rate", str(FEED_RATE_HZ))
    wait_until(lambda: "FEEDER DONE 1" in source.proc.output(), TIMEOUT_S, "the feeder to publish")

    live = particle_share(screenshot_when_rendered(url, tmp_path, "web_viewer_live"))
    assert MIN_PARTICLE_SHARE <= live < MAX_PARTICLE_SHARE, f"particle colour covers {live:.1%} of the 3D view"
    assert viz.alive()
    source.proc.stop()
    assert viz.stop() == 0

    web_port, grpc_port = free_ports(2)
    view = spawn(python_module("viz", "view", str(rrd), "--web", "--web-port", str(web_port),
                               "--grpc-port", str(grpc_port)), name="view")  # fmt: skip
    url = viewer_url(view)
    wait_until(lambda: listening_addresses(grpc_port) and listening_addresses(web_port), TIMEOUT_S, "view's servers")
    assert listening_addresses(web_port) | listening_addresses(grpc_port) == {"127.0.0.1"}
    saved = particle_share(screenshot_when_rendered(url, tmp_path, "web_viewer_saved"))
    assert MIN_PARTICLE_SHARE <= saved < MAX_PARTICLE_SHARE, f"particle colour covers {saved:.1%} of the 3D view"
