"""The live stream is the file's, thinned: no raw particles, the heavy meshes at most at their rate, and it
ends on the newest row of each (viz.live_stream). Two real Rerun streams write two files, read back."""

from __future__ import annotations

import subprocess

import numpy as np
import rerun as rr
from catchwater_msgs.msg import Part, World
from launch_support import free_ports
from ros_fixtures import wait_until
from viz_recording import rows

from catchwater_model.parts import by_name
from viz import live_stream, meshes, outputs, paths, rrd_files
from viz.live_stream import TwoStreams
from viz.scene import BOARD_SKINS, Scene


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
    # The file gets every row; live, the scores plot one every 2 s and the diagnostic figures one every 5 s: over
    # these 2 s the first and the newest (sent at the close), each at the time it was logged at.
    assert len(rows(full, "Scalars:scalars", paths.score(1))) == frames
    for path in (paths.score(1), paths.sim_stat("particles")):
        times = sorted(r.sim_time for r in rows(live, "Scalars:scalars", path))
        assert times[0] == 0.0 and abs(times[-1] - 0.05 * (frames - 1)) < 1e-9 and len(times) == 2, (path, times)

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


def test_the_board_and_zones_go_live_as_static_rows_and_the_file_keeps_each_part_at_its_time(tmp_path):
    clock = Clock()
    streams = _streams(tmp_path, clock)
    streams.set_time(paths.SIM_TIME, duration=2.0)
    for path in (paths.part(7), paths.part_inner(7), paths.zone(1), paths.zone_label(1), paths.zone_water(1)):
        streams.log(path, rr.Points3D([[0, 0, 1]]))
    streams.log_live(paths.board_skin(1, "tee", "outer"), rr.Points3D([[0, 0, 1]]))
    _close(streams)
    live = {r.entity: r.sim_time for r in rows(tmp_path / "live.rrd", "Points3D:positions")}
    full = {r.entity: r.sim_time for r in rows(tmp_path / "full.rrd", "Points3D:positions")}
    assert full == dict.fromkeys(full, 2.0) and len(full) == 5
    # Live: the board, not each part; static; a zone's water level changes with the scores and keeps its time.
    assert live == {paths.board_skin(1, "tee", "outer"): None, paths.zone(1): None, paths.zone_label(1): None,
                    paths.zone_water(1): 2.0}  # fmt: skip


#: A late viewer of the test below: the rain's frames logged (5 a second, each sent live), ~12 MB in all.
LATE_FRAMES = 600
SPRAY_POINTS = 1_700


def _board_world(revision: int, placed) -> World:
    """A World of ``placed`` parts: (id, type name, cell, orientation, owner) each."""
    msg_parts = [Part(id=pid, type=by_name(name).code, cell=list(cell), orientation=o, owner=owner)
                 for pid, name, cell, o, owner in placed]  # fmt: skip
    return World(revision=revision, size=[8, 8, 6], cell_size=1.0, parts=msg_parts)


def _last(path, component: str, entity: str):
    got = rows(path, component, entity)
    return got[-1].value if got else None


