"""The viz bridge under test: started against a feeder of known frames, what it recorded read back, Rerun made
strict, a scene logging to a file, and the camera's projection."""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import viz_recording as rec_read
from peers import viz_feeder as feed
from ros_fixtures import Proc, python_module, wait_until

from viz import paths
from viz.blueprint import FOV_Y_RAD
from viz.node import SHUTDOWN_DEADLINE_S
from viz.scene import Scene

FEEDER = str(Path(__file__).parent / "peers" / "viz_feeder.py")
FRAMES = 30
TIMEOUT_S = 60.0
#: Reading a growing .rrd is whole-file work: poll it gently so the test does not starve the processes it watches.
FILE_POLL_S = 0.5


def stop_viz(viz: Proc) -> int | None:
    """SIGINT, then as long as the bridge's own shutdown may take (it closes and compacts its recording);
    the exit status."""
    return viz.stop(timeout=SHUTDOWN_DEADLINE_S + 5.0)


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


@pytest.fixture(autouse=True)
def strict_rerun():
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


class Recorded:
    """A Scene logging to a file; ``read()`` finalises the file and returns it."""

    def __init__(self, path: Path, **scene_args):
        self.path = path
        self.warnings: list[str] = []
        self.rec = rr.RecordingStream("catchwater_test")
        self.rec.set_sinks(rr.FileSink(path))
        self.scene = Scene(self.rec, warn=self.warnings.append, **scene_args)
        self.scene.start()

    def read(self) -> Path:
        self.rec.flush()
        self.rec.disconnect()
        return self.path


def project(points: np.ndarray, eye, target, aspect: float) -> np.ndarray:
    """Normalised device coordinates (x right, y up, both -1..1 inside the view) of world points."""
    forward = np.asarray(target, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = np.asarray(points, float) - eye
    depth = rel @ forward
    assert np.all(depth > 0), "a corner of the world is behind the camera"
    f = 1.0 / math.tan(FOV_Y_RAD / 2)
    return np.stack([(rel @ right) * f / (aspect * depth), (rel @ up) * f / depth], axis=1)


POINTS = 2000
#: Particle frames (best-effort: any may drop) the test waits for; the feeder streams until there are enough.
#: How many of the published frames arrive is a throughput question, answered by bench/bench_viz.py.
MIN_FRAMES = 10
