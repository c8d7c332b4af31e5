"""A jet seen in a real game: a catcher's pipe ends 3 m above the ground, and the recording shows its stream.

The game node, the sim node, the viz bridge and two scripted players each run in their own process over
real DDS, at the game's default rain. V places a vertical catcher at (1, 1, 4) on a straight at (1, 1, 3),
whose open lower end is 3 m above V's ground; T places one straight on its own ground and calls the rain.
Read back from the bridge's .rrd: from the first stream at that mouth on, nearly every logged rain frame
holds connected stream geometry (joints sharing their ends) from the mouth down over at least half the
drop, in the mouth's column. Then the recording in the web viewer (headless chromium): the stream's
column shows unbroken water from the mouth down, empty columns only broken bits (rain streaks), and the
rain elsewhere is streaks, not dots.
"""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import viz_recording as rec_read
from browser_support import listening_addresses, screenshot_when_rendered, view_pixels, viewer_url, water_pixels
from catchwater_msgs.msg import GameState, Scores
from launch_support import free_ports
from machine import needs
from PIL import Image
from players_support import start_game
from ros_fixtures import python_module, wait_until
from viz_support import TIMEOUT_S, start_viz, stop_viz

from catchwater_msgs_py import topics
from viz import paths
from viz.blueprint import camera

pytestmark = pytest.mark.cpu_heavy

PLAYER = str(Path(__file__).parent / "peers" / "scripted_player.py")
SIZE = (4, 4, 5)
MOUTH = np.array([1.5, 1.5, 3.0])  # the straight's open lower end, m (1 m cells)
#: The recording is stopped at this rain time; the rain goes on far longer, so that however late the test hears
#: the time (a loaded machine), the recording's end is still in the rain.
RECORD_S = 6.0
RAIN_S = 60.0
BUILD_S = 120.0
RAIN_WALL_S = 300.0
#: Of the rain frames logged after the first stream at the mouth, at least this share show it.
MIN_FRAMES_WITH_STREAM = 0.9
#: A frame shows the stream when one connected piece of it starts this close below the mouth and reaches
#: down at least half the drop, within this far of the mouth's vertical line (the jet's wander), m.
NEAR_MOUTH_M = 0.5
MIN_SPAN_M = 1.5
COLUMN_M = 0.4
#: In the screenshot, down a column from just under the mouth to 1 m above the ground: the jet's column shows
#: water without a break over at least this share of it; columns with nothing over them (none in line with the
#: jet in the view) show unbroken water over at most that share, in the median (a rain streak is short).
MIN_STREAM_RUN = 0.8
MAX_EMPTY_RUN = 0.4
EMPTY_COLUMNS = ([2.5, 0.5], [2.5, 2.5], [2.5, 3.5], [3.5, 0.5], [3.5, 2.5], [0.5, 3.0])
#: Points sampled down a column, and how far across (px) from each a water pixel may be (the jet wanders).
COLUMN_SAMPLES = 40
ACROSS_PX = 4
#: The rain elsewhere in the view: its blue runs at least this many times as long down as across (streaks).
MIN_STREAK_ASPECT = 2.0
#: Water pixels away from the jet once the viewer has drawn the rain (about 9 000 at 1280 × 720; 1 200 before,
#: from the parts' and zones' shading).
MIN_RAIN_PIXELS = 3000


def pieces(joints: np.ndarray) -> list[np.ndarray]:
    """The connected pieces of a frame's joints (2-point strips sharing an end), each as its points."""
    ends = joints.reshape(-1, 3)
    _, point = np.unique(ends.round(6), axis=0, return_inverse=True)
    point = point.reshape(-1, 2)
    parent = np.arange(point.max() + 1)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in point:
        parent[root(a)] = root(b)
    roots = np.array([root(i) for i in point[:, 0]])
    return [joints[roots == r].reshape(-1, 3) for r in np.unique(roots)]


def shows_the_stream(joints: np.ndarray) -> bool:
    for piece in pieces(joints) if len(joints) else []:
        in_column = np.all(np.linalg.norm(piece[:, :2] - MOUTH[:2], axis=1) <= COLUMN_M)
        top, bottom = piece[:, 2].max(), piece[:, 2].min()
        if in_column and MOUTH[2] - NEAR_MOUTH_M <= top <= MOUTH[2] + 0.1 and top - bottom >= MIN_SPAN_M:
            return True
    return False


def column_run(water: np.ndarray, xy) -> float:
    """The longest unbroken stretch of water down the column over ``xy`` (a share of its samples): each sample
    has a water pixel within ACROSS_PX across and 1 px up or down."""
    heights = np.linspace(MOUTH[2] - 0.2, 1.0, COLUMN_SAMPLES)
    column = np.column_stack([np.repeat([xy], COLUMN_SAMPLES, axis=0), heights])
    px = np.rint(view_pixels(column, SIZE, water.shape)).astype(int)
    longest = run = 0
    for x, y in px:
        run = run + 1 if water[y - 1 : y + 2, x - ACROSS_PX : x + ACROSS_PX + 1].any() else 0
        longest = max(longest, run)
    return longest / COLUMN_SAMPLES


def run_lengths(mask: np.ndarray) -> np.ndarray:
    """Lengths of the runs of True along each row of ``mask``."""
    padded = np.pad(mask.astype(np.int8), ((0, 0), (1, 1)))
    edges = np.diff(padded, axis=1)
    return np.flatnonzero(edges.ravel() == -1) - np.flatnonzero(edges.ravel() == 1)


def away_from_the_jet(water: np.ndarray) -> np.ndarray:
    """The water pixels outside an 80 px band around the jet's column."""
    away = water.copy()
    x = int(view_pixels(np.array([[*MOUTH[:2], 1.5]]), SIZE, water.shape)[0, 0])
    away[:, max(x - 40, 0) : x + 40] = False
    return away


