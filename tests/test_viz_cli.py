"""Output modes and command lines of the bridge: bad choices are refused with a reason; servers bind loopback."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import rerun as rr
from launch_support import free_ports
from rclpy.parameter import Parameter
from ros_fixtures import wait_until

from viz import cli, outputs
from viz.outputs import OutputError, Outputs


def test_at_least_one_output_is_required():
    with pytest.raises(OutputError, match="no output chosen"):
        Outputs()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"web": True, "web_port": 0}, "web_port"),
        ({"web": True, "grpc_port": 70000}, "grpc_port"),
        ({"web": True, "web_port": 9000, "grpc_port": 9000}, "must differ"),
        ({"connect": "http://127.0.0.1:9876"}, "must start with"),
        ({"connect": "rerun+http://127.0.0.1:9876"}, "/proxy"),
    ],
)
def test_inconsistent_outputs_are_refused(kwargs, match):
    with pytest.raises(OutputError, match=match):
        Outputs(**kwargs)


def test_a_directory_is_not_a_recording_path(tmp_path):
    with pytest.raises(OutputError, match="directory"):
        Outputs(save=str(tmp_path))


def test_servers_bind_loopback_unless_multi_host():
    assert Outputs(web=True).bind == "127.0.0.1"
    assert Outputs(web=True, multi_host=True).bind == "0.0.0.0"


def test_the_web_url_names_the_viewer_and_its_grpc_server():
    url = outputs.web_viewer_url("127.0.0.1", 9090, 9876)
    assert url == "http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy"


def test_flags_become_parameter_overrides_and_ros_arguments_pass_through():
    argv = ["catchwater-viz", "--web", "--web-port", "9100", "--save", "a.rrd", "--ros-args", "-p", "spawn:=true"]
    args, overrides = cli.node_arguments(argv)
    given = {p.name: p.value for p in overrides}
    assert given == {"web": True, "web_port": 9100, "save": "a.rrd"}
    assert all(p.type_ in (Parameter.Type.BOOL, Parameter.Type.INTEGER, Parameter.Type.STRING) for p in overrides)
    assert not args.multi_host


def test_view_opens_the_file_on_loopback(tmp_path):
    rrd = tmp_path / "game.rrd"
    rrd.write_bytes(b"")
    native = cli.view_command(str(rrd))
    web = cli.view_command(str(rrd), web=True, web_port=9200, grpc_port=9201)
    for argv in (native, web):
        assert argv[argv.index("--bind") + 1] == "127.0.0.1" and argv[-1] == str(rrd)
    assert "--serve-web" in web and web[web.index("--web-viewer-port") + 1] == "9200"
    with pytest.raises(OutputError, match="no recording"):
        cli.view_command(str(tmp_path / "missing.rrd"))


def test_the_node_refuses_to_start_without_an_output(ros_env):
    done = subprocess.run([sys.executable, "-m", "viz"], env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "no output chosen" in done.stderr


def test_view_of_a_missing_file_fails_with_the_reason(ros_env, tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "viz", "view", str(tmp_path / "nope.rrd")],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert "no recording" in done.stderr


def test_a_taken_port_is_refused_up_front(ros_env):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        argv = [sys.executable, "-m", "viz", "--web", "--grpc-port", str(port), "--web-port", str(port + 1)]
        done = subprocess.run(argv, env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert f"port {port}" in done.stderr and "not free" in done.stderr


def test_the_web_viewer_of_view_goes_when_view_is_killed(ros_env, tmp_path):
    """`catchwater view --web` killed with SIGKILL (nothing of it runs on) takes its `rerun --serve-web` along:
    such orphans once kept half a core each for half an hour."""

    rrd = tmp_path / "tiny.rrd"
    rec = rr.RecordingStream("catchwater_test")
    rec.set_sinks(rr.FileSink(rrd))
    rec.log("point", rr.Points3D([[0.0, 0.0, 0.0]]))
    rec.flush()
    rec.disconnect()
    web_port, grpc_port = free_ports(2)
    argv = [sys.executable, "-m", "viz", "view", str(rrd), "--web", "--web-port", str(web_port)]
    view = subprocess.Popen([*argv, "--grpc-port", str(grpc_port)], env=ros_env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:

        def viewer() -> int | None:
            children = Path(f"/proc/{view.pid}/task/{view.pid}/children").read_text().split()
            return int(children[0]) if children else None

        child = wait_until(viewer, 60, "the rerun viewer to start")

        def serving() -> bool:
            with socket.socket() as probe:
                return probe.connect_ex(("127.0.0.1", web_port)) == 0

        wait_until(serving, 60, "the web viewer's port")
        view.send_signal(signal.SIGKILL)
        view.wait(10)

        def gone() -> bool:
            try:
                os.kill(child, 0)
            except ProcessLookupError:
                return True
            return Path(f"/proc/{child}/stat").read_text().split(") ")[1].startswith("Z")  # a zombie has ended

        wait_until(gone, 10, f"the viewer {child} to end with its parent")
    finally:
        try:
            os.killpg(view.pid, signal.SIGKILL)  # whatever is left of the group
        except ProcessLookupError:
            pass
        view.wait(10)
