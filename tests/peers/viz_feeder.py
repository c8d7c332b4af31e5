"""A scripted stand-in for the game and the simulation, publishing what the viz bridge subscribes to.

Run as its own OS process: ``viz_feeder.py --epoch E [--frames N] [--rate HZ] [--points P] [--speed S]
[--pool F] [--go FILE]``. It waits until the bridge is subscribed, publishes one
deterministic *epoch* of game state (World, GameState, Cursors, CommandResult
rejections) and simulation output (particle frames, FlowState, Scores,
SimStats), prints ``FEEDER DONE <epoch>`` after ``--frames`` frames with
scores, and goes on publishing particle frames (no more scores) until killed,
so a test can wait for as many best-effort frames as it needs. With ``--go``, it prints ``FEEDER READY`` after the state and
repeats cursors and flows until the test creates FILE (once the bridge has
drawn the state), so the particle frames meet a bridge that is not busy
building its first meshes: best-effort frames are then rarely dropped.

Everything it publishes is a pure function of the epoch and frame index
(:func:`world_parts`, :func:`frame_count`, :func:`frame_cloud`,
:func:`score_values`, :data:`REJECTIONS`), so the tests import this module
to know what the recording must hold. Epoch 2 plays a restarted game server
and simulation: one part undone, two added, more frames later in sim time.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from catchwater_msgs.msg import (
    CommandResult,
    Cursor,
    Cursors,
    FlowState,
    GameState,
    Link,
    Part,
    PartFlow,
    Player,
    PlayerScore,
    Scores,
    SimStats,
    World,
    Zone,
)
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import PointCloud2

from catchwater_model import orientation
from catchwater_msgs_py import env, qos, topics
from catchwater_msgs_py.convert import quaternion_msg
from catchwater_msgs_py.pointcloud import to_pointcloud2
from catchwater_msgs_py.stamps import header
from catchwater_trust import signing

PLAYERS = {1: "ada", 2: "bo"}
WORLD_SIZE = (8, 8, 6)
CELL_SIZE_M = 1.0
#: (part id, type code, cell, orientation, owner) of epoch 1.
_EPOCH1_PARTS = [
    (1, 6, (1, 1, 3), 0, 1),  # vertical catcher
    (2, 1, (1, 1, 2), 0, 1),  # straight
    (3, 2, (5, 5, 2), 4, 2),  # elbow
    (4, 4, (5, 4, 1), 0, 2),  # cross
    (5, 7, (3, 6, 4), 9, 1),  # horizontal catcher
]
_EPOCH2_ADDED = [(6, 3, (2, 2, 1), 0, 2), (7, 5, (6, 2, 1), 0, 1)]
#: Part undone between epoch 1 and 2.
EPOCH2_REMOVED = 2
#: (player, kind, code, reason) of the rejected commands of each epoch (PlayerCommand / CommandResult codes).
REJECTIONS = {
    1: [
        (1, 5, 5, "cell (1, 1, 2) is occupied by part #2"),
        (2, 2, 6, "cell (8, 4, 1) is outside the 8×8×6 world"),
        (2, 5, 3, "it is ada's turn, not bo's"),
    ],
    2: [(1, 7, 8, "orientation 31 is not one of the 24 grid rotations")],
}
#: Simulation time of an epoch's first frame, s; frames follow every FRAME_DT_S.
EPOCH_START_S = {1: 0.0, 2: 100.0}
FRAME_DT_S = 1.0 / 30.0
#: Scores are published every this many frames.
SCORE_EVERY = 5
#: Fill level (0..1) of parts, published in FlowState.
FILL = {1: 0.5, 3: 0.2, 4: 1.0}
#: The part ada's (legal) ghost would link to, per epoch.
CURSOR_LINKED_PART = {1: 2, 2: 6}
SUBSCRIBER_TIMEOUT_S = 30.0
#: Period of the repeated cursor and flow messages while holding for the go file, s.
HOLD_PERIOD_S = 0.1
#: Longest wait for the go file (longer than the tests' own deadlines, so they report the failure), s.
HOLD_TIMEOUT_S = 120.0


def world_parts(epoch: int) -> list[tuple]:
    parts = list(_EPOCH1_PARTS)
    if epoch >= 2:
        parts = [p for p in parts if p[0] != EPOCH2_REMOVED] + _EPOCH2_ADDED
    return parts


def frame_count(epoch: int, k: int, points: int) -> int:
    """Points in frame k: distinct for every frame of every epoch, so a frame is identified by its size."""
    return points + 7 * k + 1000 * (epoch - 1)


def frame_time(epoch: int, k: int) -> float:
    return EPOCH_START_S[epoch] + k * FRAME_DT_S


#: Particle spacing of the pool (``--pool``), m: the simulation's lattice.
POOL_SPACING_M = 0.05
#: Where the pool's lattice block starts, m (on the ground, mid-way across, clear of the feeder's parts).
POOL_CORNER_M = (2.5, 5.0, 0.0)


def pool_block(count: int) -> np.ndarray:
    """``count`` particles on the lattice filling a cube from :data:`POOL_CORNER_M` layer by layer: standing water."""
    side = int(np.ceil(np.cbrt(count)))
    g = (np.arange(side) + 0.5) * POOL_SPACING_M
    z, y, x = np.meshgrid(g, g, g, indexing="ij")  # x fastest, z slowest: a partial last layer lies on top
    lattice = np.stack([x, y, z], axis=-1).reshape(-1, 3)[:count]
    return (lattice + np.array(POOL_CORNER_M)).astype(np.float32)


def frame_cloud(
    epoch: int, k: int, points: int, speed: float | None, pool: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """(xyz (N, 3) float32 inside the world, speed (N,) float32 m/s) of frame k; a ``pool`` fraction of them
    stands as a block of water, the rest is scattered through the world (spray)."""
    rng = np.random.default_rng(1000 * epoch + k)
    n = frame_count(epoch, k, points)
    xyz = (rng.random((n, 3), dtype=np.float32) * np.array(WORLD_SIZE, np.float32) * np.float32(CELL_SIZE_M)).astype(
        np.float32
    )
    pooled = int(round(pool * n))
    xyz[:pooled] = pool_block(pooled)
    speeds = np.full(n, speed, np.float32) if speed is not None else rng.random(n, dtype=np.float32) * 9
    return xyz, speeds


def score_values(epoch: int, k: int, player: int) -> tuple[float, float]:
    """(volume, fair share) in m³ of ``player`` at frame k (published when k % SCORE_EVERY == 0)."""
    return 0.01 * k * player + epoch, 0.005 * k + 0.1 * player * epoch


def _messages(epoch: int):
    world = World(header=header(0.0), revision=10 * epoch, size=list(WORLD_SIZE), cell_size=CELL_SIZE_M)
    world.parts = [
        Part(
            id=pid,
            type=code,
            cell=list(cell),
            orientation=o,
            rotation=quaternion_msg(orientation.quaternion(o)),
            owner=owner,
        )
        for pid, code, cell, o, owner in world_parts(epoch)
    ]
    half = WORLD_SIZE[0] // 2
    world.zones = [
        Zone(owner=1, min_cell=[0, 0], max_cell=[half, WORLD_SIZE[1]]),
        Zone(owner=2, min_cell=[half, 0], max_cell=[WORLD_SIZE[0], WORLD_SIZE[1]]),
    ]
    state = GameState(header=header(0.0), phase=GameState.PHASE_RAINING if epoch >= 2 else GameState.PHASE_BUILDING)
    state.players = [Player(id=pid, name=name, seat=pid - 1, active=True) for pid, name in PLAYERS.items()]
    state.seat_order = list(PLAYERS)
    state.current_player = 1 + epoch % 2
    state.turn = 4 * epoch
    state.raining = epoch >= 2
    state.world_revision = world.revision
    return world, state


def _cursors(epoch: int):
    legal = Cursor(player=1, part_type=1, cell=[1, 1, 1], orientation=0, legal=True)
    legal.links = [Link(part_a=0, connector_a=0, part_b=CURSOR_LINKED_PART[epoch], connector_b=1)]
    illegal = Cursor(player=2, part_type=2, cell=[5, 5, 2], orientation=0, legal=False, reason="cell is occupied")
    return Cursors(cursors=[legal, illegal])


def _wait_for_subscribers(publishers, node) -> None:
    deadline = time.monotonic() + SUBSCRIBER_TIMEOUT_S
    while any(p.get_subscription_count() < 1 for p in publishers):
        if time.monotonic() > deadline:
            missing = [p.topic_name for p in publishers if p.get_subscription_count() < 1]
            raise SystemExit(f"viz_feeder: no subscriber on {missing} after {SUBSCRIBER_TIMEOUT_S} s")
        rclpy.spin_once(node, timeout_sec=0.05)


def _flows(epoch: int, revision: int, t: float) -> FlowState:
    flows = FlowState(header=header(t), world_revision=revision, sim_time=t)
    flows.parts = [PartFlow(part_id=pid, fill=f) for pid, f in FILL.items()]
    return flows


def _hold(node, go: Path, repeat) -> None:
    """Repeat the state streams (as the game and simulation do) until the test creates ``go``."""
    deadline = time.monotonic() + HOLD_TIMEOUT_S
    while not go.exists():
        if time.monotonic() > deadline:
            raise SystemExit(f"viz_feeder: {go} did not appear within {HOLD_TIMEOUT_S} s")
        repeat()
        rclpy.spin_once(node, timeout_sec=HOLD_PERIOD_S)


def run(node, args) -> None:
    signers = {role: signing.Signer(role) for role in signing.ROLES}

    class Signed:
        """A publisher that signs as the game or the sim does (the feeder plays both)."""

        def __init__(self, msg_type, topic):
            self.topic, self.inner = topic, node.create_publisher(msg_type, topic, qos.for_topic(topic))

        def publish(self, msg):
            role = signing.SIGNER_OF.get(self.topic)
            self.inner.publish(msg if role is None else signers[role].sign(msg, self.topic))

        def get_subscription_count(self):
            return self.inner.get_subscription_count()

        @property
        def topic_name(self):
            return self.inner.topic_name

    def pub(msg_type, topic):
        return Signed(msg_type, topic)

    p = {
        "world": pub(World, topics.WORLD),
        "state": pub(GameState, topics.GAME_STATE),
        "cursors": pub(Cursors, topics.CURSORS),
        "results": pub(CommandResult, topics.COMMAND_RESULT),
        "particles": pub(PointCloud2, topics.PARTICLES),
        "flows": pub(FlowState, topics.FLOWS),
        "scores": pub(Scores, topics.SCORES),
        "stats": pub(SimStats, topics.SIM_STATS),
    }
    node.keep = p
    _wait_for_subscribers(list(p.values()), node)
    epoch = args.epoch
    world, state = _messages(epoch)
    p["state"].publish(state)
    p["world"].publish(world)
    cursors = _cursors(epoch)
    for seq, (player, kind, code, reason) in enumerate(REJECTIONS[epoch], start=1):
        p["results"].publish(
            CommandResult(
                player=player,
                seq=seq,
                kind=kind,
                accepted=False,
                code=code,
                reason=reason,
                world_revision=world.revision,
            )
        )
    if args.go:
        print("FEEDER READY", flush=True)
        flows = _flows(epoch, world.revision, frame_time(epoch, 0))
        _hold(node, Path(args.go), lambda: (p["cursors"].publish(cursors), p["flows"].publish(flows)))
    period = 1.0 / args.rate
    next_at = time.monotonic()
    for k in itertools.count():
        if not rclpy.ok():
            return
        t = frame_time(epoch, k)
        xyz, speed = frame_cloud(epoch, k, args.points, args.speed, args.pool)
        p["particles"].publish(to_pointcloud2(xyz, {"speed": speed}, stamp=t))
        p["cursors"].publish(cursors)  # best-effort and repeated, as the game server does
        step = int(round(t / FRAME_DT_S)) * 10
        p["stats"].publish(
            SimStats(
                header=header(t),
                particles=len(xyz),
                step=step,
                sim_time=t,
                frame_ms=5.0,
                substeps=10,
                dt=FRAME_DT_S / 10,
                real_time_factor=1.0,
            )
        )
        if k < args.frames and k % SCORE_EVERY == 0:
            scores = Scores(header=header(t), sim_time=t, fallen=0.1 * k, delivered=0.05 * k)
            for player in PLAYERS:
                volume, share = score_values(epoch, k, player)
                scores.players.append(PlayerScore(player=player, volume=volume, fair_share=share))
            p["scores"].publish(scores)
            p["flows"].publish(_flows(epoch, world.revision, t))
        if k == args.frames - 1:
            print(f"FEEDER DONE {epoch}", flush=True)
        next_at += period
        rclpy.spin_once(node, timeout_sec=max(0.0, next_at - time.monotonic()))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--epoch", type=int, choices=sorted(EPOCH_START_S), default=1)
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--rate", type=float, default=30.0, help="particle frames per second")
    parser.add_argument("--points", type=int, default=2000, help="points in frame 0 of epoch 1")
    parser.add_argument("--speed", type=float, default=None, help="one speed for every particle, m/s")
    parser.add_argument("--pool", type=float, default=0.0, help="fraction of the particles standing as a block")
    parser.add_argument("--go", help="after the state, print FEEDER READY and start the frames once this file exists")
    args = parser.parse_args()

    env.apply()
    rclpy.init()
    node = rclpy.create_node(f"viz_feeder_{os.getpid()}")
    try:
        run(node, args)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