def streak_aspect(water: np.ndarray) -> float:
    """How much longer the water's blue runs down than across, away from the stream (median run lengths)."""
    away = away_from_the_jet(water)
    down, across = run_lengths(away.T), run_lengths(away)
    return float(np.median(down) / np.median(across)) if len(down) and len(across) else 0.0


def pixels_of(png: bytes) -> np.ndarray:
    return water_pixels(np.asarray(Image.open(io.BytesIO(png)).convert("RGB")))


def shows_the_jet_in_the_rain(png: bytes) -> bool:
    """The viewer has drawn the jet and the rain around it: a viewer still reading the file draws the jet's
    strips before the rain's (seen on a loaded machine: the jet, 18 s latency, and no rain yet)."""
    water = pixels_of(png)
    return column_run(water, MOUTH[:2]) >= MIN_STREAM_RUN and away_from_the_jet(water).sum() >= MIN_RAIN_PIXELS


@needs("chromium")
@pytest.mark.timeout(BUILD_S * 2 + RAIN_WALL_S + 240)
def test_a_jet_from_a_mouth_3_m_up_is_drawn_as_one_stream_down_to_the_ground(probe, spawn, tmp_path, ros_env):
    rrd = tmp_path / "stream.rrd"
    viz = start_viz(spawn, ros_env, "--save", str(rrd))
    scores = probe.subscribe(Scores, topics.SCORES)
    state = probe.subscribe(GameState, topics.GAME_STATE)
    game = start_game(spawn, tmp_path, size=list(SIZE), rain_duration_s=RAIN_S, score_wait_s=RAIN_WALL_S)
    sim = spawn(python_module("catchwater_sim.node", "--ros-args", "-p", "threads:=1"), name="sim")
    keys = str(tmp_path / "keys")
    env = {**ros_env, "CATCHWATER_JOIN_TIMEOUT": str(BUILD_S)}
    v_plan = [["vertical_catcher", [1, 1, 4], 0], ["straight", [1, 1, 3], 0]]
    t_plan = [["straight", [3, 3, 0], 0]]
    victim = spawn([sys.executable, PLAYER, "v", keys, json.dumps(v_plan)], name="v", env=env)
    state.wait_for(lambda s: any(p.name == "v" for p in s.players), BUILD_S, "V seated first (zone x 0-2)")
    thief = spawn([sys.executable, PLAYER, "t", keys, json.dumps(t_plan), "3"], name="t", env=env)
    assert victim.wait_exit(BUILD_S) == 0, victim.output()
    assert thief.wait_exit(BUILD_S) == 0, thief.output()
    what = f"the rain over (sim log: {sim.log_path}, game log: {game.log_path})"
    over = scores.wait_for(lambda m: m.rain_time >= RECORD_S, RAIN_WALL_S, what)
    assert stop_viz(viz) == 0, viz.log_path.read_text()
    sim.stop()  # its rain goes on: the browser below needs the CPU
    game.stop()

    # One layout, framed on this world: a viewer opening the file cannot take another.
    ((eye, target),) = rec_read.blueprint_eyes(rrd)
    np.testing.assert_allclose(eye, camera(np.array(SIZE, float))[0], rtol=1e-5)

    frames = [
        (r.sim_time, np.array(r.value, np.float64).reshape(-1, 2, 3))
        for r in rec_read.rows(rrd, "LineStrips3D:strips", paths.STREAMS)
        if r.sim_time is not None
    ]
    frames.sort(key=lambda f: f[0])
    seen = [t for t, joints in frames if shows_the_stream(joints)]
    assert seen, f"no stream at the mouth in {len(frames)} logged frames"
    window = [(t, j) for t, j in frames if seen[0] <= t <= over.sim_time]
    share = sum(shows_the_stream(j) for _, j in window) / len(window)
    print(
        f"stream shown in {share:.0%} of {len(window)} rain frames from {seen[0]:.2f} s (first frame {frames[0][0]:.2f} s)"
    )
    assert len(window) >= 30, f"only {len(window)} frames logged in the rain after the first stream"
    assert share >= MIN_FRAMES_WITH_STREAM, f"the stream shows in only {share:.0%} of {len(window)} rain frames"

    # In the web viewer, at the recording's end: still in the rain.
    web_port, grpc_port = free_ports(2)
    view = spawn(python_module("viz", "view", str(rrd), "--web", "--web-port", str(web_port),
                               "--grpc-port", str(grpc_port)), name="view")  # fmt: skip
    url = viewer_url(view)
    wait_until(lambda: listening_addresses(grpc_port) and listening_addresses(web_port), TIMEOUT_S, "view's servers")
    assert listening_addresses(web_port) | listening_addresses(grpc_port) == {"127.0.0.1"}
    png = screenshot_when_rendered(
        url, tmp_path, "stream_game", shows_the_jet_in_the_rain, "the jet down its column in the rain"
    )
    water = pixels_of(png)
    jet = column_run(water, MOUTH[:2])
    empty = float(np.median([column_run(water, xy) for xy in EMPTY_COLUMNS]))
    aspect = streak_aspect(water)
    print(f"screenshot: unbroken water down the jet's column {jet:.0%}, down an empty one {empty:.0%} (median); "
          f"the rain's blue {aspect:.1f} times as long down as across")  # fmt: skip
    assert jet >= MIN_STREAM_RUN and empty <= MAX_EMPTY_RUN, (jet, empty)
    assert aspect >= MIN_STREAK_ASPECT, f"the rain's blue runs only {aspect:.1f} times as long down as across"
