"""How fast the web viewer plays a recording: viewer time advanced per second of wall time, from its start and
from a point late in it, with the viewer's frame rate.

Each ``.rrd`` is served as ``catchwater view FILE --web`` serves it and opened in Debian's chromium, headless
with software WebGL (the flags of tests/test_viz_browser.py). The viewer's own state is read from the page
(``window._handle.viewer_state()``, decoded by tests/viewer_state.py): the active recording, its timeline,
time cursor and play state. Playing starts with the viewer's Space key (from the end, where a file opens, it plays
from the start); the late point is reached by typing a time into the time panel's time field. A frame counter
(``requestAnimationFrame``) gives the frames the page drew.

    .venv/bin/python bench/bench_viewer_playback.py RRD [RRD ...] [--seconds S] [--late F] [--window WxH] [--scale S]

Per recording: seconds until it was loaded, then for each start point the speed (timeline seconds per wall
second: 1.0 is real time), frames per second, and timeline seconds per frame. Rerun advances the time cursor
by the frame's duration capped at 0.1 s, so below 10 frames per second the speed is 0.1 x fps: the renderer,
not the data, then sets it. ``--scale`` draws the page at S device pixels per CSS pixel (the same layout, S² the
pixels to rasterise): with a small S the software renderer, not the recording, is left out of the figure.
Figures on a loaded machine are pessimistic; compare recordings in one run.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import socket

from browser_support import CHROMIUM_FLAGS, DevToolsPipe  # noqa: E402
from launch_support import descendants, free_ports  # noqa: E402
from machine import CHROMIUM  # noqa: E402
from viewer_state import READ_STATE, Cursor, cursor  # noqa: E402

from viz import outputs, paths  # noqa: E402
from viz.cli import view_command  # noqa: E402

#: Clock ticks per second of /proc/<pid>/stat's CPU times.
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
#: Counts the frames the page draws, from before the viewer starts.
FRAME_COUNTER = "window.__frames = 0; (function tick() { window.__frames++; requestAnimationFrame(tick); })();"
LOAD_TIMEOUT_S = 600.0
CALL_TIMEOUT_S = 120.0
SAMPLE_INTERVAL_S = 1.0
#: Where the (collapsed) time panel's controls are, in CSS pixels from the page's bottom-left or bottom-right
#: corner: its play/pause button, and the time field at its right end.
PLAY_BUTTON = (27, 14)
TIME_FIELD_FROM_RIGHT = (100, 14)


class Viewer:
    """One headless chromium tab on a web viewer's URL; with ``rrd``, a recording served to it as ``catchwater
    view FILE --web`` serves it (``url`` is then made here)."""

    def __init__(
        self,
        rrd: Path | None,
        window: tuple[int, int],
        workdir: Path,
        scale: float = 1.0,
        gl: tuple[str, ...] = (),
        url: str | None = None,
    ):
        self.server = None
        if rrd is not None:
            web_port, grpc_port = free_ports(2)
            self.server = subprocess.Popen(
                view_command(str(rrd), web=True, web_port=web_port, grpc_port=grpc_port),
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
            self._wait_for_port(web_port)
            url = outputs.web_viewer_url(outputs.LOOPBACK, web_port, grpc_port)
        self.window = window
        flags = [
            f
            for f in CHROMIUM_FLAGS
            if not f.startswith(("--window-size", *(("--use-gl", "--use-angle") if gl else ())))
        ]
        flags += gl
        flags += [f"--window-size={window[0]},{window[1]}", f"--force-device-scale-factor={scale:g}"]
        self.browser = DevToolsPipe(workdir / "profile", workdir / "chromium.log", flags=flags)
        self.tab = self.browser.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        self.tab = self.browser.call("Target.attachToTarget", {"targetId": self.tab, "flatten": True})["sessionId"]
        self.browser.call("Page.enable", session=self.tab)
        self.browser.call("Page.addScriptToEvaluateOnNewDocument", {"source": FRAME_COUNTER}, session=self.tab)
        self.opened = time.monotonic()
        self.browser.call("Page.navigate", {"url": url + "&renderer=webgl"}, session=self.tab)

    def _wait_for_port(self, port: int) -> None:

        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            with socket.socket() as s:
                if s.connect_ex((outputs.LOOPBACK, port)) == 0:
                    return
            time.sleep(0.1)
        raise RuntimeError(f"the viewer's web server did not open port {port}")

    def evaluate(self, expression: str):
        reply = self.browser.call(
            "Runtime.evaluate", {"expression": expression, "returnByValue": True}, self.tab, CALL_TIMEOUT_S
        )
        return reply["result"].get("value")

    def sample(self) -> tuple[float, Cursor | None, int]:
        """(wall time, cursor, frames drawn) at one moment: one evaluation, so all three belong together."""
        value = self.evaluate(f"[{READ_STATE}, window.__frames]")
        wall = time.monotonic()
        raw, frames = value if value else (None, 0)
        return wall, (cursor(bytes(raw)) if raw else None), int(frames or 0)

    def cpu_seconds(self) -> dict[str, float]:
        """CPU seconds used so far by the browser's processes, by their ``--type``: ``renderer`` runs the page
        (the viewer's WebAssembly), ``gpu-process`` the software rasteriser (on a machine with a GPU, the GPU does
        that work)."""
        used: dict[str, float] = {}
        for pid in descendants(self.browser.proc.pid):
            try:
                # Chromium rewrites its children's titles: the arguments may stand in one string.
                argv = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").split()
                fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue  # ended meanwhile
            kind = next((a[7:].decode() for a in argv if a.startswith(b"--type=")), "browser")
            used[kind] = used.get(kind, 0.0) + (int(fields[11]) + int(fields[12])) / CLOCK_TICKS
        return used

    def key(self, key: str, code: str, virtual: int, text: str = "") -> None:
        for kind in ("keyDown", "keyUp"):
            event = {"type": kind, "key": key, "code": code, "windowsVirtualKeyCode": virtual}
            if kind == "keyDown" and text:
                event["text"] = text
            self.browser.call("Input.dispatchKeyEvent", event, self.tab, CALL_TIMEOUT_S)

    def viewport(self) -> tuple[float, float]:
        """The page's width and height in CSS pixels (the window less what the browser keeps)."""
        view = self.browser.call("Page.getLayoutMetrics", session=self.tab)["cssLayoutViewport"]
        return view["clientWidth"], view["clientHeight"]

    def click(self, x: float, y: float, count: int = 1) -> None:
        for kind in ("mouseMoved", "mousePressed", "mouseReleased"):
            event = {"type": kind, "x": x, "y": y, "button": "left", "clickCount": count}
            self.browser.call("Input.dispatchMouseEvent", event, self.tab, CALL_TIMEOUT_S)

    def close(self) -> None:
        self.browser.close()
        if self.server is None:
            return
        self.server.terminate()
        try:
            self.server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.server.kill()
            self.server.wait()


