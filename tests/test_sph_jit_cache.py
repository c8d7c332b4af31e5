"""A kernel compiled in the process and the same kernel loaded from numba's cache give the same bits.

A game's sim often compiles its kernels (a fresh checkout, a changed source) while the replay of that
game loads them from the cache the game wrote. Replays are exact to the bit only if both run the same
arithmetic; with ``fastmath=True`` they did not (catchwater_sim.sph.kernels.FASTMATH says why). Two
fresh processes share one empty cache directory: the first compiles, the second loads, and each runs
the same dam break and prints a digest of every particle's position and velocity.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

CHILD = """
import hashlib, json
import numba
import numpy as np
numba.set_num_threads(1)
from catchwater_sim.sph.density import density_sums
from catchwater_sim.sph.forces import pair_forces
from catchwater_sim.sph.scenes import dam_break
fluid = dam_break(0.3)
for _ in range(10):
    fluid.step_frame(1 / 30)
state = np.concatenate([fluid.positions.ravel(), fluid.velocities.ravel()])
print(json.dumps({
    "digest": hashlib.sha256(np.ascontiguousarray(state).tobytes()).hexdigest(),
    "particles": len(fluid.positions),
    "stats": {f.__name__: [f.stats.cache_hits.total(), f.stats.cache_misses.total()] for f in (density_sums, pair_forces)},
}))
"""


def _run(cache_dir) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir)}
    done = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_compiled_and_a_cached_sph_run_give_the_same_bits(tmp_path):
    compiled = _run(tmp_path / "numba-cache")
    loaded = _run(tmp_path / "numba-cache")
    # The two ways were really taken: the first process compiled the pair loops, the second loaded them.
    for name, (hits, misses) in compiled["stats"].items():
        assert hits == 0 and misses > 0, (name, compiled["stats"])
    for name, (hits, misses) in loaded["stats"].items():
        assert hits > 0 and misses == 0, (name, loaded["stats"])
    assert compiled["particles"] == loaded["particles"] > 100
    assert loaded["digest"] == compiled["digest"]
