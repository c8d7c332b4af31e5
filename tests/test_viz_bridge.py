"""The viz node across real processes: a scripted game + simulation publishes, the bridge records an .rrd.

The recording is read back and compared with what the feeder published
(``tests/peers/viz_feeder.py`` computes every value from the epoch and frame
index, so this test knows the truth without a side channel).
"""

from __future__ import annotations

import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from ros_fixtures import Proc, python_module, wait_until

from viz import paths

sys.path.insert(0, str(Path(__file__).parent / "peers"))
import viz_feeder as feed  # noqa: E402
import viz_recording as rec_read  # noqa: E402

FEEDER = str(Path(__file__).parent / "peers" / "viz_feeder.py")
FRAMES = 30
POINTS = 2000
#: Particle frames (best-effort: any may drop) the test waits for; the feeder streams until there are enough.
#: How many of the published frames arrive is a throughput question, answered by bench/bench_viz.py.
MIN_FRAMES = 10
TIMEOUT_S = 60.0
#: Reading a growing .rrd is whole-file work: poll it gently so the test does not starve the processes it watches.
FILE_POLL_S = 0.5


def start_viz(spawn, ros_env, *flags: str):
    """The viz node in its own process, Rerun in strict mode (an invalid logged value raises, not just warns)."""
    return spawn(python_module("viz", *flags), name="viz", env={**ros_env, "RERUN_STRICT": "1"})


@dataclass
class Feed:
    """A feeder process and the file that releases its particle frames (see viz_feeder --go)."""

    proc: Proc
    go: Path | None


def feeder(spawn, epoch: int, frames: int = FRAMES, *extra: str, hold_in: Path | None = None) -> Feed:
    """Start a feeder; with ``hold_in`` (a folder) it waits for :func:`wait_for_epoch` to release its frames."""
    go = None if hold_in is None else hold_in / f"go-{epoch}-{time.monotonic_ns()}"
    args = [FEEDER, "--epoch", str(epoch), "--frames", str(frames), "--points", str(POINTS), *extra]
    if go is not None:
        args += ["--go", str(go)]
    return Feed(spawn([sys.executable, *args], name=f"feeder{epoch}"), go)


def frame_of(epoch: int, sim_time: float) -> int:
    return round((sim_time - feed.EPOCH_START_S[epoch]) / feed.FRAME_DT_S)


def particle_frames(path: Path, epoch: int, *, live: bool = False) -> dict[int, list]:
    """Frame index → logged positions, for the frames of ``epoch``."""
    lo, hi = feed.frame_time(epoch, 0), feed.frame_time(epoch, FRAMES * 10)
    return {
        frame_of(epoch, r.sim_time): r.value
        for r in rec_read.rows(path, "Points3D:positions", paths.PARTICLES, live=live)
        if lo - 1e-6 <= r.sim_time <= hi
    }


def last_score_frame(frames: int = FRAMES) -> int:
    return (frames - 1) // feed.SCORE_EVERY * feed.SCORE_EVERY


def has_state(path: Path, epoch: int) -> bool:
    """The bridge has drawn ``epoch``'s parts, ghosts and water and logged its rejections (live recording)."""
    drawn = rec_read.entities(path, "Mesh3D:vertex_positions", f"{paths.WORLD}/**", live=True)
    wanted = {paths.part(pid) for pid, *_ in feed.world_parts(epoch)} | {paths.cursor(p) for p in feed.PLAYERS}
    wanted |= {paths.water(pid) for pid, fill in feed.FILL.items() if fill > 0}
    texts = rec_read.texts(path, live=True)
    return wanted <= drawn and all(any(reason in t for t in texts) for *_, reason in feed.REJECTIONS[epoch])


def has_stream(path: Path, epoch: int, frames: int) -> bool:
    """The last scores of ``epoch`` and at least MIN_FRAMES of its particle frames are in the live recording."""
    t_last = feed.frame_time(epoch, last_score_frame(frames))
    scores = rec_read.rows(path, "Scalars:scalars", paths.score(1), live=True)
    enough = len(particle_frames(path, epoch, live=True)) >= MIN_FRAMES
    return enough and any(abs(r.sim_time - t_last) < 1e-6 for r in scores)


def wait_for_epoch(path: Path, source: Feed, epoch: int, frames: int = FRAMES):
    """Wait until the bridge has drawn ``epoch``'s state, release the feeder's frames, wait until they are recorded."""
    wait_until(lambda: "FEEDER READY" in source.proc.output(), TIMEOUT_S, f"feeder {epoch} to publish its state")
    wait_until(lambda: has_state(path, epoch), TIMEOUT_S, f"epoch {epoch}'s state in {path.name}", FILE_POLL_S)
    source.go.touch()
    wait_until(lambda: f"FEEDER DONE {epoch}" in source.proc.output(), TIMEOUT_S, f"feeder {epoch}'s frames")
    wait_until(lambda: has_stream(path, epoch, frames), TIMEOUT_S, f"epoch {epoch} in {path.name}", FILE_POLL_S)


def check_epoch(path: Path, epoch: int, frames: int = FRAMES) -> None:
    """The finished recording holds ``epoch`` as the feeder published it."""
    meshes = rec_read.entities(path, "Mesh3D:vertex_positions", f"{paths.PARTS}/**")
    for pid, *_ in feed.world_parts(epoch):
        assert paths.part(pid) in meshes, f"part #{pid} has no mesh"

    logged = particle_frames(path, epoch)
    assert len(logged) >= MIN_FRAMES, f"only {len(logged)} particle frames logged"
    for k, positions in logged.items():  # every logged frame is the published one, point for point
        xyz, _ = feed.frame_cloud(epoch, k, POINTS, None)
        np.testing.assert_array_equal(np.array(positions, np.float32), xyz, err_msg=f"frame {k}")

    for player in feed.PLAYERS:
        volumes = {
            round(r.sim_time, 6): r.value[0] for r in rec_read.rows(path, "Scalars:scalars", paths.score(player))
        }
        shares = {
            round(r.sim_time, 6): r.value[0] for r in rec_read.rows(path, "Scalars:scalars", paths.fair_share(player))
        }
        for k in range(0, frames, feed.SCORE_EVERY):
            t = round(feed.frame_time(epoch, k), 6)
            volume, share = feed.score_values(epoch, k, player)
            assert volumes.get(t) == pytest.approx(volume), f"player {player} volume at frame {k}"
            assert shares.get(t) == pytest.approx(share), f"player {player} fair share at frame {k}"

    texts = rec_read.texts(path)
    for _player, _kind, _code, reason in feed.REJECTIONS[epoch]:
        assert any(reason in t and "rejected" in t for t in texts), f"no event with rejection reason {reason!r}"


def test_the_bridge_records_parts_particles_scores_and_rejections(tmp_path, spawn, ros_env):
    rrd = tmp_path / "game.rrd"
    viz = start_viz(spawn, ros_env, "--save", str(rrd))
    source = feeder(spawn, 1, hold_in=tmp_path)
    wait_for_epoch(rrd, source, 1)
    source.proc.stop()
    assert viz.stop() == 0, viz.log_path.read_text()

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
    assert viz.stop() == 0, viz.log_path.read_text()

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
