"""Can the simulation keep real time with 10 000 live particles at 30 published frames/s?

A 40-part structure on the default 8 × 8 × 6 world under heavy rain: the simulation core
(:class:`catchwater_sim.water.Water`) runs in this process and publishes what the ``sim`` node publishes
(PointCloud2 every frame; FlowState, Scores and SimStats at the status rate) over loopback DDS; a
subscriber process (this script with ``--count``) counts the clouds it receives. After a warm-up until
the live particle count reaches ``--particles``, frames run back to back for ``--seconds`` of sim time.

Reported: the real-time factor (sim seconds per wall second, running flat out; the node itself is paced
to at most 1), particles alive, wall time per frame by stage (SPH, collisions, flow network, publishing)
and the rate of clouds published and received.

    .venv/bin/python bench/bench_sim.py [--seconds 5] [--particles 10000] [--intensity 100000] [--threads 1]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numba
import numpy as np
import rclpy
from catchwater_msgs.msg import FlowState, Scores, SimStats
from sensor_msgs.msg import PointCloud2

from catchwater_model import orientation
from catchwater_model.parts import by_name
from catchwater_model.world import World, ground_zones
from catchwater_msgs_py import env, qos, stamps, topics
from catchwater_sim import messages
from catchwater_sim.config import SimConfig
from catchwater_sim.water import Water
from catchwater_sim.world_spec import from_world

FRAME_RATE_HZ = 30.0
DEFAULT_SECONDS = 5.0
DEFAULT_PARTICLES = 10_000
#: Rain (mm/h) that keeps ~10 000 drops in the air over 8 × 8 m (14 000 particles/s falling ~0.7 s).
DEFAULT_INTENSITY_MM_H = 100_000.0
#: Longest warm-up (s of sim time) while waiting for the live particle count.
WARMUP_LIMIT_S = 10.0
SUBSCRIBER_TIMEOUT_S = 30.0
#: How long the counter waits without a cloud before it stops counting (s).
DRAIN_S = 3.0
TOWER_HEIGHT = 4


def structure():
    """40 parts: six catcher towers (a catcher on four straights to the ground), a catcher over a tee whose
    arms turn down through elbows and pipes, and two level pipes high up catching nothing but splashes."""

    def facing(part, directions):
        wanted = set(directions)
        return next(
            i
            for i in range(orientation.COUNT)
            if {orientation.rotate(i, c) for c in by_name(part).connectors} == wanted
        )

    world = World((8, 8, 6))
    for i, j in [(1, 1), (1, 6), (3, 3), (4, 5), (6, 1), (6, 6)]:
        world.place("vertical_catcher", (i, j, TOWER_HEIGHT), 0, owner=1 + (i >= 4))
        for k in range(TOWER_HEIGHT):
            world.place("straight", (i, j, k), 0, owner=1 + (i >= 4))
    world.place("vertical_catcher", (3, 7, 3), 0, owner=1)
    world.place("tee", (3, 7, 2), 0, owner=1)
    world.place("elbow", (2, 7, 2), facing("elbow", [(1, 0, 0), (0, 0, -1)]), owner=1)
    world.place("elbow", (4, 7, 2), facing("elbow", [(-1, 0, 0), (0, 0, -1)]), owner=2)
    for i in (2, 4):
        for k in (1, 0):
            world.place("straight", (i, 7, k), 0, owner=1)
    along_x = facing("straight", [(1, 0, 0), (-1, 0, 0)])
    world.place("straight", (5, 3, 5), along_x, owner=2)
    world.place("straight", (6, 3, 5), along_x, owner=2)
    assert len(world.parts) == 40
    return from_world(world, ground_zones(world.size, [1, 2]))


def count(end_stamp_s: float, start_stamp_s: float) -> None:
    """Subscriber process: count clouds stamped in [start, end] sim seconds; print JSON when the last arrives."""

    env.apply()
    rclpy.init()
    node = rclpy.create_node("bench_sim_counter")
    seen = {"count": 0, "first": None, "last": None, "done": False}

    def on_cloud(msg) -> None:
        t = stamps.to_seconds(msg.header.stamp)
        if start_stamp_s <= t <= end_stamp_s:
            now = time.monotonic()
            seen["count"] += 1
            seen["first"] = seen["first"] or now
            seen["last"] = now
        if t >= end_stamp_s:
            seen["done"] = True

    subscription = node.create_subscription(PointCloud2, topics.PARTICLES, on_cloud, qos.for_topic(topics.PARTICLES))
    # READY once this side has matched the publisher too: the stream is best effort, so a cloud sent
    # before that is lost, and a short window could be lost whole.
    deadline = time.monotonic() + SUBSCRIBER_TIMEOUT_S
    while subscription.get_publisher_count() < 1 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    print("READY", flush=True)
    quiet_since = time.monotonic()
    heard = 0
    # Until the window's last cloud, or DRAIN_S without any cloud once counting began (it may be dropped),
    # or SUBSCRIBER_TIMEOUT_S without any at all (a short window can be lost whole while DDS matches).
    while not seen["done"]:
        rclpy.spin_once(node, timeout_sec=0.1)
        if seen["count"] != heard:
            heard, quiet_since = seen["count"], time.monotonic()
        elif time.monotonic() - quiet_since > (DRAIN_S if heard else SUBSCRIBER_TIMEOUT_S):
            break
    span = (seen["last"] - seen["first"]) if seen["count"] > 1 else 0.0
    print(json.dumps({"received": seen["count"], "wall_s": span}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def run(seconds: float, particles: int, intensity: float, threads: int, free_flight: bool = True) -> None:

    if threads:
        numba.set_num_threads(threads)
    config = SimConfig(rain_intensity_mm_h=intensity, particle_budget=int(particles * 1.3), frame_rate_hz=FRAME_RATE_HZ)
    world = structure()
    clock = time.perf_counter()
    water = Water(config, world)
    water.fluid.free_flight = free_flight
    water.set_rain(True)
    setup_s = time.perf_counter() - clock

    env.apply()
    rclpy.init()
    node = rclpy.create_node("bench_sim")
    pubs = {
        name: node.create_publisher(kind, name, qos.for_topic(name))
        for name, kind in [
            (topics.PARTICLES, PointCloud2),
            (topics.FLOWS, FlowState),
            (topics.SCORES, Scores),
            (topics.SIM_STATS, SimStats),
        ]
    }
    status_every = round(FRAME_RATE_HZ / config.status_rate_hz)

    def frame():
        report = water.step_frame()
        clock = time.perf_counter()
        streams, order = water.stream_tags()
        cloud = messages.particles(
            np.asarray(water.positions, np.float32), water.speeds, streams, order, report.sim_time
        )
        pubs[topics.PARTICLES].publish(cloud)
        if report.frame % status_every == 0:
            pubs[topics.SCORES].publish(messages.scores(water.scores()))
            pubs[topics.FLOWS].publish(messages.flow_state(water.last_flow, world.revision, report.sim_time))
            pubs[topics.SIM_STATS].publish(messages.sim_stats(report, 0.0, 0.0, 0.0))
        return report, 1e3 * (time.perf_counter() - clock)

    clock = time.perf_counter()
    while water.fluid.count < particles and water.sim_time < WARMUP_LIMIT_S:
        frame()
    warmup_wall = time.perf_counter() - clock
    warmup_sim = water.sim_time
    frames = round(seconds * FRAME_RATE_HZ)
    start_stamp = water.sim_time + 1.0 / FRAME_RATE_HZ
    end_stamp = water.sim_time + frames / FRAME_RATE_HZ
    counter = subprocess.Popen(
        [sys.executable, __file__, "--count", f"{start_stamp!r}", f"{end_stamp!r}"],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert counter.stdout is not None and counter.stdout.readline().strip() == "READY"
    deadline = time.monotonic() + SUBSCRIBER_TIMEOUT_S
    while pubs[topics.PARTICLES].get_subscription_count() < 1:
        if time.monotonic() > deadline:
            raise SystemExit("the counter never subscribed to the particles")
        rclpy.spin_once(node, timeout_sec=0.05)

    rows = []
    clock = time.perf_counter()
    for _ in range(frames):
        report, publish_ms = frame()
        rows.append(
            (report.sph_ms, report.collision_ms, report.flow_ms, publish_ms, report.alive, report.substeps, report.free)
        )
    wall = time.perf_counter() - clock
    try:
        result = json.loads(counter.communicate(timeout=2 * SUBSCRIBER_TIMEOUT_S)[0].strip().splitlines()[-1])
    except subprocess.TimeoutExpired:
        counter.kill()
        counter.communicate()
        result = {"received": 0, "wall_s": 0.0}
    node.destroy_node()
    rclpy.try_shutdown()

    data = np.array(rows)
    sph, collide, flow, publish = (data[:, i].mean() for i in range(4))
    alive = data[:, 4]
    frame_ms = 1e3 * wall / frames
    print(
        f"machine: {numba.get_num_threads()} numba threads; load average now {open('/proc/loadavg').read().split()[0]}"
    )
    print(f"setup {setup_s:.2f} s, warm-up {warmup_sim:.2f} s sim in {warmup_wall:.1f} s wall")
    print(
        f"particles alive: mean {alive.mean():.0f}, min {alive.min():.0f}, max {alive.max():.0f}; substeps {data[:, 5].mean():.1f}; in free flight {data[:, 6].mean():.0f}"
    )
    print(
        f"real-time factor (flat out): {seconds / wall:.2f}  ({frame_ms:.1f} ms per frame, budget {1e3 / FRAME_RATE_HZ:.1f} ms)"
    )
    print(
        f"per frame: sph {sph:.1f} ms, collisions {collide:.1f} ms, flow network {flow:.2f} ms, publishing {publish:.2f} ms"
    )
    received, span = result["received"], result["wall_s"]
    rate = (received - 1) / span if span > 0 else 0.0
    print(
        f"clouds: published {frames}, received {received} ({100 * received / frames:.0f} %), at {rate:.1f} Hz over DDS"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=DEFAULT_SECONDS, help="sim seconds measured")
    parser.add_argument("--particles", type=int, default=DEFAULT_PARTICLES, help="live particles to reach first")
    parser.add_argument("--intensity", type=float, default=DEFAULT_INTENSITY_MM_H, help="rain, mm/h")
    parser.add_argument(
        "--threads", type=int, default=SimConfig().threads, help="numba threads (0: one per core; default: the node's)"
    )
    parser.add_argument("--no-free-flight", action="store_true", help="every particle through every SPH pass")
    parser.add_argument("--count", nargs=2, type=float, metavar=("START", "END"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.count:
        count(args.count[1], args.count[0])
    else:
        run(args.seconds, args.particles, args.intensity, args.threads, not args.no_free_flight)


if __name__ == "__main__":
    main()
