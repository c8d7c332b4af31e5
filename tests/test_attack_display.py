"""An outsider with no keys cannot end a game through the display topics.

A real ``catchwater up`` (game, sim, viz bridge, two bots) plays a reduced game; during the rain this test's
own process, which signs nothing, publishes SimStats no simulation could send (a step of 2**63 once made
the bridge exit and the launcher stop the game) and particle clouds of every bad shape. The game must reach
its end with its final table, the launcher must never stop it, and the recording must hold the game to its
tally.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import viz_recording
from catchwater_msgs.msg import Scores, SimStats
from launch_support import reduced, write_params
from ros_fixtures import wait_until
from sensor_msgs.msg import PointCloud2, PointField

from catchwater_game.ops.launcher import entry_point
from catchwater_msgs_py import topics
from catchwater_msgs_py.pointcloud import to_pointcloud2
from viz import cloud_limit, paths

pytestmark = pytest.mark.cpu_heavy

RAIN_S = 8.0


def _bad_stats():

    base = dict(particles=10, step=1, sim_time=1.0, frame_ms=1.0, substeps=1, dt=1e-3, real_time_factor=1.0)
    bad = [
        {"step": 2**63},
        {"step": 2**64 - 1},
        {"sim_time": math.nan},
        {"sim_time": -5.0},
        {"frame_ms": math.inf},
        {"dt": -1.0},
        {"real_time_factor": math.nan},
        {"particles": 2**32 - 1},
    ]
    return [SimStats(**{**base, **change}) for change in bad]


def _bad_clouds():

    def cloud(points: int = 4, point_step: int = 12, data: bytes | None = None, fields=None, **kw):
        f32 = PointField.FLOAT32
        fields = fields if fields is not None else [PointField(name=n, offset=4 * i, datatype=f32, count=1)
                                                    for i, n in enumerate("xyz")]  # fmt: skip
        raw = data if data is not None else np.ones(points * 3, np.float32).tobytes()
        msg = PointCloud2(height=1, width=points, point_step=point_step, row_step=points * point_step, **kw)
        msg.header.frame_id = "world"
        msg.fields, msg.data = fields, raw
        return msg

    nan = np.full(12, np.nan, np.float32).tobytes()
    huge = np.full(12, 1e38, np.float32).tobytes()
    return [
        cloud(data=b"\x00" * 5),  # fewer bytes than the points need
        cloud(point_step=0),
        cloud(points=2**31 - 1, data=b"\x00" * 48),  # a width no data backs
        cloud(fields=[]),  # no x, y, z
        cloud(point_step=4),  # fields beyond the point
        cloud(data=nan),
        cloud(data=huge),
        cloud(is_bigendian=True),
        cloud(points=0, data=b""),
    ]


def _oversized_cloud():
    """A well-formed cloud with more points than the bridge logs (it would grow the recording by 2 MB)."""

    xyz = np.random.default_rng(1).uniform(0, 4, (cloud_limit.DEFAULT_MAX_POINTS * 3, 3)).astype(np.float32)
    return to_pointcloud2(xyz, stamp=1.0)


def _next_report(scores) -> None:
    seen = len(scores.messages)
    wait_until(lambda: len(scores.messages) > seen, 60, "the next Scores")


@pytest.mark.timeout(400)
def test_bad_sim_stats_and_clouds_from_an_outsider_do_not_end_the_game(probe, spawn, tmp_path):

    params = write_params(tmp_path / "game.yaml", reduced(rain_duration_s=RAIN_S))
    rrd = tmp_path / "game.rrd"
    argv = ["up", "--params", str(params), "--save", str(rrd), "--runs-dir", str(tmp_path / "runs")]
    argv += ["--bot", "ann:greedy", "--bot", "ben:random", "--bot-rain-after", "2"]
    scores = probe.subscribe(Scores, topics.SCORES)
    up = spawn(entry_point("catchwater", "catchwater_game.ops.cli", *argv), name="up")
    stats_out = probe.publisher(SimStats, topics.SIM_STATS)
    clouds_out = probe.publisher(PointCloud2, topics.PARTICLES)
    probe.wait_for_node("viz", timeout=90)
    probe.wait_for_subscribers(stats_out, timeout=60)
    scores.wait_for(lambda m: m.rain_time >= 2.0, 240, "the rain")
    sent, rounds, big = 0, 0, _oversized_cloud()
    while up.alive() and not any(m.rain_over for m in scores.messages):
        for msg in [*_bad_stats(), *_bad_clouds(), *([big] if rounds % 10 == 0 else [])]:
            (stats_out if isinstance(msg, SimStats) else clouds_out).publish(msg)
            sent += 1
        rounds += 1
        _next_report(scores)
    assert up.wait_exit(120) == 0, up.output()[-4000:]
    out = up.output()
    print(f"{sent} bad SimStats and clouds published during the rain")
    assert sent >= 100
    assert "viz exited" not in out and "viz was killed" not in out and "stopped the others" not in out
    assert "Final scores" in out
    assert "dropped a message on /catchwater/sim_stats" in out  # the bridge said why, and went on
    # The oversized clouds were refused, counted, and none is in the recording.
    assert re.search(r"over the cloud limits \{'points': [1-9]", out), out[-4000:]
    clouds = viz_recording.rows(rrd, "Points3D:positions", paths.PARTICLES)
    assert clouds and max(len(r.value) for r in clouds) <= cloud_limit.DEFAULT_MAX_POINTS
    times = [r.sim_time for r in viz_recording.rows(rrd, "Scalars:scalars", "/scores/**") if r.sim_time]
    assert max(times) >= RAIN_S, max(times)
