"""The flags of ``catchwater view`` and ``python -m viz view``, and the live server's defaults, in one place
and cheap to import.

``catchwater`` builds its whole command line on every start (a bot's too), so this module imports no
Rerun; :mod:`viz.outputs` takes its default ports and buffer from here.
"""

from __future__ import annotations

import argparse

#: The viewer's default ports: the web viewer's HTTP port and the gRPC port recordings are served on.
DEFAULT_WEB_PORT = 9090
DEFAULT_GRPC_PORT = 9876
#: What the bridge's gRPC server buffers for viewers that connect late (``server_memory_limit``), KiB: the
#: static rows (the blueprint and the scene's first rows, ~140 kB; the live board, viz/live_stream.py: ~70 kB
#: for two players of four part types each, ~285 kB for all seven) and the last seconds of the rest, which a
#: late web viewer must ingest before its view is current (docs/viz.md, "A live spectator"). Smaller is a
#: shorter catch-up, but one free-water frame must fit beside the board: at 256 KiB a late viewer of a
#: pooled block of water (tests/test_viz_browser.py) never got its surface, and at 512 KiB a viewer opening
#: on a demo game was still 8 s behind in its first second.
DEFAULT_SERVER_MEMORY_KIB = 1024
#: Room for one more seat's board, KiB: four part types' board is ~35 kB, all seven types' ~140 kB.
BOARD_KIB_PER_SEAT = 96


def server_memory_limit(seats: int) -> str:
    """The server's buffer for a table of ``seats``: the default, and room for the boards beyond two seats
    (the server drops static rows last, but it drops them: a late viewer would miss parts)."""
    return f"{DEFAULT_SERVER_MEMORY_KIB + BOARD_KIB_PER_SEAT * max(0, int(seats) - 2)}KiB"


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
