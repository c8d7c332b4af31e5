"""The ``sim`` node in its own OS process: fed World and RainControl by the test's probe node (latched, as
the game publishes them), it publishes scores with an exact ledger, particle clouds at its frame rate, and
carries on after kill -9 without its scores ever going backwards."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
import sim_worlds
from catchwater_msgs.msg import FlowState, RainControl, Scores, SimStats, World
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from ros_fixtures import python_module, signed, wait_until
from sensor_msgs.msg import PointCloud2

from catchwater_model.parts import PIPE_RADIUS
from catchwater_msgs_py import stamps, topics
from catchwater_msgs_py.pointcloud import from_pointcloud2, xyz_of
from catchwater_sim.config import MM_PER_H_IN_M_PER_S
from catchwater_sim.node import RealTimeMeter

pytestmark = pytest.mark.cpu_heavy

INTENSITY_MM_H = 200_000.0
FRAME_RATE_HZ = 30.0
#: Startup (imports, loading the cached numba kernels, discovery) and a first delivery through the pipe.
FIRST_SCORES_S = 90.0
#: How exactly the ledger in a Scores message must close (m³): float64 sums of volumes below 1 m³.
LEDGER_TOLERANCE = 1e-9


def start_sim(spawn, state_file: Path, name: str, speed: float = 1.0):
    params = {
        "speed": speed,
        # One numba thread: the test worlds hold a few hundred particles, and this machine is shared.
        "threads": 1,
        "state_file": str(state_file),
        "pipe_capacity_m3_s": 1.0,
        # The drawn bore: at this heavy rain the water then falls through a drop as a film, not a full column.
        "pipe_bore_m": 2 * PIPE_RADIUS,
        "transducer_tau_s": 0.25,
        "particle_budget": 3000,
        "frame_rate_hz": FRAME_RATE_HZ,
    }
    args = [item for key, value in params.items() for item in ("-p", f"{key}:={value}")]
    return spawn(python_module("catchwater_sim.node", "--ros-args", *args), name=name)


def feed(probe, spec, duration_s: float = 0.0, seed: int = 4, rain_revision: int = 0):
    """Publish the world and a rain of ``duration_s`` simulated seconds (0: until switched off) on world
    revision ``rain_revision`` (0: any) as the game does: latched, once."""

    world_pub = probe.publisher(World, topics.WORLD)
    rain_pub = probe.publisher(RainControl, topics.RAIN)
    world_pub.publish(signed(sim_worlds.world_msg(spec), topics.WORLD))
    rain = RainControl(
        raining=True, intensity_mm_per_h=INTENSITY_MM_H, duration_s=duration_s, seed=seed, world_revision=rain_revision
    )
    rain.header = stamps.header(12.5, frame_id="")
    rain_pub.publish(signed(rain, topics.RAIN))
    return world_pub, rain_pub


def drained(scores) -> bool:
    """The rain is over and all but 0.5 % of what fell has reached the ground (or was lost)."""
    still = scores.in_flight + scores.in_catchers + scores.in_pipes
    return scores.rain_over and scores.fallen > 0 and still < 0.005 * scores.fallen


def residual(scores) -> float:
    parts = (scores.in_flight, scores.in_catchers, scores.in_pipes, scores.delivered, scores.lost)
    return scores.fallen - math.fsum(parts)


def volume(scores, player: int) -> float:
    return next(p.volume for p in scores.players if p.player == player)


def test_a_sim_at_three_times_real_time_runs_ahead_of_the_clock_to_the_same_tally(probe, spawn, tmp_path):
    """``speed`` fast-forwards the timer only: the same rain gives the same tally, bit for bit, sooner."""
    spec = sim_worlds.catcher_over_pipe()
    scores = probe.subscribe(Scores, topics.SCORES)
    _latched = feed(probe, spec, duration_s=2.0)
    tallies, rates = {}, {}
    for speed in (3.0, 1.0):
        sim = start_sim(spawn, tmp_path / f"state-{speed:g}.json", f"sim-x{speed:g}", speed=speed)
        scores.clear()
        wall = {}

        def tallied(m, wall=wall) -> bool:
            if m.rain_time > 0 and "start" not in wall:
                wall["start"] = (time.monotonic(), m.sim_time)
            return m.rain_over

        final = scores.wait_for(tallied, FIRST_SCORES_S, f"the tally at speed {speed:g} (log: {sim.log_path})")
        started, sim_started = wall["start"]
        rates[speed] = (final.sim_time - sim_started) / (time.monotonic() - started)
        tallies[speed] = (final.rain_time, final.fallen, final.delivered, [(p.player, p.volume) for p in final.players])
        assert sim.stop() == 0, sim.output()[-2000:]
    print(f"simulated seconds per wall second: {rates}")
    assert tallies[3.0] == tallies[1.0]
    assert tallies[3.0][2] > 0, "no water delivered: the tally compares nothing"
    # Faster than the clock (asked 3x; a loaded machine gives less), and real time at speed 1.
    assert rates[3.0] > 1.3 and rates[1.0] <= 1.1, rates


def test_sim_publishes_scores_with_an_exact_ledger_and_particles_at_its_frame_rate(probe, spawn, tmp_path):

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
    assert [f.name for f in cloud.fields] == ["x", "y", "z", "speed", "stream", "order"]
    fields = from_pointcloud2(cloud)
    # Emission order among the live particles: distinct whole numbers from 0 (the oldest).
    order = np.asarray(fields["order"], np.float64)
    assert order.min() == 0 and len(np.unique(order)) == len(order) and np.all(order == np.round(order))
    xyz = xyz_of(fields)
    assert len(xyz) > 0
    extent = spec.extent_m
    assert (xyz[:, 0] >= 0).all() and (xyz[:, 0] <= extent[0]).all() and (xyz[:, 2] >= 0).all()
    assert (fields["speed"] >= 0).all() and fields["speed"].max() > 1.0


def test_a_rain_on_a_world_revision_the_sim_lacks_waits_for_it(probe, spawn, tmp_path):
    """The game publishes the World before the rain, but a busy sim may read the rain first: it must not
    rain on the older world meanwhile (the scores would depend on its timing), and must start once the
    revision arrives."""

    spec = sim_worlds.catcher_over_pipe()
    scores = probe.subscribe(Scores, topics.SCORES)
    world_pub, _rain_pub = feed(probe, spec, rain_revision=spec.revision + 1)
    sim = start_sim(spawn, tmp_path / "sim-state.json", "sim")
    # Two simulated seconds on the older world: rain that fell then would have reached the ground.
    scores.wait_for(lambda m: m.sim_time >= 2.0, FIRST_SCORES_S, f"2 s of sim time (log: {sim.log_path})")
    assert all(m.fallen == 0 for m in scores.messages), "it rained on a world revision older than the rain's"
    world_pub.publish(signed(sim_worlds.world_msg(spec, revision=spec.revision + 1), topics.WORLD))
    started = scores.wait_for(lambda m: m.fallen > 0, 30.0, f"rain once the revision arrived (log: {sim.log_path})")
    assert started.sim_time > 2.0


def test_sim_killed_during_rain_carries_on_and_its_scores_never_go_backwards(probe, spawn, tmp_path):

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

    duration_s = 3.0
    spec = sim_worlds.catcher_over_pipe()
    scores = probe.subscribe(Scores, topics.SCORES)
    feed(probe, spec, duration_s, seed=9)
    sim = start_sim(spawn, tmp_path / "sim-state.json", "sim")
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


def part_at(spec, cell) -> int:
    return next(p.id for p in spec.parts if p.cell == cell)


def test_in_real_processes_a_tee_splits_the_catch_into_equal_halves(probe, spawn, tmp_path):
    """The catcher over the tee: over the steady second of the rain each pipe under the tee's arms carries
    half the catcher's transducer flow (FlowState), and the two mirror-image zones end up with equal water
    (Scores: sky rain plus their half; all of the catch to one side would make them differ by 40 %)."""

    duration_s = 4.0
    spec = sim_worlds.tee_split()
    catcher, left, right = (part_at(spec, c) for c in ((2, 0, 2), (1, 0, 0), (3, 0, 0)))
    flows = probe.subscribe(FlowState, topics.FLOWS)
    scores = probe.subscribe(Scores, topics.SCORES)
    feed(probe, spec, duration_s, seed=5)
    sim = start_sim(spawn, tmp_path / "sim-state.json", "sim")
    final = scores.wait_for(drained, FIRST_SCORES_S + 60, f"the rain over and drained (log: {sim.log_path})")
    steady = [m for m in flows.messages if duration_s - 1.0 <= m.sim_time <= duration_s]
    assert len(steady) >= 5, f"only {len(steady)} FlowState messages in the last second of rain"

    def mean(part_id: int, field: str) -> float:
        return sum(getattr(next(p for p in m.parts if p.part_id == part_id), field) for m in steady) / len(steady)

    caught = mean(catcher, "transducer_rate")
    halves = mean(left, "inflow"), mean(right, "inflow")
    print(f"catcher {caught * 1e3:.3f} L/s; pipes under the arms {halves[0] * 1e3:.3f} and {halves[1] * 1e3:.3f} L/s")
    assert caught > 0.0
    for half in halves:
        assert half == pytest.approx(0.5 * caught, rel=0.10)
    assert volume(final, 1) == pytest.approx(volume(final, 3), rel=0.10)
    assert abs(residual(final)) < LEDGER_TOLERANCE


def test_in_real_processes_an_open_elbow_re_emits_its_flow_at_its_mouth(probe, spawn, tmp_path):
    """The catcher over an elbow opening level towards +x at (2, 0.5, 1.5), sheltered from the rain: FlowState
    shows the elbow emitting what it receives, and the clouds show water just outside its mouth moving
    slower than any raindrop (the jet leaves at ~2 m/s, rain falls at 9 m/s)."""

    spec = sim_worlds.open_elbow()
    elbow = part_at(spec, (1, 0, 1))
    mouth = (2.0, 0.5, 1.5)
    flows = probe.subscribe(FlowState, topics.FLOWS)
    clouds = probe.subscribe(PointCloud2, topics.PARTICLES)
    feed(probe, spec, seed=6)
    sim = start_sim(spawn, tmp_path / "sim-state.json", "sim")

    def emitting(m) -> bool:
        part = next((p for p in m.parts if p.part_id == elbow), None)
        return part is not None and part.inflow > 0.0 and part.emission_rate == pytest.approx(part.inflow, rel=0.2)

    flows.wait_for(emitting, FIRST_SCORES_S, f"the elbow emitting its inflow (log: {sim.log_path})")

    def jet(msg) -> bool:
        cloud = from_pointcloud2(msg)
        p = xyz_of(cloud)
        radial = [math.hypot(y - mouth[1], z - mouth[2]) for y, z in zip(p[:, 1], p[:, 2], strict=True)]
        just_out = (p[:, 0] > mouth[0]) & (p[:, 0] < mouth[0] + 0.2) & (np.array(radial) < PIPE_RADIUS)
        return bool(np.any(just_out & (cloud["speed"] < 5.0)))

    clouds.wait_for(jet, 30.0, f"a cloud with water leaving the elbow's mouth (log: {sim.log_path})")


def test_in_real_processes_no_particle_is_ever_inside_a_pipe_wall(probe, spawn, tmp_path):
    """Straight pipes in the rain (one catching it through its open top): every cloud that arrives over two
    simulated seconds of rain is checked (the stream is best effort; at least 90 % of the frames must
    arrive), none holds a particle inside a wall, while plenty of water comes near the walls."""

    spec = sim_worlds.pipes_in_the_rain()
    # Best effort as published, with room to queue: the test's own spinning must not drop clouds.
    keep_all = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.BEST_EFFORT)
    clouds = probe.subscribe(PointCloud2, topics.PARTICLES, qos=keep_all)
    scores = probe.subscribe(Scores, topics.SCORES)
    feed(probe, spec, 2.5, seed=7)
    sim = start_sim(spawn, tmp_path / "sim-state.json", "sim")
    scores.wait_for(lambda m: m.rain_over, FIRST_SCORES_S + 30, f"the rain over (log: {sim.log_path})")
    window = [m for m in clouds.messages if 0.5 <= stamps.to_seconds(m.header.stamp) <= 2.5]
    frames = {round(stamps.to_seconds(m.header.stamp) * FRAME_RATE_HZ) for m in window}
    assert len(frames) >= 0.9 * 2.0 * FRAME_RATE_HZ, f"clouds of only {len(frames)} of 60 frames arrived"
    inside = [sim_worlds.inside_a_pipe_wall(xyz_of(from_pointcloud2(m)), spec) for m in window]
    near = sum(sim_worlds.near_a_pipe_wall(xyz_of(from_pointcloud2(m)), spec) for m in window)
    assert sum(inside) == 0, f"particles inside a wall in {sum(1 for n in inside if n)} of {len(window)} frames"
    print(f"{len(window)} clouds checked, {near} particle samples within 10 cm of a pipe wall, none inside one")
    assert near > 100, "hardly any water came near a pipe wall: the check saw nothing to check"
