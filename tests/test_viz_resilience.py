"""The bridge outlives its peers: publishers killed and restarted, a Rerun server that dies under it."""

from __future__ import annotations

import signal
import socket

import viz_recording as rec_read
from launch_support import free_ports
from peers import viz_feeder as feed
from ros_fixtures import wait_until
from viz_support import TIMEOUT_S, check_epoch, feeder, start_viz, stop_viz, wait_for_epoch

from viz import outputs, paths, rrd_files

#: The line the bridge logs when a sink fails (once, however often flushing fails afterwards).
SINK_FAILED = "a Rerun sink failed"
#: Frames of the second feeder in the sink test: long enough (at 30 Hz) to span several output checks.
LONG_FRAMES = 75


def free_port() -> int:
    return free_ports(1)[0]


def port_open(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def test_the_bridge_picks_up_restarted_publishers(tmp_path, spawn, ros_env):
    rrd = tmp_path / "restart.rrd"
    viz = start_viz(spawn, ros_env, "--save", str(rrd))
    first = feeder(spawn, 1, hold_in=tmp_path)
    wait_for_epoch(rrd, first, 1)
    first.proc.kill(signal.SIGKILL)
    first.proc.wait_exit()

    second = feeder(spawn, 2, hold_in=tmp_path)  # a restarted game server and simulation: later revision and time
    wait_for_epoch(rrd, second, 2)
    assert viz.alive()
    second.proc.stop()
    assert stop_viz(viz) == 0, viz.log_path.read_text()

    check_epoch(rrd, 1)
    check_epoch(rrd, 2)
    clears = rec_read.rows(rrd, "Clear:is_recursive", f"{paths.PARTS}/**")
    assert [r.entity for r in clears] == [paths.part(feed.EPOCH2_REMOVED)]  # the undone part, nothing else
    meshes = [r.entity for r in rec_read.rows(rrd, "Mesh3D:vertex_positions", f"{paths.PARTS}/**")]
    assert meshes.count(paths.part(1)) == 1  # republished World: the unchanged part is not logged again


def test_a_dead_rerun_server_is_reported_once_and_recording_goes_on(tmp_path, spawn, ros_env):
    port = free_port()
    server = spawn(
        [rrd_files.rerun_executable(), "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)], name="rerun-server"
    )
    wait_until(lambda: port_open(port), TIMEOUT_S, f"the Rerun server on port {port}")
    rrd = tmp_path / "sink.rrd"
    viz = start_viz(spawn, ros_env, "--connect", outputs.grpc_url("127.0.0.1", port), "--save", str(rrd))
    first = feeder(spawn, 1, hold_in=tmp_path)
    wait_for_epoch(rrd, first, 1)
    first.proc.kill(signal.SIGKILL)
    first.proc.wait_exit()

    server.kill(signal.SIGKILL)
    server.wait_exit()
    wait_until(lambda: SINK_FAILED in viz.output(), TIMEOUT_S, "the bridge to report the lost server")
    second = feeder(spawn, 2, LONG_FRAMES, hold_in=tmp_path)
    wait_for_epoch(rrd, second, 2, LONG_FRAMES)
    assert viz.alive()
    second.proc.stop()
    assert stop_viz(viz) == 0
    log = viz.log_path.read_text()
    assert log.count(SINK_FAILED) == 1, log
    check_epoch(rrd, 2, LONG_FRAMES)
