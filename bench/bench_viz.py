"""Throughput of the viz bridge: can it log 20 000-particle frames at 30 Hz as they arrive, and the surface?

First the water surface alone (:func:`viz.surface.reconstruct`, in this process):
wall and CPU time per reconstruction at 1 000 and 10 000 particles, a ``--pool``
share of them standing as a block on the simulation's lattice and the rest
scattered as spray. Then the bridge: a publisher process (this script with
``--publish``) sends PointCloud2 frames (x, y, z, speed) of the same make-up
at the target rate over loopback DDS; the bridge runs in this process,
recording to an .rrd in a temporary folder. Reported: frames published /
received / logged, the rate achieved, surfaces logged and their rate, the
bridge's CPU time per frame (all threads of this process: the ROS callback,
the surface thread and Rerun's batching and file writing; the main thread
only waits), and the recording's growth per minute.

    .venv/bin/python bench/bench_viz.py [--points 20000] [--rate 30] [--seconds 10] [--pool 0.5] [--no-surface]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import PointCloud2

from catchwater_msgs_py import env, qos, topics
from catchwater_msgs_py.pointcloud import to_pointcloud2
from viz.node import VizNode
from viz.surface import reconstruct

DEFAULT_POINTS = 20_000
#: Share of each frame's particles standing as a block of water (the rest is spray).
DEFAULT_POOL = 0.5
#: Particle counts of the reconstruction-alone figures, and how many reconstructions each.
SURFACE_SIZES = (1_000, 10_000)
SURFACE_REPEATS = 10
#: The simulation's particle spacing, m (the pool's lattice).
SPACING_M = 0.05
DEFAULT_RATE_HZ = 30.0
DEFAULT_SECONDS = 10.0
#: Frame-to-frame budget share the bridge may use and still be said to keep up.
KEEP_UP_CPU_SHARE = 0.5
#: Received share of published frames that counts as keeping up (best-effort transport).
KEEP_UP_RECEIVED = 0.95
#: How long after the last frame the bridge gets to drain, seconds.
DRAIN_S = 2.0
SUBSCRIBER_TIMEOUT_S = 30.0
WORLD_EXTENT_M = np.array([8.0, 8.0, 6.0], np.float32)


def cloud(rng, points: int, pool: float) -> np.ndarray:
    """``points`` positions in the world: a ``pool`` share on the lattice as one block, the rest scattered."""
    xyz = rng.random((points, 3), dtype=np.float32) * WORLD_EXTENT_M
    pooled = int(round(pool * points))
    side = int(np.ceil(np.cbrt(max(pooled, 1))))
    g = (np.arange(side) + 0.5) * SPACING_M
    z, y, x = np.meshgrid(g, g, g, indexing="ij")
    xyz[:pooled] = np.stack([x, y, z], axis=-1).reshape(-1, 3)[:pooled] + WORLD_EXTENT_M * [0.4, 0.4, 0.0]
    return xyz


def bench_surface(pool: float) -> None:

    rng = np.random.default_rng(1)
    for points in SURFACE_SIZES:
        xyz = cloud(rng, points, pool)
        reconstruct(xyz)  # warm: the library's thread pool and first allocations
        wall, cpu = [], []
        for _ in range(SURFACE_REPEATS):
            w0, c0 = time.perf_counter(), time.process_time()
            found = reconstruct(xyz)
            wall.append(time.perf_counter() - w0)
            cpu.append(time.process_time() - c0)
        print(
            f"surface {points:>6} particles  wall median {1e3 * np.median(wall):6.1f} ms "
            f"(max {1e3 * max(wall):6.1f}), CPU median {1e3 * np.median(cpu):6.1f} ms; "
            f"{len(found.mesh.vertices)} vertices, {len(found.mesh.triangles)} triangles, {len(found.spray)} spray"
        )


def publish(points: int, rate: float, frames: int, pool: float) -> None:

    env.apply()
    rclpy.init()
    node = rclpy.create_node("bench_viz_publisher")
    pub = node.create_publisher(PointCloud2, topics.PARTICLES, qos.for_topic(topics.PARTICLES))
    deadline = time.monotonic() + SUBSCRIBER_TIMEOUT_S
    while pub.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            raise SystemExit("no bridge subscribed to the particles")
        rclpy.spin_once(node, timeout_sec=0.05)
    rng = np.random.default_rng(0)
    clouds = [to_pointcloud2(cloud(rng, points, pool), {"speed": rng.random(points) * 9}) for _ in range(8)]
    period = 1.0 / rate
    start = time.monotonic()
    for k in range(frames):
        frame = clouds[k % len(clouds)]
        frame.header.stamp.sec, frame.header.stamp.nanosec = divmod(round(k * period * 1e9), 1_000_000_000)
        pub.publish(frame)
        time.sleep(max(0.0, start + (k + 1) * period - time.monotonic()))  # pacing the stream, not synchronising
    print(f"published {frames}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def bench(points: int, rate: float, seconds: float, pool: float, surface: bool) -> None:

    frames = round(rate * seconds)
    env.apply()
    out = Path(tempfile.mkdtemp(prefix="bench-viz-"))
    os.environ.setdefault("ROS_LOG_DIR", str(out / "ros_log"))
    context = rclpy.Context()
    rclpy.init(context=context)
    overrides = [Parameter("save", value=str(out / "bench.rrd")), Parameter("surface", value=surface)]
    node = VizNode(context=context, parameter_overrides=overrides)
    spin = SingleThreadedExecutor(context=context)
    spin.add_node(node)
    spinner = threading.Thread(target=spin.spin, daemon=True)
    spinner.start()

    publisher = subprocess.Popen([sys.executable, __file__, "--publish", "--points", str(points), "--rate", str(rate),
                                  "--frames", str(frames), "--pool", str(pool)], stdout=subprocess.PIPE,
                                 text=True)  # fmt: skip
    while node.frames_received == 0 and publisher.poll() is None:
        time.sleep(0.01)
    cpu0, wall0, got0 = time.process_time(), time.monotonic(), node.frames_received
    publisher.wait()
    time.sleep(DRAIN_S)  # frames still in flight when the publisher exits
    received = node.frames_received
    node.outputs.close()  # flush: the file writing counts too
    cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0 - DRAIN_S
    logged = node.scene.frames_logged
    surfaces, skipped = node.scene.surfaces_logged, node.surfaces_skipped
    size = (out / "bench.rrd").stat().st_size
    spin.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    shutil.rmtree(out, ignore_errors=True)

    measured = max(1, received - got0)  # frames after the first, over the same window as the CPU time
    per_frame_ms = 1e3 * cpu / measured
    budget_ms = 1e3 / rate
    keeps_up = received >= KEEP_UP_RECEIVED * frames and per_frame_ms <= KEEP_UP_CPU_SHARE * budget_ms
    print(f"points per frame      {points}")
    print(f"frames published      {frames} at {rate:g} Hz")
    print(f"frames received       {received} ({received / frames:.1%})")
    print(f"frames logged         {logged}")
    print(f"rate logged           {measured / max(wall, 1e-9):.1f} Hz")
    print(
        f"bridge CPU per frame  {per_frame_ms:.2f} ms ({per_frame_ms / budget_ms:.0%} of the {budget_ms:.1f} ms budget)"
    )
    if surface:
        print(f"surfaces logged       {surfaces} ({surfaces / max(wall, 1e-9):.1f} Hz), {skipped} frames skipped")
    print(f"recording             {size / 1e6:.1f} MB ({size / max(1, logged) / 1e3:.0f} kB per frame)")
    print(f"recording growth      {60 * size / 1e6 / max(wall, 1e-9):.0f} MB per minute")
    print(f"keeps up              {'yes' if keeps_up else 'NO'}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--points", type=int, default=DEFAULT_POINTS)
    p.add_argument("--rate", type=float, default=DEFAULT_RATE_HZ, help="frames per second")
    p.add_argument("--seconds", type=float, default=DEFAULT_SECONDS)
    p.add_argument("--pool", type=float, default=DEFAULT_POOL, help="share of the particles standing as a block")
    p.add_argument("--no-surface", action="store_true", help="the bridge without the water surface")
    p.add_argument("--publish", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--frames", type=int, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.publish:
        publish(args.points, args.rate, args.frames, args.pool)
        return
    if not args.no_surface:
        bench_surface(args.pool)
    bench(args.points, args.rate, args.seconds, args.pool, not args.no_surface)


if __name__ == "__main__":
    main()
