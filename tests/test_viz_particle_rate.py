"""The bridge logs particles at ``particle_rate_hz`` of simulated time, float32, exactly as published; and the
saved file's chunks are compacted when the recording closes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import viz_recording
from rerun.chunk import RrdReader
from ros_fixtures import wait_until

from catchwater_msgs_py.pointcloud import to_pointcloud2
from viz import outputs, paths, rrd_files
from viz.cloud_limit import CloudLimit
from viz.scene import Scene

FRAME_S = 1.0 / 30.0


def _scene(path: Path, **kwargs) -> tuple[rr.RecordingStream, Scene]:
    rec = rr.RecordingStream("catchwater_test", batcher_config=outputs.batcher_config())
    rec.set_sinks(rr.FileSink(path))
    return rec, Scene(rec, **kwargs)


def _frame(i: int, n: int = 200, stamp: float | None = None):
    xyz = np.random.default_rng(i).uniform(0, 4, (n, 3)).astype(np.float32)
    speed = np.full(n, 1.0, np.float32)
    return xyz, to_pointcloud2(xyz, {"speed": speed}, stamp=i * FRAME_S if stamp is None else stamp)


def test_frames_are_thinned_to_the_rate_in_sim_time_and_kept_exact(tmp_path):
    path = tmp_path / "p.rrd"
    rec, scene = _scene(path, particle_rate_hz=15.0)
    sent = {}
    for i in range(60):  # 2 s of a 30 Hz simulation: every other frame is logged
        xyz, cloud = _frame(i)
        sent[round(i * FRAME_S, 6)] = xyz
        scene.particles(cloud)
    xyz, cloud = _frame(99, stamp=0.5)  # an earlier time (a restarted simulation) is logged, not skipped
    scene.particles(cloud)
    rec.flush()
    rec.disconnect()
    sent[0.5] = xyz  # frame 15 (t = 0.5 s) itself was skipped: odd
    rows = viz_recording.rows(path, "Points3D:positions", paths.PARTICLES)
    assert scene.frames_logged == len(rows) == 31
    assert sorted(round(r.sim_time, 6) for r in rows) == sorted(
        [round(i * FRAME_S, 6) for i in range(0, 60, 2)] + [0.5]
    )
    for row in rows:
        np.testing.assert_array_equal(np.asarray(row.value, np.float32), sent[round(row.sim_time, 6)])


def test_a_bad_rate_is_refused(tmp_path):
    with pytest.raises(ValueError, match="particle rate"):
        _scene(tmp_path / "p.rrd", particle_rate_hz=0.0)


def _tiny_chunks(path: Path, frames: int = 300, points: int = 50) -> None:
    """A recording of one chunk per row, as the bridge's stream wrote before it batched."""
    rec = rr.RecordingStream("catchwater_test", batcher_config=rr.ChunkBatcherConfig(flush_num_rows=1))
    rec.set_sinks(rr.FileSink(path))
    for i in range(frames):
        rec.set_time(paths.SIM_TIME, duration=i * FRAME_S)
        rec.log(paths.PARTICLES, rr.Points3D(_frame(i, points)[0]))
        rec.log(paths.score(1), rr.Scalars(float(i)))
    rec.flush()
    rec.disconnect()


def test_the_saved_file_is_compacted_in_place_and_keeps_every_row(tmp_path):
    path = tmp_path / "p.rrd"
    _tiny_chunks(path)
    before = len(RrdReader(path).stream().to_chunks())
    note = rrd_files.optimize_file(path)
    assert "optimised" in note, note
    chunks = RrdReader(path).stream().to_chunks()
    assert before >= 600 and len(chunks) <= 10, (before, len(chunks))
    assert len(viz_recording.rows(path, "Points3D:positions", paths.PARTICLES)) == 300
    assert [r.value[0] for r in viz_recording.rows(path, "Scalars:scalars", paths.score(1))] == [
        float(i) for i in range(300)
    ]
    assert not path.with_name(path.name + ".optimizing").exists()


def test_a_file_that_cannot_be_optimised_is_kept(tmp_path):
    path = tmp_path / "broken.rrd"
    path.write_bytes(b"not a recording")
    note = rrd_files.optimize_file(path)
    assert "kept the unoptimised file" in note
    assert path.read_bytes() == b"not a recording"


#: A process that does what the bridge does when its recording closes: compact the saved file.
CLOSING = "import sys; from viz import rrd_files; print(rrd_files.optimize_file(sys.argv[1]), flush=True)"
KILL_DEADLINE_S = 120.0


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        found += [int(c) for c in (task / "children").read_text().split()]
    return found


