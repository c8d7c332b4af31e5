"""The bridge logs particles at ``particle_rate_hz`` of simulated time, float32, exactly as published; and the
saved file's chunks are compacted when the recording closes."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from catchwater_msgs_py.pointcloud import to_pointcloud2
from viz import outputs, paths
from viz.scene import Scene

sys.path.insert(0, str(Path(__file__).parent / "peers"))
import viz_recording  # noqa: E402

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


def test_the_saved_file_is_compacted_in_place_and_keeps_every_row(tmp_path):
    path = tmp_path / "p.rrd"
    rec = rr.RecordingStream("catchwater_test", batcher_config=rr.ChunkBatcherConfig(flush_num_rows=1))
    rec.set_sinks(rr.FileSink(path))
    for i in range(300):
        rec.set_time(paths.SIM_TIME, duration=i * FRAME_S)
        rec.log(paths.PARTICLES, rr.Points3D(_frame(i, 50)[0]))
        rec.log(paths.score(1), rr.Scalars(float(i)))
    rec.flush()
    rec.disconnect()
    before = len(RrdReader(path).stream().to_chunks())
    note = outputs.optimize_file(path)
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
    note = outputs.optimize_file(path)
    assert "kept the unoptimised file" in note
    assert path.read_bytes() == b"not a recording"
