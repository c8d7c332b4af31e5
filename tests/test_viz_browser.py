"""The web viewer in a real browser: Debian's chromium, headless, renders the scene the bridge serves.

Chromium is driven over its DevTools pipe (``--remote-debugging-pipe``: JSON
messages on fds 3/4, no extra package): open the viewer URL the bridge
printed, then take screenshots until the water — a known block of particles
at rest, drawn as the reconstructed surface — covers the block's projected
area in the 3D view (projected with the camera the bridge framed), or fail at
the deadline. The PNGs are kept under test-artifacts/ and tmp_path. A saved recording served by ``viz view
--web`` is looked at by tests/test_viz_stream_game.py (a real game's jet).
"""

from __future__ import annotations

import io

import numpy as np
import pytest
import viz_recording as rec_read
from browser_support import (
    VIEW_BOX,
    listening_addresses,
    screenshot_when_rendered,
    view_pixels,
    viewer_url,
    water_pixels,
)
from launch_support import free_ports
from machine import needs
from peers import viz_feeder as feed
from PIL import Image
from ros_fixtures import wait_until
from viz_support import TIMEOUT_S, feeder, start_viz, stop_viz

from viz import paths

pytestmark = [pytest.mark.browser, pytest.mark.cpu_heavy]

#: Particles per frame, all of them standing as one block of water (the feeder's pool).
POINTS = 8000
#: Frames per second of the feeder here: the picture needs a few, the browser needs the CPU.
FEED_RATE_HZ = 5
#: Of the block's projected area (shrunk to its central part, so an edge pixel or two of framing does not
#: matter), at least this share must show water; outside it (grown), at most the other share may.
MIN_WATER_OVER_BLOCK = 0.6
MAX_WATER_ELSEWHERE = 0.02
#: Shrink / growth of the projected block about its centre for the two measurements.
INNER_SCALE, OUTER_SCALE = 0.6, 1.5


def block_masks(shape, extent_m, corner_m, size_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(view, inner, outer) pixel masks: the 3D view, the block's projection shrunk and grown about its centre."""
    h, w = shape
    x0, y0, x1, y1 = VIEW_BOX
    left, top, width, height = x0 * w, y0 * h, (x1 - x0) * w, (y1 - y0) * h
    box = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * size_m + corner_m
    px = view_pixels(box, extent_m, shape)
    hull = px[_hull(px)]
    yy, xx = np.mgrid[0:h, 0:w]
    view = (xx >= left) & (xx < left + width) & (yy >= top) & (yy < top + height)
    centre = hull.mean(axis=0)
    return view, _inside(hull, centre, INNER_SCALE, xx, yy), _inside(hull, centre, OUTER_SCALE, xx, yy)


def _hull(points: np.ndarray) -> list[int]:
    """Indices of the convex hull of 2D points, counter-clockwise in pixel axes (monotone chain)."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))

    def turn(o, a, b):
        return (points[a][0] - points[o][0]) * (points[b][1] - points[o][1]) - (points[a][1] - points[o][1]) * (
            points[b][0] - points[o][0]
        )

    lower, upper = [], []
    for i in order:
        while len(lower) >= 2 and turn(lower[-2], lower[-1], i) <= 0:
            lower.pop()
        lower.append(i)
    for i in reversed(order):
        while len(upper) >= 2 and turn(upper[-2], upper[-1], i) <= 0:
            upper.pop()
        upper.append(i)
    return lower[:-1] + upper[:-1]


def _inside(hull: np.ndarray, centre: np.ndarray, scale: float, xx: np.ndarray, yy: np.ndarray) -> np.ndarray:
    poly = centre + scale * (hull - centre)
    inside = np.ones(xx.shape, bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        inside &= (b[0] - a[0]) * (yy - a[1]) - (b[1] - a[1]) * (xx - a[0]) >= 0
    return inside


def water_shares(png: bytes) -> tuple[float, float]:
    """(share of the block's inner projection showing water, share of the view outside its grown projection)."""
    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    water = water_pixels(pixels)
    extent = np.array(feed.WORLD_SIZE, float) * feed.CELL_SIZE_M
    block = feed.pool_block(POINTS)
    size = block.max(axis=0) - block.min(axis=0) + feed.POOL_SPACING_M
    view, inner, outer = block_masks(water.shape, extent, np.array(feed.POOL_CORNER_M), size)
    elsewhere = view & ~outer
    return float(water[inner].mean()), float(water[elsewhere].mean())


def water_over_block(png: bytes) -> bool:
    over, elsewhere = water_shares(png)
    return over >= MIN_WATER_OVER_BLOCK and elsewhere <= MAX_WATER_ELSEWHERE


@needs("chromium")
def test_the_web_viewer_shows_the_water_and_the_game_live(tmp_path, spawn, ros_env):
    web_port, grpc_port = free_ports(2)
    rrd = tmp_path / "browser.rrd"
    viz = start_viz(spawn, ros_env, "--web", "--web-port", str(web_port), "--grpc-port", str(grpc_port),
                    "--save", str(rrd))  # fmt: skip
    url = viewer_url(viz)
    assert f":{web_port}/" in url and f"%3A{grpc_port}%2Fproxy" in url
    assert listening_addresses(web_port) == {"127.0.0.1"}
    assert listening_addresses(grpc_port) == {"127.0.0.1"}
    source = feeder(spawn, 1, 10, "--speed", "0", "--points", str(POINTS), "--pool", "1", "--rate", str(FEED_RATE_HZ))
    wait_until(lambda: "FEEDER DONE 1" in source.proc.output(), TIMEOUT_S, "the feeder to publish")
    source.proc.stop()  # the bridge's server holds what it logged; the browser gets the CPU

    live = screenshot_when_rendered(url, tmp_path, "web_viewer_live", water_over_block, "the water over the block")
    over, elsewhere = water_shares(live)
    assert over >= MIN_WATER_OVER_BLOCK and elsewhere <= MAX_WATER_ELSEWHERE, (over, elsewhere)
    assert viz.alive()
    assert stop_viz(viz) == 0

    # The game panel's text is in the recording the viewer shows: phase, turn, whose turn, the score table.
    panel = rec_read.panel_texts(rrd)
    assert panel, "no game panel logged"
    text = panel[-1]
    assert "Building · turn 4" in text and f"**{feed.PLAYERS[2]}** to play" in text
    assert all(f"| {name} |" in text for name in feed.PLAYERS.values()), text
    assert rec_read.rows(rrd, "Mesh3D:vertex_positions", paths.SURFACE)
