"""Command lines of the bridge: the node's flags (``python -m viz [flags]``) and ``python -m viz view FILE``.

Every node flag has a ROS parameter of the same name (``--web-port`` is
``web_port``); a flag given on the command line overrides the parameter.
Servers bind loopback only unless ``--multi-host`` is given, which also opens
ROS 2 discovery beyond this machine (:mod:`catchwater_msgs_py.env`).
"""

from __future__ import annotations

import argparse
import signal
import subprocess
from pathlib import Path

from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args

from catchwater_msgs_py import parent_death
from viz import outputs, rrd_files, view_flags

#: Flags that map one-to-one onto node parameters (the destination name is the parameter name).
_PARAMETER_FLAGS = ("spawn", "web", "connect", "save", "grpc_port", "web_port", "multi_host", "recording_id")


def node_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="catchwater-viz",
        description="Log a Catchwater game to Rerun.",
        epilog="Modes combine freely, e.g. --web --save game.rrd. ROS arguments "
        "(--ros-args -p save:=game.rrd) set the same parameters.",
    )
    p.add_argument("--spawn", action="store_true", default=None, help="start the native Rerun viewer")
    p.add_argument("--web", action="store_true", default=None, help="serve the web viewer and print its URL")
    p.add_argument(
        "--connect",
        metavar="URL",
        help="stream to a running Rerun server, e.g. " + outputs.grpc_url(outputs.LOOPBACK, outputs.DEFAULT_GRPC_PORT),
    )
    p.add_argument("--save", metavar="PATH", help="write the recording to an .rrd file")
    p.add_argument(
        "--grpc-port",
        type=int,
        metavar="PORT",
        help=f"port of the bridge's own gRPC server (default {outputs.DEFAULT_GRPC_PORT})",
    )
    p.add_argument(
        "--web-port", type=int, metavar="PORT", help=f"HTTP port of the web viewer (default {outputs.DEFAULT_WEB_PORT})"
    )
    p.add_argument(
        "--multi-host",
        action="store_true",
        default=None,
        help="listen on every interface and discover ROS 2 peers beyond this machine",
    )
    p.add_argument("--recording-id", metavar="ID", help="Rerun recording id shared with other processes")
    p.add_argument("--peers", metavar="HOST,HOST,...", help="find other hosts at these addresses, without multicast")
    p.add_argument("--discovery-server", metavar="HOST[:PORT]", help="find other hosts through this discovery server")
    p.add_argument("--wan", metavar="HOST:PORT", help="watch over the internet, through the game host's gateway")
    return p


def node_arguments(argv: list[str]) -> tuple[argparse.Namespace, list[Parameter]]:
    """Parse the node's own flags (ROS arguments left for rclpy) into parameter overrides."""
    args = node_parser().parse_args(remove_ros_args(argv)[1:])
    overrides = [
        Parameter(name, value=getattr(args, name)) for name in _PARAMETER_FLAGS if getattr(args, name) is not None
    ]
    return args, overrides


def view_command(
    path: str,
    *,
    web: bool = False,
    web_port: int = outputs.DEFAULT_WEB_PORT,
    grpc_port: int = outputs.DEFAULT_GRPC_PORT,
    multi_host: bool = False,
) -> list[str]:
    """argv of the ``rerun`` binary that opens recording ``path`` natively or in the web viewer."""
    file = Path(path)
    if not file.is_file():
        raise outputs.OutputError(f"no recording at {path!r}")
    bind = outputs.ALL_INTERFACES if multi_host else outputs.LOOPBACK
    if web:
        return [
            rrd_files.rerun_executable(),
            "--serve-web",
            "--bind",
            bind,
            "--port",
            str(grpc_port),
            "--web-viewer-port",
            str(web_port),
            str(file),
        ]
    return [rrd_files.rerun_executable(), "--bind", bind, "--port", str(grpc_port), str(file)]


def view(
    path: str,
    *,
    web: bool = False,
    web_port: int = outputs.DEFAULT_WEB_PORT,
    grpc_port: int = outputs.DEFAULT_GRPC_PORT,
    multi_host: bool = False,
) -> int:
    """Open a saved recording and wait until the viewer closes; the exit code is the viewer's. A compaction
    that a killed bridge left undone is finished first (:func:`rrd_files.recover_file`)."""
    argv = view_command(path, web=web, web_port=web_port, grpc_port=grpc_port, multi_host=multi_host)
    recovered = rrd_files.recover_file(Path(path))
    if recovered:
        print(recovered, flush=True)
    if web:
        host = outputs.ALL_INTERFACES if multi_host else outputs.LOOPBACK
        print(f"Open {outputs.web_viewer_url(host, web_port, grpc_port)} in a browser (Ctrl-C to stop)", flush=True)
    # The viewer goes with this command, however it ends (a SIGKILL once left `rerun --serve-web` running).
    viewer = subprocess.Popen(argv, preexec_fn=parent_death.on_parent_death(signal.SIGTERM))
    try:
        return viewer.wait()
    except KeyboardInterrupt:
        viewer.terminate()
        return viewer.wait()


def view_main(argv: list[str]) -> int:
    """``python -m viz view FILE [flags]``: the exit status."""
    p = argparse.ArgumentParser(prog="python -m viz view", description="Open a saved Catchwater recording.")
    p.add_argument("file", help="the .rrd recording")
    view_flags.add_view_arguments(p)
    args = p.parse_args(argv)
    try:
        return view(
            args.file, web=args.web, web_port=args.web_port, grpc_port=args.grpc_port, multi_host=args.multi_host
        )
    except (outputs.OutputError, FileNotFoundError) as exc:
        p.error(str(exc))
