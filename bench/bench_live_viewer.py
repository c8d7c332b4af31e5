"""How far behind the game a spectator's live web viewer is, and how many bytes a second it is sent.

Runs ``catchwater up --web --save`` with two bots at the packaged default settings (or ``--params``), opens
the printed viewer URL in Debian's chromium, headless with software WebGL, at ``--window`` (the issue's
640 × 400 by default), and samples once a second until the game is over and a few seconds after:

- the simulation time the viewer shows (its own time cursor on ``sim_time``, read from the page as
  bench_viewer_playback.py does) against the simulation times published (Scores, heard by a probe in this
  process); the *latency* is how long ago, in wall seconds, the view went out of date (a newer time was
  published);
- the viewer's play state (``following`` keeps it at the newest data) and the frames its page drew;
- the bytes a second the bridge's gRPC server sends the viewer (``bytes_acked`` of its TCP connections, from
  ``ss``), and the growth of the ``.rrd`` it writes beside (the file gets every row, the live stream fewer:
  viz/live_stream.py).

    .venv/bin/python bench/bench_live_viewer.py [--window 640x400] [--scale S] [--params P] [--limit 600]
        [--grpc-port P] [--json FILE]
    .venv/bin/python bench/bench_live_viewer.py --params catchwater_game/demo.yaml --join-at 45 --shots DIR

``--join-at`` opens the viewer only once the game has run that long (a spectator who comes late);
``--shots`` saves the first sampled view, the first caught-up one and the last; ``--scale`` draws the page at
S device pixels per CSS pixel (as bench_viewer_playback.py); ``--json`` writes every sample.
"""

from __future__ import annotations

import argparse
import bisect
import json
import os
import random
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import rclpy  # noqa: E402
from bench_viewer_playback import Viewer  # noqa: E402
from catchwater_msgs.msg import GameState, Scores  # noqa: E402
from machine import CHROMIUM  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from catchwater_msgs_py import env, qos, topics  # noqa: E402
from catchwater_msgs_py.codes import Phase  # noqa: E402
from viz import paths, view_flags  # noqa: E402

URL = re.compile(r"(http://127\.0\.0\.1:\d+/\?url=\S+)")
SAMPLE_S = 1.0
GRPC_PORT = view_flags.DEFAULT_GRPC_PORT  # the bridge's server that `up --web` starts
_ACKED = re.compile(r"bytes_acked:(\d+)")


def live_bytes(port: int = GRPC_PORT) -> int:
    """Bytes sent so far on the established TCP connections from ``port`` (and acknowledged), from ``ss``."""
    out = subprocess.run(["ss", "-tinH", "state", "established", f"( sport = :{port} )"], capture_output=True,
                         text=True, check=False).stdout  # fmt: skip
    return sum(int(n) for n in _ACKED.findall(out))


#: Seconds sampled after the game is over (the viewer should still show its end).
AFTER_S = 10.0


class Published:
    """(wall, sim time) of every Scores the simulation published, and whether the game is over."""

    def __init__(self):
        self.node = rclpy.create_node("bench_live_viewer")
        self.times: list[tuple[float, float]] = []
        self.over_at: float | None = None
        self.node.create_subscription(Scores, topics.SCORES, self._scores, qos.reader(topics.SCORES))
        self.node.create_subscription(GameState, topics.GAME_STATE, self._state, qos.reader(topics.GAME_STATE))
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        threading.Thread(target=self.executor.spin, daemon=True).start()

    def _scores(self, msg) -> None:
        self.times.append((time.monotonic(), float(msg.sim_time)))

    def _state(self, msg) -> None:
        if msg.phase == Phase.OVER and self.over_at is None:
            self.over_at = time.monotonic()

    def newest(self) -> float | None:
        return self.times[-1][1] if self.times else None

    def stale_since(self, sim_time: float) -> float | None:
        """Wall time at which a view of ``sim_time`` went out of date: the first Scores *past* it was published
        (None: nothing newer yet). While the simulation time stands still (before the rain, after the game) a
        view of the newest time is up to date however long ago that time was first published."""
        sims = [s for _, s in self.times]
        at = bisect.bisect_right(sims, sim_time)
        return self.times[at][0] if at < len(self.times) else None


