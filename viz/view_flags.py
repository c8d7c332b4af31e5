"""The flags of ``catchwater view`` and ``python -m viz view``, in one place and cheap to import.

``catchwater`` builds its whole command line on every start (a bot's too), so this module imports no
Rerun; :mod:`viz.outputs` takes its default ports from here.
"""

from __future__ import annotations

import argparse

#: The viewer's default ports: the web viewer's HTTP port and the gRPC port recordings are served on.
DEFAULT_WEB_PORT = 9090
DEFAULT_GRPC_PORT = 9876


def add_view_arguments(p: argparse.ArgumentParser, multi_host: bool = True) -> None:
    """The viewer's flags, for ``python -m viz view`` and ``catchwater view`` alike (one list, one help)."""
    p.add_argument("--web", action="store_true", help="serve it to a browser instead of the native viewer")
    p.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT, help="HTTP port of the web viewer (with --web)")
    p.add_argument(
        "--grpc-port", type=int, default=DEFAULT_GRPC_PORT, help="port the recording is served on to the viewer"
    )
    if multi_host:
        p.add_argument("--multi-host", action="store_true", help="listen on every interface, not only loopback")


def view_argv(args) -> list[str]:
    """The flags of :func:`add_view_arguments` as ``python -m viz view`` takes them."""
    out = ["--web-port", str(args.web_port), "--grpc-port", str(args.grpc_port)]
    return out + (["--web"] if args.web else []) + (["--multi-host"] if getattr(args, "multi_host", False) else [])
