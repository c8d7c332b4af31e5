"""The benchmark script runs end to end at toy size and prints its table."""

from __future__ import annotations

import importlib.util
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "bench" / "bench_sph.py"


def test_bench_runs_at_toy_size(capsys):
    spec = importlib.util.spec_from_file_location("bench_sph", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(["--sizes", "500", "--steps", "2", "--repeats", "2", "--warmup", "0.01", "--threads", "1", "--no-jit"])
    out = capsys.readouterr().out
    assert "M particle-steps/s" in out
    row = next(line for line in out.splitlines() if line.strip().startswith("1 "))
    ms_per_step, rate = (float(v) for v in row.split()[1:3])
    assert ms_per_step > 0.0 and rate > 0.0