def wait_loaded(viewer: Viewer, timeout_s: float = LOAD_TIMEOUT_S) -> Cursor:
    """Until the timeline's end has stood still for three samples (the whole file has arrived)."""
    deadline = time.monotonic() + timeout_s
    ends: list[float] = []
    while time.monotonic() < deadline:
        try:
            _, now, _ = viewer.sample()
        except AssertionError:  # no answer: the page is busy decoding, which is part of loading
            continue
        if now is not None and now.timeline == paths.SIM_TIME:
            ends.append(now.end_s)
            if len(ends) >= 3 and ends[-1] == ends[-2] == ends[-3] and ends[-1] > 0:
                return now
        time.sleep(SAMPLE_INTERVAL_S)
    raise RuntimeError(f"the recording did not finish loading within {timeout_s:.0f} s")


def set_play(viewer: Viewer, wanted: str) -> Cursor:
    """Click the play/pause button until the viewer says it is ``wanted`` (paused or playing)."""
    _, height = viewer.viewport()
    now = None
    for _ in range(4):
        _, now, _ = viewer.sample()
        if now is not None and now.play_state == wanted:
            return now
        viewer.click(PLAY_BUTTON[0], height - PLAY_BUTTON[1])
    raise RuntimeError(f"the play button did not make the viewer {wanted!r} (it is {now.play_state if now else None})")


def seek(viewer: Viewer, time_s: float) -> Cursor | None:
    """Type ``time_s`` into the time panel's time field (the viewer paused first)."""
    set_play(viewer, "paused")
    width, height = viewer.viewport()
    viewer.click(width - TIME_FIELD_FROM_RIGHT[0], height - TIME_FIELD_FROM_RIGHT[1])
    select_all = {"type": "keyDown", "key": "a", "code": "KeyA", "windowsVirtualKeyCode": 65, "modifiers": 2}
    viewer.browser.call("Input.dispatchKeyEvent", select_all, viewer.tab, CALL_TIMEOUT_S)
    viewer.browser.call("Input.dispatchKeyEvent", {**select_all, "type": "keyUp"}, viewer.tab, CALL_TIMEOUT_S)
    viewer.browser.call("Input.insertText", {"text": f"+{time_s:.3f}s"}, viewer.tab, CALL_TIMEOUT_S)
    viewer.key("Enter", "Enter", 13, "\r")
    _, now, _ = viewer.sample()
    return now


