"""The viz node across real processes: a scripted game + simulation publishes, the bridge records an .rrd.

The recording is read back and compared with what the feeder published
(``tests/peers/viz_feeder.py`` computes every value from the epoch and frame
index, so this test knows the truth without a side channel).
"""

from __future__ import annotations

import re

import numpy as np
import viz_recording as rec_read
from peers import viz_feeder as feed
from ros_fixtures import wait_until
from viz_support import (
    FILE_POLL_S,
    TIMEOUT_S,
    check_epoch,
    feeder,
    has_state,
    start_viz,
    stop_viz,
    wait_for_epoch,
)

from viz import paths


def test_the_bridge_records_parts_particles_scores_and_rejections(tmp_path, spawn, ros_env):
    rrd = tmp_path / "game.rrd"
    viz = start_viz(spawn, ros_env, "--save", str(rrd))
    source = feeder(spawn, 1, hold_in=tmp_path)
    wait_for_epoch(rrd, source, 1)
    source.proc.stop()
    assert stop_viz(viz) == 0, viz.log_path.read_text()

    check_epoch(rrd, 1)
    texts = rec_read.texts(rrd)
    assert "building started" in texts
    assert any(t.endswith("placed vertical_catcher #1 at (1, 1, 3)") for t in texts)
    assert rec_read.entities(rrd, "Mesh3D:vertex_positions", f"{paths.WATER}/**") == {
        paths.water(pid) for pid, fill in feed.FILL.items() if fill > 0
    }
    ghosts = [r.entity for r in rec_read.rows(rrd, "Mesh3D:vertex_positions", "/world/cursors/**")]
    assert sorted(ghosts) == [paths.cursor(1), paths.cursor(2)]  # published every frame, logged once each
    assert rec_read.rows(rrd, "Scalars:scalars", paths.sim_stat("particles"))
    log = viz.log_path.read_text()
    assert "particle frames received" in log
    assert "dropped a message" not in log and "RerunWarning" not in log, log
    assert "context is invalid" not in log, log  # the closing lines are not sent to a closed /rosout


#: The surface test: 10 000-particle clouds at 30 Hz, half of them standing as a pool, for this many frames.
SURFACE_POINTS = 10_000
SURFACE_FRAMES = 150
SURFACE_POOL = 0.5
#: Surfaces per second (wall clock, Rerun's log_time) the bridge must keep up while the clouds stream.
MIN_SURFACE_RATE_HZ = 5.0
CLOSING = re.compile(
    r"(\d+) particle frames received, (\d+) logged, (\d+) skipped by the particle rate, (\d+) over the cloud limits "
    r"\{[^}]*\}; (\d+) surfaces, (\d+) frames without one "
    r"\((\d+) by rate, (\d+) while busy\)"
)


def test_the_bridge_draws_the_water_surface_steadily_and_accounts_for_every_cloud(tmp_path, spawn, ros_env):
    rrd = tmp_path / "surface.rrd"
    viz = start_viz(spawn, ros_env, "--save", str(rrd))
    args = ["--points", str(SURFACE_POINTS), "--pool", str(SURFACE_POOL)]
    source = feeder(spawn, 1, SURFACE_FRAMES, *args, hold_in=tmp_path)
    wait_until(lambda: "FEEDER READY" in source.proc.output(), TIMEOUT_S, "the feeder to publish its state")
    wait_until(lambda: has_state(rrd, 1), TIMEOUT_S, "the state in the recording", FILE_POLL_S)
    source.go.touch()
    wait_until(lambda: "FEEDER DONE 1" in source.proc.output(), TIMEOUT_S, "the feeder's frames")
    source.proc.stop()
    assert stop_viz(viz) == 0, viz.log_path.read_text()

    log = viz.log_path.read_text()
    closing = CLOSING.search(log)
    assert closing, log
    received, logged, rate_skipped, over, surfaces, skipped, by_rate, busy = (int(g) for g in closing.groups())
    assert over == 0, "a default-sized cloud stream is within the cloud limits"
    assert logged + rate_skipped == received, "every cloud received is logged as particles or counted as skipped"
    assert logged > 0
    assert surfaces + skipped == received and skipped == by_rate + busy, "every cloud has a surface or is counted"
    clouds = rec_read.rows(rrd, "Points3D:positions", paths.PARTICLES)
    meshes = rec_read.rows(rrd, "Mesh3D:vertex_positions", paths.SURFACE)
    assert len(clouds) == logged and len(meshes) == surfaces

    # The surfaces came while the clouds streamed, at a rate the viewer sees as motion.
    stamps = rec_read.log_times(rrd, "Mesh3D:vertex_positions", paths.SURFACE)
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert rate >= MIN_SURFACE_RATE_HZ, f"surfaces at {rate:.1f} Hz ({surfaces} of {received} clouds)"
    pool = feed.pool_block(round(SURFACE_POOL * SURFACE_POINTS))
    for r in meshes[-3:]:  # the pool's surface: around the block, not scattered through the world
        v = np.array(r.value)
        assert len(v) > 0
        inside = np.all((v >= pool.min(axis=0) - 0.1) & (v <= pool.max(axis=0) + 0.1), axis=1)
        assert inside.mean() > 0.5, f"only {inside.mean():.0%} of the surface lies around the pool"
    assert "dropped a message" not in log and "RerunWarning" not in log, log
    assert "context is invalid" not in log, log  # the closing lines are not sent to a closed /rosout
