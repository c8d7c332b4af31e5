"""The ``sim`` node in its own OS process: fed World and RainControl by the test's probe node (latched, as
the game publishes them), it publishes scores with an exact ledger, particle clouds at its frame rate, and
carries on after kill -9 without its scores ever going backwards."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import pytest

from catchwater_msgs_py import stamps, topics
from catchwater_msgs_py.pointcloud import from_pointcloud2, xyz_of
from catchwater_msgs_py.testing import python_module, wait_until

sys.path.insert(0, str(Path(__file__).parent / "peers"))
import sim_worlds  # noqa: E402

INTENSITY_MM_H = 200_000.0
FRAME_RATE_HZ = 30.0
#: Startup (imports, loading the cached numba kernels, discovery) and a first delivery through the pipe.
FIRST_SCORES_S = 90.0
#: How exactly the ledger in a Scores message must close (m³): float64 sums of volumes below 1 m³.
LEDGER_TOLERANCE = 1e-9


def start_sim(spawn, state_file: Path, name: str):
    params = {
        # One numba thread: the test worlds hold a few hundred particles, and this machine is shared.
        "threads": 1,
        "state_file": str(state_file),
        "pipe_capacity_m3_s": 1.0,
        "transducer_tau_s": 0.25,
        "particle_budget": 3000,
        "frame_rate_hz": FRAME_RATE_HZ,
    }
    args = [item for key, value in params.items() for item in ("-p", f"{key}:={value}")]
    return spawn(python_module("catchwater_sim.node", "--ros-args", *args), name=name)


def feed(probe, spec):
    """Publish the world and the rain as the game does: latched, once."""
    from catchwater_msgs.msg import RainControl, World

    world_pub = probe.publisher(World, topics.WORLD)
    rain_pub = probe.publisher(RainControl, topics.RAIN)
    world_pub.publish(sim_worlds.world_msg(spec))
    rain = RainControl(raining=True, intensity_mm_per_h=INTENSITY_MM_H, duration_s=0.0, seed=4)
    rain.header = stamps.header(12.5, frame_id="")
    rain_pub.publish(rain)
    return world_pub, rain_pub


def residual(scores) -> float:
    parts = (scores.in_flight, scores.in_catchers, scores.in_pipes, scores.delivered, scores.lost)
    return scores.fallen - math.fsum(parts)


def volume(scores, player: int) -> float:
    return next(p.volume for p in scores.players if p.player == player)


def test_sim_publishes_scores_with_an_exact_ledger_and_particles_at_its_frame_rate(probe, spawn, tmp_path):
    from catchwater_msgs.msg import FlowState, Scores, SimStats
    from sensor_msgs.msg import PointCloud2

    spec = sim_worlds.catcher_over_pipe()
    flows = probe.subscribe(FlowState, topics.FLOWS)
    scores = probe.subscribe(Scores, topics.SCORES)
    clouds = probe.subscribe(PointCloud2, topics.PARTICLES)
    stats = probe.subscribe(SimStats, topics.SIM_STATS)
    _latched = feed(probe, spec)  # keep the publishers alive: they hold the latched samples
    sim = start_sim(spawn, tmp_path / "sim-state.json", "sim")

    first = scores.wait_for(
        lambda m: volume(m, 2) > 0, FIRST_SCORES_S, f"water piped into zone 2 (log: {sim.log_path})"
    )
    assert first.fallen > 0 and [p.player for p in first.players] == [1, 2, 3]
    assert all(abs(residual(m)) < LEDGER_TOLERANCE for m in scores.messages)
    catcher, pipe = (p.id for p in spec.parts)
    flow = flows.wait_for(lambda m: any(p.transducer_rate > 0 for p in m.parts), 10.0, "a catcher's transducer rate")
    assert flow.world_revision == spec.revision and sorted(p.part_id for p in flow.parts) == [catcher, pipe]
    assert all(0.0 <= p.fill <= 1.0 for p in flow.parts)

    # Frame rate: count clouds over a few wall seconds, against the real-time factor the node reports.
    clouds.clear()
    stats.clear()
    wall_start = time.monotonic()
    wait_until(lambda: len(clouds.messages) >= 90, 60.0, f"90 particle clouds (log: {sim.log_path})")
    got = clouds.messages
    wall = time.monotonic() - wall_start
    reported = [m.real_time_factor for m in stats.messages]
    assert reported, "no SimStats while the clouds arrived"
    rtf = sum(reported) / len(reported)
    rate = len(got) / wall
    assert rate <= FRAME_RATE_HZ * 1.05, f"{rate:.1f} clouds/s: faster than real time"
    assert rate >= 0.6 * FRAME_RATE_HZ * rtf, f"{rate:.1f} clouds/s but the node reports a real-time factor {rtf:.2f}"
    times = [stamps.to_seconds(m.header.stamp) for m in got]
    steps = [(b - a) * FRAME_RATE_HZ for a, b in zip(times, times[1:], strict=False)]
    assert all(s > 0.5 and abs(s - round(s)) < 1e-6 for s in steps), "cloud stamps are not whole frames apart"

    cloud = got[-1]
    assert cloud.header.frame_id == "world"
    assert [f.name for f in cloud.fields][:4] == ["x", "y", "z", "speed"]
    fields = from_pointcloud2(cloud)
    xyz = xyz_of(fields)
    assert len(xyz) > 0
    extent = spec.extent_m
    assert (xyz[:, 0] >= 0).all() and (xyz[:, 0] <= extent[0]).all() and (xyz[:, 2] >= 0).all()
    assert (fields["speed"] >= 0).all() and fields["speed"].max() > 1.0


def test_sim_killed_during_rain_carries_on_and_its_scores_never_go_backwards(probe, spawn, tmp_path):
    from catchwater_msgs.msg import Scores

    spec = sim_worlds.catcher_over_pipe()
    state = tmp_path / "sim-state.json"
    scores = probe.subscribe(Scores, topics.SCORES)
    _latched = feed(probe, spec)  # keep the publishers alive: they hold the latched samples
    first_sim = start_sim(spawn, state, "sim-first")
    scores.wait_for(
        lambda m: volume(m, 2) > 0 and m.sim_time > 2.0, FIRST_SCORES_S, f"2 s of rain (log: {first_sim.log_path})"
    )
    first_sim.kill()
    first_sim.wait_exit()
    before = scores.messages
    last = before[-1]

    second_sim = start_sim(spawn, state, "sim-second")
    later = scores.wait_for(
        lambda m: m.sim_time > last.sim_time + 1.0, FIRST_SCORES_S, f"scores after the restart ({second_sim.log_path})"
    )
    after = scores.messages[len(before) :]
    assert after[0].sim_time > last.sim_time, "the restarted node went back in sim time"
    assert later.fallen > last.fallen, "no rain fell after the restart"
    assert after[0].lost > last.lost, "the water in flight at the kill was not booked as lost"
    everything = scores.messages
    for a, b in zip(everything, everything[1:], strict=False):
        assert b.sim_time > a.sim_time
        assert b.fallen >= a.fallen and b.delivered >= a.delivered
        for player in (1, 2, 3):
            assert volume(b, player) >= volume(a, player), f"player {player}'s score went back at {b.sim_time} s"
    assert all(abs(residual(m)) < LEDGER_TOLERANCE for m in everything)
    assert "carrying on from sim time" in second_sim.output()


def test_a_bad_parameter_stops_the_node_with_its_name(spawn):
    sim = spawn(python_module("catchwater_sim.node", "--ros-args", "-p", "particle_budget:=0"), name="sim-bad")
    assert sim.wait_exit(60.0) == 2
    assert "particle_budget" in sim.output()


def test_the_real_time_factor_is_frame_time_over_wall_time_between_frame_starts():
    from catchwater_sim.node import RealTimeMeter

    dt = 1.0 / FRAME_RATE_HZ
    paced = RealTimeMeter(dt, window=10)
    for i in range(20):
        paced.frame_started(100.0 + i * dt)
    assert paced.factor(100.0 + 19 * dt + 0.01) == pytest.approx(1.0)
    slow = RealTimeMeter(dt, window=10)
    for i in range(20):
        slow.frame_started(5.0 + i * 2 * dt)  # each frame's work takes two frame times
    assert slow.factor(5.0 + 40 * dt) == pytest.approx(0.5)
    first = RealTimeMeter(dt)
    first.frame_started(1.0)
    assert first.factor(1.0 + 4 * dt) == pytest.approx(0.25)


def test_in_real_processes_the_catcher_delivers_the_rain_on_its_rim_to_its_zone(probe, spawn, tmp_path):
    """Rain for a fixed simulated time over the catcher world; once it has all drained, each 1 m² zone holds
    intensity × 1 m² × duration: zones 1 and 3 from the sky, zone 2 through the catcher and its pipe."""
    from catchwater_msgs.msg import RainControl, Scores, World

    from catchwater_sim.config import MM_PER_H_IN_M_PER_S

    duration_s = 3.0
    spec = sim_worlds.catcher_over_pipe()
    scores = probe.subscribe(Scores, topics.SCORES)
    world_pub = probe.publisher(World, topics.WORLD)
    rain_pub = probe.publisher(RainControl, topics.RAIN)
    world_pub.publish(sim_worlds.world_msg(spec))
    rain = RainControl(raining=True, intensity_mm_per_h=INTENSITY_MM_H, duration_s=duration_s, seed=9)
    rain.header = stamps.header(3.0, frame_id="")
    rain_pub.publish(rain)
    sim = start_sim(spawn, tmp_path / "sim-state.json", "sim")

    def drained(m) -> bool:
        still = m.in_flight + m.in_catchers + m.in_pipes
        return m.rain_over and m.fallen > 0 and still < 0.005 * m.fallen

    final = scores.wait_for(drained, FIRST_SCORES_S + 60, f"the rain over and drained (log: {sim.log_path})")
    expected = INTENSITY_MM_H * MM_PER_H_IN_M_PER_S * 1.0 * duration_s
    assert final.fallen == pytest.approx(3 * expected, rel=0.02)
    print(
        f"expected {expected * 1e3:.2f} L per zone; got "
        + ", ".join(f"zone {z}: {volume(final, z) * 1e3:.2f} L" for z in (1, 2, 3))
    )
    for zone in (1, 2, 3):
        assert volume(final, zone) == pytest.approx(expected, rel=0.10), zone
    assert abs(residual(final)) < LEDGER_TOLERANCE
