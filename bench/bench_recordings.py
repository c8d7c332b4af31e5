"""What a game's recordings cost: .rrd size and chunks, MCAP size, and the recorder's CPU share.

Plays one ``catchwater demo`` (the demo's own game unless ``--params``), with a second recorder of its own
(``catchwater record``) whose CPU time is taken from the kernel when it exits, and optionally a second viz
bridge from another checkout (``--compare-viz DIR``: its ``viz`` package is imported from DIR, e.g. an
older version of the bridge) recording the same game, so two versions are measured on the same game.

    .venv/bin/python bench/bench_recordings.py [--params FILE] [--compare-viz DIR] [--out DIR] [--time-limit S]

Figures are per minute of simulated rain (the bag's last Scores.rain_time) and of wall time.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rerun.chunk import RrdReader

from catchwater_bag import bag
from catchwater_game.ops.launcher import entry_point
from catchwater_msgs_py import topics
from viz import paths

#: Runs the viz node of the ``viz`` package in the directory given first (ahead of this checkout's editable
#: install, whose import hook would otherwise win over sys.path).
COMPARE_VIZ = """
import importlib.machinery, sys
sys.path.insert(0, sys.argv.pop(1))
sys.meta_path.sort(key=lambda finder: finder is not importlib.machinery.PathFinder)
# Modules that moved out of catchwater_game since the light .rrd landed, under their old names.
import catchwater_model.geometry, catchwater_model.orientation, catchwater_model.parts, catchwater_msgs_py.codes
for old, new in (("parts", catchwater_model.parts), ("geometry", catchwater_model.geometry),
                 ("orientation", catchwater_model.orientation), ("codes", catchwater_msgs_py.codes)):
    sys.modules.setdefault("catchwater_game." + old, new)
import viz
assert viz.__file__.startswith(sys.path[0]), viz.__file__
from viz.node import main
sys.exit(main(["viz", *sys.argv[1:]]))
"""


def rrd_figures(path: Path, rain_min: float) -> str:
    chunks = RrdReader(path).stream().to_chunks()
    particle = [c for c in chunks if str(c.entity_path) == paths.PARTICLES]
    rows = sum(c.num_rows for c in particle)
    size = path.stat().st_size / 1e6
    return (
        f"{path.name}: {size:.1f} MB ({size / rain_min:.1f} MB per minute of rain), {len(chunks)} chunks, "
        f"particles {rows} rows in {len(particle)} chunks"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, default=None, help="parameters file for the demo")
    parser.add_argument("--compare-viz", type=Path, default=None, help="a directory holding another viz package")
    parser.add_argument("--out", type=Path, default=None, help="where the runs go (default: a temporary folder)")
    parser.add_argument("--time-limit", type=float, default=None, help="the demo's time limit, seconds")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-recordings-"))
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    recorder = subprocess.Popen(
        entry_point("catchwater", "catchwater_game.ops.cli", "record", "--output", str(out / "bench-bag")),
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    started = time.monotonic()
    compare = None
    if args.compare_viz is not None:
        compare = subprocess.Popen(
            [sys.executable, "-c", COMPARE_VIZ, str(args.compare_viz), "--save", str(out / "compare.rrd")],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    demo = ["demo", "--headless", "--runs-dir", str(out / "runs")]
    if args.params is not None:
        demo += ["--params", str(args.params)]
    if args.time_limit is not None:
        demo += ["--time-limit", str(args.time_limit)]
    done = subprocess.run(entry_point("catchwater", "catchwater_game.ops.cli", *demo), env=env, capture_output=True)
    (out / "demo.log").write_bytes(done.stdout + done.stderr)
    print(f"demo exited {done.returncode} after {time.monotonic() - started:.0f} s (its output: {out}/demo.log)")
    if compare is not None:
        compare.send_signal(signal.SIGINT)
        compare.wait(timeout=300)
    recorder.send_signal(signal.SIGINT)
    _, _, usage = os.wait4(recorder.pid, 0)
    wall = time.monotonic() - started
    cpu = usage.ru_utime + usage.ru_stime

    (run_dir,) = (out / "runs").iterdir()
    rain_s = max(m.rain_time for _, m in bag.decoded(out / "bench-bag", {topics.SCORES}))
    rain_min = rain_s / 60.0
    print(f"rain {rain_s:.1f} s simulated, {wall:.0f} s wall in all")
    print(rrd_figures(run_dir / "game.rrd", rain_min))
    if compare is not None:
        print("compare " + rrd_figures(out / "compare.rrd", rain_min))
    mcap = bag.find_mcap(out / "bench-bag")
    size = mcap.stat().st_size / 1e6
    counts = {t: info["count"] for t, info in bag.topics(out / "bench-bag").items()}
    print(
        f"bag: {size:.1f} MB ({size / rain_min:.1f} MB per minute of rain, {size / (wall / 60):.1f} MB per wall minute)"
    )
    print(f"bag messages: {sum(counts.values())} ({counts.get(topics.PARTICLES, 0)} particle frames)")
    print(f"recorder CPU: {cpu:.1f} s in {wall:.0f} s wall = {100 * cpu / wall:.1f} % of one core")
    print(f"runs in {out}")
    return done.returncode


if __name__ == "__main__":
    sys.exit(main())
