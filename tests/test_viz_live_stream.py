"""The live stream is the file's, thinned: no raw particles, the heavy meshes at most at their rate, and it
ends on the newest row of each (viz.live_stream). Two real Rerun streams write two files, read back."""

from __future__ import annotations

import numpy as np
import rerun as rr
from viz_recording import rows

from viz import live_stream, paths
from viz.live_stream import TwoStreams


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _streams(tmp_path, clock):
    full = rr.RecordingStream("catchwater_test", recording_id="one")
    live = rr.RecordingStream("catchwater_test", recording_id="one")
    full.set_sinks(rr.FileSink(tmp_path / "full.rrd"))
    live.set_sinks(rr.FileSink(tmp_path / "live.rrd"))
    return TwoStreams(full, live, clock=clock)


def _close(streams: TwoStreams) -> None:
    streams.send_held(all_of_them=True)
    streams.flush(timeout_sec=10)
    streams.disconnect()


def test_live_gets_no_particles_the_meshes_at_their_rate_and_the_newest_row_last(tmp_path):
    clock = Clock()
    streams = _streams(tmp_path, clock)
    streams.log(paths.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rate_hz = live_stream.THINNED[paths.FREE_WATER]
    frames = 40  # 2 s of frames at 20 Hz
    for k in range(frames):
        clock.now += 0.05
        streams.set_time(paths.SIM_TIME, duration=0.05 * k)
        streams.log(paths.PARTICLES, rr.Points3D(np.zeros((3, 3), np.float32)))
        streams.log(paths.STREAMS, rr.LineStrips3D([[[0, 0, k], [0, 0, k + 1]]]))
        streams.log(paths.sim_stat("particles"), rr.Scalars(float(k)))
        streams.send_held()
    _close(streams)
    full, live = tmp_path / "full.rrd", tmp_path / "live.rrd"

    assert len(rows(full, "Points3D:positions", paths.PARTICLES)) == frames
    assert rows(live, "Points3D:positions", paths.PARTICLES) == []
    assert streams.left_out == frames
    # Scalars are light: every one goes live too.
    assert len(rows(live, "Scalars:scalars", paths.sim_stat("particles"))) == frames

    full_streams = rows(full, "LineStrips3D:strips", paths.STREAMS)
    live_streams = sorted(rows(live, "LineStrips3D:strips", paths.STREAMS), key=lambda r: r.sim_time)
    assert len(full_streams) == frames
    assert 2 * rate_hz - 1 <= len(live_streams) <= 2 * rate_hz + 1, len(live_streams)
    # Each held row is sent at the time it was logged at, and the last one sent is the newest.
    times = [r.sim_time for r in live_streams]
    assert times == sorted(set(times))
    assert abs(times[-1] - 0.05 * (frames - 1)) < 1e-9
    assert live_streams[-1].value == full_streams[-1].value
    assert len(rows(live, "ViewCoordinates:xyz", paths.WORLD)) == 1


def test_a_held_row_is_replaced_by_a_newer_one_and_static_rows_are_never_held(tmp_path):
    clock = Clock()
    streams = _streams(tmp_path, clock)
    surface = paths.SURFACE
    streams.set_time(paths.SIM_TIME, duration=1.0)
    streams.log(surface, rr.Points3D([[0, 0, 1]]))  # sent: the first of its entity
    streams.set_time(paths.SIM_TIME, duration=1.1)
    streams.log(surface, rr.Points3D([[0, 0, 2]]))  # held
    streams.set_time(paths.SIM_TIME, duration=1.2)
    streams.log(surface, rr.Points3D([[0, 0, 3]]))  # replaces the held one
    streams.log(surface, rr.Points3D([[9, 9, 9]]), static=True)
    assert streams.send_held() == 0  # its period is not over
    clock.now += 1.0
    assert streams.send_held() == 1
    _close(streams)
    live = [r for r in rows(tmp_path / "live.rrd", "Points3D:positions", surface) if r.sim_time is not None]
    assert [(r.sim_time, r.value[0][2]) for r in sorted(live, key=lambda r: r.sim_time)] == [(1.0, 1.0), (1.2, 3.0)]
    assert streams.replaced == 1


def test_without_a_live_viewer_or_a_file_only_the_other_stream_is_written(tmp_path):
    full = rr.RecordingStream("catchwater_test")
    full.set_sinks(rr.FileSink(tmp_path / "full.rrd"))
    streams = TwoStreams(full, None)
    streams.log(paths.PARTICLES, rr.Points3D([[0, 0, 0]]))
    assert streams.send_held() == 0 and streams.left_out == 0
    streams.flush(timeout_sec=10)
    streams.disconnect()
    assert len(rows(tmp_path / "full.rrd", "Points3D:positions", paths.PARTICLES)) == 1