def test_the_live_board_draws_each_part_where_the_file_draws_it(tmp_path):
    """The scene's live board (one mesh per owner and type, a pose per part) puts every vertex of every part
    where the file's own mesh of that part has it; a part taken away leaves the board, a type gone clears."""
    streams = _streams(tmp_path, Clock())
    scene = Scene(streams)
    scene.start()
    placed = [(1, "tee", (2, 3, 1), 5, 1), (2, "straight", (0, 0, 0), 0, 2), (3, "straight", (4, 1, 2), 17, 2),
              (4, "elbow", (6, 6, 5), 9, 1), (5, "five_way", (3, 3, 3), 22, 1)]  # fmt: skip
    scene.world(_board_world(1, placed))
    scene.world(_board_world(2, placed[:2] + placed[3:4]))  # the second straight and the five-way taken away
    _close(streams)
    live, full = tmp_path / "live.rrd", tmp_path / "full.rrd"

    assert rows(live, "Mesh3D:vertex_positions", f"{paths.PARTS}/**") == []
    assert rows(full, "Mesh3D:vertex_positions", f"{paths.BOARD}/**") == []
    kept = placed[:2] + placed[3:4]
    for pid, name, cell, o, owner in kept:
        expected = meshes.part_meshes(name, cell, o, 1.0)
        for skin, mesh in zip(BOARD_SKINS, expected, strict=True):
            entity = paths.board_skin(owner, name, skin)
            local = np.asarray(_last(live, "Mesh3D:vertex_positions", entity), dtype=np.float64)
            shifts = _last(live, "InstancePoses3D:translations", entity)
            turns = _last(live, "InstancePoses3D:mat3x3", entity)
            assert len(shifts) == len(turns) == sum(1 for _, n, _, _, w in kept if (n, w) == (name, owner))
            # Rerun keeps a Mat3x3 by columns: read back as rows, it is the transpose, as row vectors need.
            drawn = [local @ np.asarray(m, dtype=np.float64).reshape(3, 3) + np.asarray(t)
                     for t, m in zip(shifts, turns, strict=True)]  # fmt: skip
            assert any(np.allclose(d, mesh.vertices, atol=1e-5) for d in drawn), (pid, skin)
            assert full_mesh_matches(full, paths.part(pid) if skin == "outer" else paths.part_inner(pid), mesh)
    for name, owner in (("straight", 2), ("five_way", 1)):
        poses = rows(live, "InstancePoses3D:translations", paths.board_skin(owner, name, "outer"))
        if name == "straight":
            assert len(poses[-1].value) == 1  # one of its two straights left
        else:
            assert rows(live, "Clear:is_recursive", paths.board(owner, name)), "a type gone is cleared"


def full_mesh_matches(path, entity: str, mesh) -> bool:
    got = rows(path, "Mesh3D:vertex_positions", entity)
    return bool(got) and np.allclose(np.asarray(got[0].value), mesh.vertices, atol=1e-6)


def test_a_viewer_that_connects_late_gets_the_whole_board_and_only_the_last_seconds_of_the_water(tmp_path):
    """Through the bridge's real gRPC server at its default buffer, and the real ``rerun`` viewer binary saving
    what it is sent: every part placed before the rain reaches it (the scene's live board: static rows the
    server keeps), the water only from its last seconds (before, the server kept the whole game, and a late
    web viewer was 50 s behind; and a mesh per part, 60 of them ~0.8 MB, overflowed a small buffer)."""
    (port,) = free_ports(1)
    live = rr.RecordingStream("catchwater_test", recording_id="late", batcher_config=outputs.batcher_config())
    live.set_sinks(
        rr.GrpcServerSink(bind_ip="127.0.0.1", port=port, server_memory_limit=outputs.DEFAULT_SERVER_MEMORY_LIMIT)
    )
    clock = Clock()
    streams = TwoStreams(None, live, clock=clock)
    rng = np.random.default_rng(5)
    streams.set_time(paths.SIM_TIME, duration=0.0)
    scene = Scene(streams)
    scene.start()
    names = ("straight", "elbow", "tee", "cross", "five_way", "vertical_catcher", "horizontal_catcher")
    cells = [(i, j, k) for k in range(6) for j in range(8) for i in range(8)]
    chosen = rng.choice(len(cells), size=60, replace=False)
    placed = [(pid, names[pid % len(names)], cells[c], int(rng.integers(24)), 1 + pid % 2)
              for pid, c in enumerate(chosen)]  # fmt: skip
    scene.world(_board_world(1, placed))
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
        poses = rows(late, "InstancePoses3D:translations", f"{paths.BOARD}/**", live=True)
        board_meshes = rows(late, "Mesh3D:vertex_positions", f"{paths.BOARD}/**", live=True)
        zones = rows(late, "Boxes3D:half_sizes", paths.zone(1), live=True)
    finally:
        viewer.kill()
        viewer.wait(10)
        streams.disconnect()
    # Every part: a pose in its owner's and type's group, each group's two skins with their mesh.
    outer = {r.entity: r.value for r in poses if r.entity.endswith("/outer")}
    groups = {(owner, name) for _, name, _, _, owner in placed}
    assert set(outer) == {paths.board_skin(owner, name, "outer") for owner, name in groups}
    assert sum(len(v) for v in outer.values()) == len(placed)
    assert {r.entity for r in board_meshes} == {paths.board_skin(o, n, s) for o, n in groups for s in BOARD_SKINS}
    assert len(zones) == 1
    # At most ~1 MiB of rain (each frame ~20 kB): the newest seconds only, none of the first.
    times = sorted(r.sim_time for r in got)
    assert 5 <= len(times) <= 80, len(times)
    assert times[0] > last - 20.0, times[0]
