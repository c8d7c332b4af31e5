"""The live stream is the file's, thinned: no raw particles, the heavy meshes at most at their rate, and it
ends on the newest row of each (viz.live_stream). Two real Rerun streams write two files, read back."""

from __future__ import annotations

import subprocess

import numpy as np
import rerun as rr
from launch_support import free_ports
from ros_fixtures import wait_until
from viz_recording import rows

from viz import live_stream, outputs, paths, rrd_files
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
        streams.log(paths.score(1), rr.Scalars(float(k)))
        streams.send_held()
    _close(streams)
    full, live = tmp_path / "full.rrd", tmp_path / "live.rrd"

    assert len(rows(full, "Points3D:positions", paths.PARTICLES)) == frames
    assert rows(live, "Points3D:positions", paths.PARTICLES) == []
    assert streams.left_out == frames
    # The scores plot gets every row; the diagnostic figures one every 2 s (the first, and the newest at the close).
    assert len(rows(live, "Scalars:scalars", paths.score(1))) == frames
    stats = sorted(r.sim_time for r in rows(live, "Scalars:scalars", paths.sim_stat("particles")))
    assert stats[0] == 0.0 and abs(stats[-1] - 0.05 * (frames - 1)) < 1e-9 and len(stats) == 2, stats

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


def test_the_parts_and_zones_go_live_as_static_rows_and_the_file_keeps_their_times(tmp_path):
    clock = Clock()
    streams = _streams(tmp_path, clock)
    streams.set_time(paths.SIM_TIME, duration=2.0)
    for path in (paths.part(7), paths.part_inner(7), paths.zone(1), paths.zone_label(1), paths.zone_water(1)):
        streams.log(path, rr.Points3D([[0, 0, 1]]))
    _close(streams)
    live = {r.entity: r.sim_time for r in rows(tmp_path / "live.rrd", "Points3D:positions")}
    full = {r.entity: r.sim_time for r in rows(tmp_path / "full.rrd", "Points3D:positions")}
    assert full == dict.fromkeys(full, 2.0) and len(full) == 5
    # The board is static live; a zone's water level changes with the scores and keeps its time.
    assert live == {paths.part(7): None, paths.part_inner(7): None, paths.zone(1): None, paths.zone_label(1): None,
                    paths.zone_water(1): 2.0}  # fmt: skip


#: A late viewer of the test below: the rain's frames logged (5 a second, each sent live), ~12 MB in all.
LATE_FRAMES = 600
SPRAY_POINTS = 1_700


def test_a_viewer_that_connects_late_gets_the_whole_board_and_only_the_last_seconds_of_the_water(tmp_path):
    """Through the bridge's real gRPC server at its default buffer, and the real ``rerun`` viewer binary saving
    what it is sent: every part placed before the rain reaches it (static rows the server keeps), the water
    only from its last seconds (before, the server kept the whole game, and a late web viewer was 50 s behind)."""
    (port,) = free_ports(1)
    live = rr.RecordingStream("catchwater_test", recording_id="late", batcher_config=outputs.batcher_config())
    live.set_sinks(
        rr.GrpcServerSink(bind_ip="127.0.0.1", port=port, server_memory_limit=outputs.DEFAULT_SERVER_MEMORY_LIMIT)
    )
    clock = Clock()
    streams = TwoStreams(None, live, clock=clock)
    rng = np.random.default_rng(5)
    streams.set_time(paths.SIM_TIME, duration=0.0)
    parts = 60
    for pid in range(parts):  # ~6 kB each, as a placed part's mesh
        streams.log(paths.part(pid), rr.Mesh3D(vertex_positions=rng.random((500, 3), dtype=np.float32)))
    streams.log(paths.zone(1), rr.Boxes3D(mins=[[0, 0, 0]], sizes=[[1, 1, 0.02]]))
    for k in range(LATE_FRAMES):
        clock.now += 0.2
        streams.set_time(paths.SIM_TIME, duration=0.2 * (k + 1))
        streams.log(paths.SPRAY, rr.Points3D(rng.random((SPRAY_POINTS, 3), dtype=np.float32)))
        if k % 5 == 4:
            streams.flush(timeout_sec=10)  # a chunk a second, as the bridge's batcher makes them
    last = 0.2 * LATE_FRAMES
    late = tmp_path / "late.rrd"
    argv = [rrd_files.rerun_executable(), f"rerun+http://127.0.0.1:{port}/proxy", "--save", str(late)]
    viewer = subprocess.Popen([*argv, "--bind", "127.0.0.1", "--port", "auto"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)  # fmt: skip
    try:

        def spray():
            got = rows(late, "Points3D:positions", paths.SPRAY, live=True)
            return got if any(abs(r.sim_time - last) < 1e-6 for r in got) else None

        got = wait_until(spray, 60, "the late viewer to receive the newest rain frame")
        board = rows(late, "Mesh3D:vertex_positions", f"{paths.PARTS}/**", live=True)
        zones = rows(late, "Boxes3D:half_sizes", paths.zone(1), live=True)
    finally:
        viewer.kill()
        viewer.wait(10)
        streams.disconnect()
    assert sorted(int(r.entity.rsplit("/", 1)[1]) for r in board) == list(range(parts)), len(board)
    assert len(zones) == 1
    # At most ~1 MiB of rain (each frame ~20 kB): the newest seconds only, none of the first.
    times = sorted(r.sim_time for r in got)
    assert 5 <= len(times) <= 80, len(times)
    assert times[0] > last - 20.0, times[0]
