"""The ``sim`` node: the only authority over water (docs/architecture.md).

A thin shell around :class:`catchwater_sim.water.Water`. It subscribes to the game's latched World and
RainControl (transient-local, so a restarted node catches up at once), rebuilds the walls, sinks and
flow network on each new world revision without losing the particles in flight, and steps one frame
per timer tick: ``particles`` (PointCloud2: x, y, z, speed) every frame, FlowState, Scores and SimStats
at ``status_rate_hz``.

Real time, honestly: the timer asks for ``frame_rate_hz`` × ``speed`` frames per wall second (``speed``
1 by default: real time) and every frame advances sim time by exactly 1 / frame_rate_hz. When a frame's
work takes longer than that, the next frame starts as soon as it ends: the simulation slows down
(SimStats.real_time_factor < ``speed``) instead of skipping physics or stretching its time step.

Restart: with ``state_file`` set, scores, totals, sim time and the rain's progress are written there
(atomically) before every Scores message, and read back at start (see :mod:`catchwater_sim.state_file`),
so a node killed with -9 and started again carries on and its scores never go backwards.

Exact replays: a revision that arrives while it rains is logged with the rain time it took effect at
(``revision_log``); given an earlier game's log (``revision_schedule``), the node makes each revision it
names take effect at that same rain time, holding an early World and running no frames until a late one
arrives (:mod:`catchwater_sim.revisions`).

Parameters: every :class:`catchwater_sim.config.SimConfig` field, and ``sph.<field>`` for every
:class:`catchwater_sim.sph.SPHParams` field; defaults in ``catchwater_sim/sim.yaml``. They are read
once at start; changing one at run time is refused (restart the node).
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from dataclasses import fields
from pathlib import Path

import numba
import numpy as np
from catchwater_msgs.msg import FlowState, RainControl, Scores, SimStats, World
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from catchwater_msgs_py import node_main, qos, topics
from catchwater_sim import messages, revisions, state_file
from catchwater_sim.config import SPH_PREFIX, SimConfig, SimConfigError
from catchwater_sim.policy import RainRequest, StatusClock, WorldChange, world_change
from catchwater_sim.sph import SPHParams
from catchwater_sim.water import Water, warm_up
from catchwater_sim.world_spec import InvalidWorld, WorldSpec
from catchwater_trust import signing
from catchwater_trust.gate import Gate

#: Frames over which the real-time factor is measured (about one second at the default rate).
RTF_WINDOW_FRAMES = 30


def _declare_config(node: Node) -> SimConfig:
    """Declare one parameter per SimConfig field and per SPH field; read them into a SimConfig."""
    values = {}
    for name, default in SimConfig().to_parameters().items():
        values[name] = node.declare_parameter(name, default, ParameterDescriptor(description=f"SimConfig.{name}")).value
    sph = SPHParams()
    for f in fields(SPHParams):
        name = SPH_PREFIX + f.name
        descriptor = ParameterDescriptor(description=f"SPHParams.{f.name}")
        values[name] = node.declare_parameter(name, getattr(sph, f.name), descriptor).value
    return SimConfig.from_parameters(values)


class RealTimeMeter:
    """Simulated seconds per wall second over the last ``window`` frames (frame starts on a monotonic clock)."""

    def __init__(self, frame_dt: float, window: int = RTF_WINDOW_FRAMES) -> None:
        self.frame_dt = frame_dt
        self._starts: deque[float] = deque(maxlen=window + 1)

    def frame_started(self, wall_s: float) -> None:
        self._starts.append(wall_s)

    def factor(self, now_s: float) -> float:
        """frame_dt over the mean wall interval between frame starts in the window; before a second frame
        has begun, frame_dt over the first frame's own duration up to ``now_s``."""
        starts = self._starts
        if len(starts) >= 2:
            return (len(starts) - 1) * self.frame_dt / (starts[-1] - starts[0])
        if starts and now_s > starts[0]:
            return self.frame_dt / (now_s - starts[0])
        return 0.0


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__(topics.SIM_NODE)
        self.config = _declare_config(self)
        if self.config.threads:
            numba.set_num_threads(min(self.config.threads, numba.config.NUMBA_NUM_THREADS))
        self.add_on_set_parameters_callback(self._refuse_changes)

        self._particles_pub = self.create_publisher(PointCloud2, topics.PARTICLES, qos.for_topic(topics.PARTICLES))
        self._flows_pub = self.create_publisher(FlowState, topics.FLOWS, qos.for_topic(topics.FLOWS))
        self._scores_pub = self.create_publisher(Scores, topics.SCORES, qos.for_topic(topics.SCORES))
        self._stats_pub = self.create_publisher(SimStats, topics.SIM_STATS, qos.for_topic(topics.SIM_STATS))
        self.create_subscription(World, topics.WORLD, self._on_world, qos.reader(topics.WORLD))
        self.create_subscription(RainControl, topics.RAIN, self._on_rain, qos.reader(topics.RAIN))
        #: World and RainControl are believed only when the game signed them (docs/security.md).
        self._gate = Gate(lambda text: self.get_logger().warning(text))
        self._signer = signing.Signer(signing.SIM)
        self._state_path = Path(self.config.state_file) if self.config.state_file else None
        self._water: Water | None = None
        self._rain: RainRequest | None = None
        self._status_clock = StatusClock(self.config.frame_rate_hz, self.config.status_rate_hz)
        self._meter = RealTimeMeter(self.config.frame_period_s)
        self.create_timer(self.config.wall_period_s, self._on_frame)
        self._save_failed = False
        c = self.config
        self._revision_log = revisions.RevisionLog(c.revision_log) if c.revision_log else None
        try:
            self._schedule = revisions.Schedule(revisions.load(c.revision_schedule) if c.revision_schedule else ())
        except revisions.ScheduleError as exc:
            raise SimConfigError(str(exc)) from None
        persist = f"state file {self._state_path}" if self._state_path else "no state file (scores restart at 0)"
        self.get_logger().info(
            f"{c.frame_rate_hz:g} frames/s at {c.speed:g}x real time, {numba.get_num_threads()} numba threads, "
            f"budget {c.particle_budget} particles, default rain {c.rain_intensity_mm_h:g} mm/h, {persist}; waiting for the world"
        )

    def _refuse_changes(self, parameters) -> SetParametersResult:
        names = ", ".join(p.name for p in parameters)
        return SetParametersResult(successful=False, reason=f"{names}: read at start; restart the sim to change")

    # ------------------------------------------------------------------ inputs
    def _on_world(self, msg) -> None:
        if not self._gate.admit(topics.WORLD, msg):
            return
        try:
            spec = messages.world_spec(msg)
        except InvalidWorld as exc:
            self.get_logger().error(f"ignoring World revision {msg.revision}: {exc}")
            return
        water = self._water
        change = world_change(None if water is None else water.world, spec)
        if change is WorldChange.START:
            self._start(spec)
        elif change is WorldChange.SAME:
            return
        elif change is WorldChange.RESTART:
            self.get_logger().warning(f"world revision {spec.revision} has a new grid: restarting the water")
            self._start(spec, water.saved_state())
        else:
            self._arrived(water, spec)

    def _arrived(self, water: Water, spec: WorldSpec) -> None:
        """A new revision on the water's grid: switch now, or as the replay's schedule says."""
        arrival = self._schedule.arrived(spec, water.world.revision, water.rain.raining)
        if arrival is revisions.Arrival.HELD:
            when = self._schedule.at(spec.revision)
            self.get_logger().info(f"world revision {spec.revision} held until rain time {when:.3f} s (schedule)")
        elif arrival is revisions.Arrival.SKIPPED:
            self.get_logger().info(f"world revision {spec.revision} skipped: the recorded game never simulated it")
        else:
            self._switch(water, spec)

    def _switch(self, water: Water, spec: WorldSpec) -> None:
        """Take revision ``spec`` into the water now (and log when, if it rains)."""
        try:
            water.set_world(spec)
        except InvalidWorld as exc:
            self.get_logger().error(f"keeping revision {water.world.revision}: {exc}")
            return
        self.get_logger().info(f"world revision {spec.revision}: {len(spec.parts)} parts")
        if self._revision_log is not None:
            self._log(lambda log: log.switched(spec.revision, water.rain.raining, water.rain.elapsed_s))
        self._apply_rain()

    def _log(self, write) -> None:
        """``write(revision_log)``; a file that cannot be written is reported, and the water goes on."""
        try:
            write(self._revision_log)
        except OSError as exc:
            self.get_logger().error(f"cannot write the revision log {self._revision_log.path}: {exc}")

    def _scheduled_switches(self, water: Water) -> bool:
        """Switch to every scheduled revision whose rain time has come; False while one has not arrived yet
        (the water then waits: no frame is run)."""
        while True:
            rain = water.rain
            step = self._schedule.step(
                water.world.revision, rain.raining, rain.elapsed_s, water.frame_dt, time.monotonic()
            )
            if isinstance(step, revisions.Run):
                return True
            if isinstance(step, revisions.Wait):
                if step.first:
                    self.get_logger().info(f"waiting for world revision {step.revision} (replay schedule)")
                return False
            if isinstance(step, revisions.GiveUp):
                limit = self._schedule.wait_limit_s
                self.get_logger().warning(f"world revision {step.revision} did not come in {limit:g} s; going on")
            else:
                self._switch(water, step.spec)

    def _start(self, spec: WorldSpec, carried: state_file.SavedState | None = None) -> None:
        restored = self._load_state() if carried is None else carried
        if restored is not None and carried is None and not restored.fits(spec.size, spec.cell_size, spec.revision):
            self.get_logger().warning(
                f"state file is of another game (grid {restored.size}, revision {restored.revision}); starting afresh"
            )
            restored = None
        try:
            self._water = Water(self.config, spec, restored)
        except ValueError as exc:  # InvalidWorld, or a world the SPH cannot hold (its grid too large)
            self.get_logger().error(f"cannot simulate world revision {spec.revision}: {exc}")
            return
        self._apply_rain()
        how = "starting at sim time 0" if restored is None else f"carrying on from sim time {restored.sim_time:.3f} s"
        self.get_logger().info(f"world revision {spec.revision}: {len(spec.parts)} parts, {how}")

    def _load_state(self) -> state_file.SavedState | None:
        if self._state_path is None:
            return None
        try:
            return state_file.load(self._state_path)
        except state_file.StateFileError as exc:
            self.get_logger().warning(f"ignoring {self._state_path}: {exc}")
            return None

    def _on_rain(self, msg) -> None:
        if not self._gate.admit(topics.RAIN, msg):
            return
        key = f"{msg.header.stamp.sec}.{msg.header.stamp.nanosec:09d}"
        intensity, duration = float(msg.intensity_mm_per_h), float(msg.duration_s)
        if not (math.isfinite(intensity) and intensity >= 0 and math.isfinite(duration) and duration >= 0):
            self.get_logger().error(
                f"ignoring RainControl {key}: intensity {intensity} mm/h and duration {duration} s must be finite >= 0"
            )
            return
        self._rain = RainRequest(bool(msg.raining), intensity, duration, int(msg.seed), key, int(msg.world_revision))
        self.get_logger().info(f"rain {'on' if msg.raining else 'off'} ({key})")
        self._apply_rain()

    def _apply_rain(self) -> None:
        """Hand the latest RainControl to the water once it holds the world revision the rain falls on
        (:meth:`RainRequest.ready`)."""
        water, rain = self._water, self._rain
        if water is None or rain is None:
            return
        if not rain.ready(water.world):
            released = self._schedule.release_for_rain(rain.world_revision)
            if released is None:
                self.get_logger().info(f"rain waits for world revision {rain.world_revision}")
                return
            held, when = released
            if when > 0.0:
                self.get_logger().warning(
                    f"rain falls on world revision {held.revision}, held by the schedule until {when:.3f} s; not exact"
                )
            self._switch(water, held)
            return
        rain.apply(water)

    # ------------------------------------------------------------------ the frame
    def _on_frame(self) -> None:
        water = self._water
        if water is None or not self._scheduled_switches(water):
            return
        if self._revision_log is not None and water.rain.active and water.rain.elapsed_s == 0.0:
            self._log(lambda log: log.rain_begins(water.world.revision))
        start = time.perf_counter()
        self._meter.frame_started(start)
        report = water.step_frame()
        if not self.context.ok():
            return  # shut down (SIGINT/SIGTERM) during the frame: nothing may be published any more
        publish_start = time.perf_counter()
        positions = np.asarray(water.positions, dtype=np.float32)
        streams, order = water.stream_tags()
        self._particles_pub.publish(messages.particles(positions, water.speeds, streams, order, report.sim_time))
        if self._status_clock.due(water.rain, report.frame, water.frame_dt):
            self._publish_status(water, report, start, publish_start)

    def _save(self, water: Water) -> None:
        """Write the state file; a failure is reported (once) but does not stop the water."""
        try:
            state_file.save(self._state_path, water.saved_state())
            self._save_failed = False
        except OSError as exc:
            if not self._save_failed:
                self.get_logger().error(f"cannot write {self._state_path}: {exc}; a restart would lose the scores")
            self._save_failed = True

    def _publish_status(self, water: Water, report, start: float, publish_start: float) -> None:
        sheet = water.scores()
        if self._state_path is not None:
            self._save(water)
        scores = messages.scores(sheet)
        scores.game_id = self._gate.game_id or 0  # the game of the World it simulates (gate: newest World)
        self._scores_pub.publish(self._signer.sign(scores, topics.SCORES))
        flows = messages.flow_state(water.last_flow, water.world.revision, report.sim_time)
        flows.game_id = scores.game_id
        self._flows_pub.publish(self._signer.sign(flows, topics.FLOWS))
        now = time.perf_counter()
        stats = messages.sim_stats(
            report,
            frame_ms=1e3 * (now - start),
            publish_ms=1e3 * (now - publish_start),
            real_time_factor=self._meter.factor(now),
        )
        self._stats_pub.publish(stats)