def measure(viewer: Viewer, from_s: float, seconds: float) -> dict:
    """Play from ``from_s`` on the timeline for ``seconds`` of wall time; the speed and frame rate over it."""
    seek(viewer, from_s)
    set_play(viewer, "playing")
    first = viewer.sample()
    cpu_before = viewer.cpu_seconds()
    samples = [first]
    while samples[-1][0] - first[0] < seconds:
        time.sleep(SAMPLE_INTERVAL_S)
        samples.append(viewer.sample())
        if samples[-1][1] is None or samples[-1][1].play_state != "playing":
            break  # played to the end
    cpu_after = viewer.cpu_seconds()
    playing = [s for s in samples if s[1] is not None]
    (w0, c0, f0), (w1, c1, f1) = playing[0], playing[-1]
    wall, advanced, frames = w1 - w0, c1.time_s - c0.time_s, f1 - f0
    return {
        "from_s": c0.time_s,
        "to_s": c1.time_s,
        "wall_s": wall,
        "speed": advanced / wall if wall > 0 else 0.0,
        "fps": frames / wall if wall > 0 else 0.0,
        "s_per_frame": advanced / frames if frames else 0.0,
        # CPU milliseconds per drawn frame, by process type (over the whole window, the first sample to the last).
        "cpu_ms_per_frame": {k: 1e3 * (v - cpu_before.get(k, 0.0)) / frames for k, v in cpu_after.items()}
        if frames
        else {},
    }


def _screenshots(viewer: Viewer, directory: Path | None, stem: str):
    def shot(step: str) -> None:
        if directory is not None:
            directory.mkdir(parents=True, exist_ok=True)
            (directory / f"{stem}-{step}.png").write_bytes(viewer.browser.screenshot(viewer.tab))

    return shot


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rrd", type=Path, nargs="+", help="recordings to play")
    parser.add_argument("--seconds", type=float, default=30.0, help="wall seconds of play per measurement")
    parser.add_argument("--late", type=float, default=0.8, help="the late start point, as a fraction of the range")
    parser.add_argument("--window", default="1280x800", help="browser window size, WxH")
    parser.add_argument("--scale", type=float, default=1.0, help="device pixels per CSS pixel (default 1)")
    parser.add_argument(
        "--gl", action="append", default=[], help="a chromium GL flag instead of the tests' SwiftShader ones"
    )
    parser.add_argument("--screenshots", type=Path, default=None, help="keep a screenshot of each step here")
    args = parser.parse_args()
    if not CHROMIUM.exists():
        print(f"no browser at {CHROMIUM} (scripts/ensure-system-packages.sh installs Debian's chromium)")
        return 2
    window = tuple(int(v) for v in args.window.split("x"))
    for rrd in args.rrd:
        with tempfile.TemporaryDirectory(prefix="bench-playback-") as tmp:
            viewer = Viewer(rrd, window, Path(tmp), args.scale, tuple(args.gl))
            try:
                loaded = wait_loaded(viewer)
                load_s = time.monotonic() - viewer.opened
                size = rrd.stat().st_size / 1e6
                print(f"{rrd} ({size:.1f} MB): loaded {load_s:.0f} s after opening, {loaded.timeline} "
                      f"0..{loaded.end_s:.1f} s, load average {os.getloadavg()[0]:.1f}")  # fmt: skip
                shot = _screenshots(viewer, args.screenshots, rrd.stem)
                shot("loaded")
                start = measure(viewer, 0.0, args.seconds)
                shot("played-from-start")
                late_s = args.late * loaded.end_s
                late = measure(viewer, late_s, args.seconds)
                shot("played-late")
                for m, wanted in ((start, 0.0), (late, late_s)):
                    if abs(m["from_s"] - wanted) > 0.05 * loaded.end_s + 2 * m["s_per_frame"]:
                        print(f"  (asked to play from {wanted:.1f} s, it played from {m['from_s']:.1f} s)")
                for name, m in (("from the start", start), ("late", late)):
                    print(f"  {name}: {m['from_s']:.1f} -> {m['to_s']:.1f} s in {m['wall_s']:.0f} s wall: "
                          f"speed {m['speed']:.3f}x, {m['fps']:.2f} frames/s, {m['s_per_frame']:.3f} s a frame")  # fmt: skip
                    cpu = ", ".join(f"{k} {v:.0f}" for k, v in sorted(m["cpu_ms_per_frame"].items()) if v >= 0.5)
                    print(f"    CPU ms a frame: {cpu}")
            finally:
                viewer.close()
    print(
        f"window {args.window} at scale {args.scale:g}, load average now {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