def _optimiser(pid: int) -> int | None:
    """The ``rerun rrd optimize`` child of ``pid``, once it runs (not while it is still a forked Python: the
    closing process's own command line says ``optimize_file``, and a fork stopped before its parent-death
    signal is armed would never die — the flake this once was)."""
    for child in _children(pid):
        try:
            if Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")[1:3] == [b"rrd", b"optimize"]:
                return child
        except FileNotFoundError:
            pass
    return None


def _gone(pid: int) -> bool:
    """Exited (a zombie counts: it runs no more)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except FileNotFoundError:
        return True


def test_a_compaction_killed_midway_keeps_the_whole_recording_and_is_finished_later(tmp_path):
    path = tmp_path / "game.rrd"
    _tiny_chunks(path, frames=600, points=400)
    original = path.read_bytes()
    partial = rrd_files.partial_path(path)
    closing = subprocess.Popen([sys.executable, "-c", CLOSING, str(path)], stdout=subprocess.DEVNULL)
    try:
        optimiser = wait_until(lambda: _optimiser(closing.pid), KILL_DEADLINE_S, "the optimiser to start")

        def caught_writing() -> bool:
            """The optimiser frozen while its copy is on disk and not yet renamed (it cannot finish now)."""
            os.kill(optimiser, signal.SIGSTOP)
            if partial.exists():
                return True
            os.kill(optimiser, signal.SIGCONT)
            return False

        wait_until(caught_writing, KILL_DEADLINE_S, f"{partial.name} to be written", interval=0.005)
        closing.kill()  # kill -9 of the closing process, in the middle of its compaction
        assert closing.wait(timeout=30) == -signal.SIGKILL
        # The optimiser dies with it (parent-death signal), stopped or not: nothing writes on afterwards.
        wait_until(lambda: _gone(optimiser), 30, "the orphaned optimiser to die")
    finally:
        if closing.poll() is None:
            closing.kill()
            closing.wait()
    assert path.read_bytes() == original, "the recording was touched before its copy was complete"
    assert partial.exists(), "the kill left no partial copy: the test did not kill during the compaction"
    assert len(viz_recording.rows(path, "Points3D:positions", paths.PARTICLES)) == 600

    note = rrd_files.recover_file(path)  # what `catchwater view` does first
    assert note is not None and "optimised" in note, note
    assert not partial.exists()
    assert len(RrdReader(path).stream().to_chunks()) <= 10
    assert len(viz_recording.rows(path, "Points3D:positions", paths.PARTICLES)) == 600
    assert rrd_files.recover_file(path) is None


def test_a_stale_partial_copy_does_not_stop_the_next_compaction(tmp_path):
    path = tmp_path / "game.rrd"
    _tiny_chunks(path, frames=50)
    rrd_files.partial_path(path).write_bytes(b"half a copy from a killed bridge")
    assert "optimised" in rrd_files.optimize_file(path)
    assert not rrd_files.partial_path(path).exists()
    assert len(viz_recording.rows(path, "Points3D:positions", paths.PARTICLES)) == 50


def test_a_cloud_over_the_point_cap_or_beyond_the_byte_rate_is_refused_and_the_rest_logged(tmp_path):
    """Clouds are unsigned: a forger's stamps can race simulated time ahead, so the byte budget runs on
    the wall clock (here a fake one), and one oversized cloud is refused outright."""

    now = [0.0]
    per_frame = 200 * 16  # x, y, z, speed as float32
    limit = CloudLimit(max_points=1000, bytes_per_s=5 * per_frame, clock=lambda: now[0])
    rec, scene = _scene(tmp_path / "limits.rrd", cloud_limit=limit)
    with pytest.raises(ValueError, match="1001 points, more than the 1000"):
        scene.particles(_frame(0, n=1001)[1])
    # Ten frames a second of simulated time apart, all at one wall-clock moment: five fit the budget.
    refused = 0
    for i in range(1, 11):
        try:
            scene.particles(_frame(i, stamp=float(i))[1])
        except ValueError as exc:
            assert "MB a second" in str(exc)
            refused += 1
    assert (scene.frames_logged, refused) == (5, 5)
    now[0] += 1.0  # a second later the budget is whole again
    assert scene.particles(_frame(11, stamp=11.0)[1]) is not None
    assert limit.refused == {"points": 1, "rate": 5}
    rec.flush()
    rec.disconnect()
    rows = viz_recording.rows(tmp_path / "limits.rrd", "Points3D:positions", paths.PARTICLES)
    assert len(rows) == 6 and max(len(r.value) for r in rows) == 200


def test_cloud_limits_must_be_positive():

    for points, rate in ((0, 1.0), (10, 0.0), (10, float("nan"))):
        with pytest.raises(ValueError):
            CloudLimit(points, rate)