class Standby(Node):
    """What a warm spare of the sim listens to while it waits (node_main ``standby``): the newest World and
    RainControl the game signed, handed to the node it becomes, which then starts its water at once. Without
    it the woken node waited for its own new readers to be matched with the game's latched writers: 0.9 s
    of a 1.3 s restart on this 2-core machine, up to 2 s when busy. Its own gate keeps a forgery from
    displacing the real message (the node's gate checks them again)."""

    TOPICS = ((World, topics.WORLD), (RainControl, topics.RAIN))

    def __init__(self) -> None:
        super().__init__(f"{topics.SIM_NODE}_standby")
        self._gate = Gate(lambda text: None)
        self.latest: dict[str, object] = {}
        for msg_type, topic in self.TOPICS:
            self.create_subscription(msg_type, topic, lambda msg, t=topic: self._keep(t, msg), qos.reader(topic))

    def _keep(self, topic: str, msg) -> None:
        if self._gate.admit(topic, msg):
            self.latest[topic] = msg

    def hand_over(self, node: SimNode) -> None:
        """Give ``node`` what was heard, the world first (the rain waits for its revision)."""
        if (world := self.latest.get(topics.WORLD)) is not None:
            node._on_world(world)
        if (rain := self.latest.get(topics.RAIN)) is not None:
            node._on_rain(rain)


def main(argv: list[str] | None = None) -> int:
    return node_main.run(
        SimNode, "catchwater-sim", (SimConfigError,), argv, warm=lambda: warm_up(SimConfig()), standby=Standby
    )


if __name__ == "__main__":
    sys.exit(main())
