"""A kernel compiled in the process and the same kernel loaded from numba's cache give the same bits.

A game's sim often compiles its kernels (a fresh checkout, a changed source) while the replay of that
game loads them from the cache the game wrote. Replays are exact to the bit only if both run the same
arithmetic; with ``fastmath=True`` they did not (catchwater_sim.sph.kernels.FASTMATH says why). Two
fresh processes share one cache directory that holds every kernel the bootstrap compiled but the two pair
passes (density_sums, pair_forces, where the arithmetic is): the first compiles those, the second loads
them, and each runs the same dam break and prints a digest of every particle's position and velocity.
(An empty cache would compile every kernel: 30 s instead of 8 s, the same claim.)
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import catchwater_sim.sph

#: Where numba keeps the kernels the bootstrap compiled (its default: beside the sources).
BOOTSTRAP_CACHE = Path(catchwater_sim.sph.__file__).parent / "__pycache__"
#: The cache files of the kernels the first process must compile itself.
PAIR_PASSES = ("density.density_sums-", "forces.pair_forces-")
WHERE = "from catchwater_sim.sph.density import density_sums; print(density_sums._cache._cache_path)"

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


def _cache_without_the_pair_passes(cache_dir: Path) -> None:
    """Fill ``cache_dir`` with the bootstrap's kernels but the pair passes, where numba will look for them."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir)}
    done = subprocess.run([sys.executable, "-c", WHERE], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    target = Path(done.stdout.strip().splitlines()[-1])
    target.mkdir(parents=True, exist_ok=True)
    for cached in BOOTSTRAP_CACHE.glob("*.nb[ic]"):
        if not cached.name.startswith(PAIR_PASSES):
            shutil.copy2(cached, target / cached.name)


def test_a_compiled_and_a_cached_sph_run_give_the_same_bits(tmp_path):
    _cache_without_the_pair_passes(tmp_path / "numba-cache")
    compiled = _run(tmp_path / "numba-cache")
    loaded = _run(tmp_path / "numba-cache")
    # The two ways were really taken: the first process compiled the pair loops, the second loaded them.
    for name, (hits, misses) in compiled["stats"].items():
        assert hits == 0 and misses > 0, (name, compiled["stats"])
    for name, (hits, misses) in loaded["stats"].items():
        assert hits > 0 and misses == 0, (name, loaded["stats"])
    assert compiled["particles"] == loaded["particles"] > 100
    assert loaded["digest"] == compiled["digest"]