def _shot(viewer: Viewer, path: Path) -> bool:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(viewer.browser.screenshot(viewer.tab))
    print(f"screenshot {path}")
    return True


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--window", default="640x400", help="browser window size, WxH")
    parser.add_argument("--grpc-port", type=int, default=GRPC_PORT, help="the bridge's gRPC port (its viz parameter)")
    parser.add_argument("--json", type=Path, help="write the samples here (one object per sample)")
    parser.add_argument(
        "--scale", type=float, default=1.0, help="device pixels per CSS pixel (0.5: a quarter of the pixels)"
    )
    parser.add_argument("--params", type=Path, help="parameters file for `up` (default: the packaged ones)")
    parser.add_argument("--limit", type=float, default=600.0, help="wall seconds before giving up")
    parser.add_argument(
        "--join-at",
        type=float,
        default=0.0,
        metavar="SIM_S",
        help="open the viewer once the simulation has published this time (a late spectator)",
    )
    parser.add_argument(
        "--shots", type=Path, help="save screenshots here: the first sampled view, the first caught-up one and the last"
    )
    args = parser.parse_args()
    if not CHROMIUM.exists():
        print(f"no browser at {CHROMIUM} (scripts/ensure-system-packages.sh installs Debian's chromium)")
        return 2
    window = tuple(int(v) for v in args.window.split("x"))
    environ = env.ros_environment(dict(os.environ))
    environ["ROS_DOMAIN_ID"] = os.environ.get("ROS_DOMAIN_ID", str(random.randint(120, 160)))
    os.environ.update(environ)
    with tempfile.TemporaryDirectory(prefix="bench-live-") as tmp:
        work = Path(tmp)
        environ["ROS_LOG_DIR"] = str(work / "log")
        rrd = work / "live.rrd"
        argv = [str(Path(sys.executable).with_name("catchwater")), "up", "--web", "--save", str(rrd)]
        argv += ["--bot", "a:greedy", "--bot", "b:random", "--runs-dir", str(work / "runs")]
        argv += ["--params", str(args.params)] if args.params else []
        up = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=environ,
                              start_new_session=True)  # fmt: skip
        lines: list[str] = []
        threading.Thread(target=lambda: lines.extend(up.stdout), daemon=True).start()
        rclpy.init()
        published = Published()
        viewer = None
        try:
            deadline = time.monotonic() + 120
            while not (found := URL.search("".join(lines))) and time.monotonic() < deadline:
                time.sleep(0.2)
            if not found:
                print("no viewer URL from `up`:\n" + "".join(lines[-30:]))
                return 1
            while (published.newest() or 0.0) < args.join_at and time.monotonic() < deadline + args.limit:
                time.sleep(0.2)
            viewer = Viewer(None, window, work, args.scale, url=found.group(1))
            rows = []
            started = time.monotonic()
            print(" wall s | newest sim | shown sim | latency s | state     | frames/s | MB file | MB live | load")
            last = (started, 0, 0)
            shot_first = False
            live0 = live_bytes(args.grpc_port)
            while time.monotonic() - started < args.limit:
                time.sleep(SAMPLE_S)
                try:
                    wall, cursor, frames = viewer.sample()
                except AssertionError:
                    continue  # the page did not answer in time: busy
                newest = published.newest()
                size = rrd.stat().st_size if rrd.exists() else 0
                fps = (frames - last[1]) / (wall - last[0])
                rate = (size - last[2]) / (wall - last[0])
                last = (wall, frames, size)
                if cursor is None or cursor.timeline != paths.SIM_TIME or newest is None:
                    continue
                stale_at = published.stale_since(cursor.time_s)
                latency = 0.0 if stale_at is None else max(wall - stale_at, 0.0)
                live = live_bytes(args.grpc_port) - live0
                over = published.over_at is not None and wall > published.over_at
                rows.append(
                    (wall - started, newest, cursor.time_s, latency, cursor.play_state, fps, size, rate, live, over)
                )
                print(f" {wall - started:6.0f} | {newest:10.1f} | {cursor.time_s:9.1f} | {latency:9.1f} | "
                      f"{cursor.play_state:9s} | {fps:8.1f} | {size / 1e6:7.1f} | {live / 1e6:7.1f} | "
                      f"{os.getloadavg()[0]:.1f}", flush=True)  # fmt: skip
                if args.shots and len(rows) == 1:
                    _shot(viewer, args.shots / "opened.png")
                if args.shots and latency < 1.0 and not shot_first:
                    shot_first = _shot(viewer, args.shots / "caught-up.png")
                if published.over_at is not None and time.monotonic() - published.over_at > AFTER_S:
                    if args.shots:
                        _shot(viewer, args.shots / "after.png")
                    break
        finally:
            if viewer is not None:
                viewer.close()
            os.killpg(up.pid, 2)
            try:
                up.wait(60)
            except subprocess.TimeoutExpired:
                os.killpg(up.pid, 9)
            published.executor.shutdown()  # before the context, or its spin thread dies with a traceback
            published.node.destroy_node()
            rclpy.shutdown()
        if not rows:
            print("no samples")
            return 1
        if args.json:
            keys = ("wall_s", "newest_sim_s", "shown_sim_s", "latency_s", "play_state", "frames_per_s", "file_bytes",
                    "file_bytes_per_s", "live_bytes", "over")  # fmt: skip
            args.json.write_text("\n".join(json.dumps(dict(zip(keys, r, strict=True))) for r in rows) + "\n")
        latencies = [r[3] for r in rows]
        span = rows[-1][0] - rows[0][0]
        print(
            f"window {args.window} at scale {args.scale:g}: latency median {statistics.median(latencies):.1f} s, max {max(latencies):.1f} s "
            f"over {len(rows)} samples; frames/s median {statistics.median(r[5] for r in rows):.1f}; "
            f"live stream {(rows[-1][8] - rows[0][8]) / span / 1e3:.0f} kB/s on average; "
            f"file {(rows[-1][6] - rows[0][6]) / span / 1e3:.0f} kB/s "
            f"(max {max(r[7] for r in rows) / 1e3:.0f} kB/s in one second); the game over: "
            f"{'yes' if published.over_at else 'no'}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
