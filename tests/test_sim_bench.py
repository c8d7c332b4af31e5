"""The simulation benchmark runs end to end at toy size (its own process and a counter process over DDS)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "bench" / "bench_sim.py"


def test_bench_runs_at_toy_size(ros_env):
    args = ["--seconds", "1", "--particles", "300", "--intensity", "20000", "--threads", "1"]
    done = subprocess.run([sys.executable, str(BENCH), *args], env=ros_env, capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    out = done.stdout + done.stderr
    assert done.returncode == 0, out
    factor = re.search(r"real-time factor \(flat out\): ([0-9.]+)", out)
    alive = re.search(r"particles alive: mean (\d+)", out)
    published = re.search(r"clouds: published (\d+), received (\d+)", out)
    assert factor and alive and published, out
    assert float(factor.group(1)) > 0.0
    assert int(alive.group(1)) >= 300
    assert int(published.group(1)) == 30  # 1 s at 30 frames/s
    assert re.search(r"per frame: sph [0-9.]+ ms, collisions [0-9.]+ ms, flow network [0-9.]+ ms, publishing", out)
