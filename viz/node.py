"""The ``viz`` node: subscribes to every game and simulation topic and logs it to Rerun.

A thin shell: parameters are read once into :class:`viz.outputs.Outputs`
(where the recording goes) and the scene settings; each subscription hands its
message to :class:`viz.scene.Scene`; a timer checks the outputs and reports a
failed sink or viewer once. The ROS side never depends on Rerun staying up.

Run it as ``catchwater-viz`` / ``python -m viz`` with the flags of
:mod:`viz.cli`, or with the same settings as ROS parameters.
"""

from __future__ import annotations

import sys
import time
from itertools import pairwise

from catchwater_msgs.msg import CommandResult, Cursors, FlowState, GameState, RainControl, Scores, SimStats, World
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from catchwater_msgs_py import node_main, qos, topics
from catchwater_trust.gate import Gate
from viz import cli, cloud_limit, surface
from viz.colours import SPEED_FULL_SCALE_M_PER_S
from viz.outputs import (
    CLOSE_FLUSH_TIMEOUT_S,
    DEFAULT_GRPC_PORT,
    DEFAULT_SERVER_MEMORY_LIMIT,
    DEFAULT_WEB_PORT,
    LiveOutputs,
    Outputs,
    open_streams,
)
from viz.rrd_files import OPTIMIZE_TIMEOUT_S
from viz.scene import DEFAULT_PARTICLE_RADIUS_M, DEFAULT_PARTICLE_RATE_HZ, Scene
from viz.work import StateWorker

#: Rerun application id: recordings of one game from several processes share it.
APPLICATION_ID = "catchwater"
#: How often the live stream's held rows are looked at (viz.live_stream), seconds.
HELD_PERIOD_S = 0.05
#: How often the outputs are flushed and checked, seconds.
CHECK_PERIOD_S = 1.0
#: At most one warning per this many seconds for the same kind of bad message.
WARN_THROTTLE_S = 5.0
#: How long closing waits for the state thread to log what it still holds, seconds.
DRAIN_TIMEOUT_S = 10.0
#: How long the bridge's shutdown may take: the close drains the surfaces and the state thread, flushes the
#: file and compacts it (viz.outputs, viz.rrd_files); then the process ends whatever it is doing.
SHUTDOWN_DEADLINE_S = 2 * DRAIN_TIMEOUT_S + CLOSE_FLUSH_TIMEOUT_S + OPTIMIZE_TIMEOUT_S + 10.0
#: A frame this share of the surface period early still gets its surface (frames arrive with jitter).
RATE_SLACK = 0.25
#: The surface worker's one job name (latest only: a newer frame replaces a pending one).
SURFACE_JOB = "surface"
#: Topics whose newest message replaces a pending older one (latched state, not a series).
LATEST_ONLY = frozenset({topics.WORLD, topics.GAME_STATE, topics.CURSORS, topics.FLOWS, topics.RAIN})
#: How often the game panel is re-rendered for the clock (the turn's time left), seconds.
PANEL_PERIOD_S = 1.0
#: The state worker's job name for that re-rendering.
PANEL_JOB = "panel"

#: name → (default, description). Read-only: outputs cannot change under a running recording.
PARAMETERS = {
    "spawn": (False, "start the native Rerun viewer"),
    "web": (False, "serve the web viewer (loopback unless multi_host)"),
    "connect": ("", "stream to a running Rerun server at this URL (rerun+http://host:port/proxy)"),
    "save": ("", "write the recording to this .rrd file"),
    "grpc_port": (DEFAULT_GRPC_PORT, "port of the bridge's own gRPC server, used by the viewers it starts"),
    "web_port": (DEFAULT_WEB_PORT, "HTTP port of the web viewer"),
    "multi_host": (False, "bind the bridge's servers on every interface instead of loopback only"),
    "server_memory_limit": (DEFAULT_SERVER_MEMORY_LIMIT, "how much the gRPC server buffers for late viewers"),
    "recording_id": ("", "Rerun recording id to share with other processes (empty: a fresh one)"),
    "particle_radius": (DEFAULT_PARTICLE_RADIUS_M, "drawn particle radius, m"),
    "speed_full_scale": (SPEED_FULL_SCALE_M_PER_S, "particle speed at the top of the colour ramp, m/s"),
    "surface": (True, "reconstruct the free water's surface from the particles (docs/viz.md)"),
    "surface_particle_radius": (surface.DEFAULT_PARTICLE_RADIUS_M, "particle radius for the surface and spray, m"),
    "surface_smoothing_length": (surface.DEFAULT_SMOOTHING_LENGTH, "surface kernel smoothing length, particle radii"),
    "surface_iso_level": (surface.DEFAULT_ISO_LEVEL, "iso level of the surface, fraction of rest density"),
    "surface_cube_size": (surface.DEFAULT_CUBE_SIZE, "marching-cubes cell edge, particle radii"),
    "surface_spray_neighbours": (surface.DEFAULT_SPRAY_NEIGHBOURS, "fewer neighbours than this: drawn as spray"),
    "surface_rate_hz": (surface.DEFAULT_RATE_HZ, "most surfaces per second; frames in between are skipped"),
    "particle_rate_hz": (DEFAULT_PARTICLE_RATE_HZ, "particle frames logged per second of simulated time"),
    "max_cloud_points": (cloud_limit.DEFAULT_MAX_POINTS, "a particle cloud with more points is not logged"),
    "max_cloud_bytes_per_s": (cloud_limit.DEFAULT_BYTES_PER_S, "most cloud bytes logged per wall-clock second"),
}
#: Fields of SurfaceParams, each read from the parameter surface_<field>.
_SURFACE_FIELDS = ("particle_radius", "smoothing_length", "iso_level", "cube_size", "spray_neighbours", "rate_hz")
_OUTPUT_FIELDS = ("spawn", "web", "connect", "save", "grpc_port", "web_port", "multi_host", "server_memory_limit")


class VizNode(Node):
    """Bridges the game's ROS topics to one Rerun recording.

    Particles are logged in the subscription callback; every other message
    goes to a :class:`~viz.work.StateWorker`, so that mesh building never holds
    up a particle frame (rclpy's MultiThreadedExecutor drops more frames than
    this, its dispatch loop competing for the GIL: docs/viz.md, "What we tried").
    """

    def __init__(self, **kwargs):
        super().__init__(topics.VIZ_NODE, **kwargs)
        for name, (default, description) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=description, read_only=True))
        value = {name: self.get_parameter(name).value for name in PARAMETERS}
        outputs = Outputs(**{name: value[name] for name in _OUTPUT_FIELDS})
        surface_params = surface.SurfaceParams(**{f: value[f"surface_{f}"] for f in _SURFACE_FIELDS})
        self._rec = open_streams(outputs, APPLICATION_ID, value["recording_id"] or None)
        self._reconstructor = surface.SurfaceProcess(surface_params) if value["surface"] else None
        self.scene = Scene(
            self._rec,
            particle_radius_m=value["particle_radius"],
            speed_full_scale_m_per_s=value["speed_full_scale"],
            surface_params=surface_params,
            reconstruct=self._reconstructor,
            warn=self._warn,
            particle_rate_hz=value["particle_rate_hz"],
            cloud_limit=cloud_limit.CloudLimit(value["max_cloud_points"], value["max_cloud_bytes_per_s"]),
        )
        try:
            self.outputs = LiveOutputs(self._rec, outputs)
        except BaseException:
            if self._reconstructor is not None:
                self._reconstructor.close()
            raise
        self.scene.start()
        self.frames_received = 0
        self._worker = StateWorker(self._dropped)
        #: Signatures, freshness and content checked before anything reaches the scene (docs/security.md).
        self._gate = Gate(lambda text: self.get_logger().warning(text))
        #: Surfaces: one at most every 1/rate s (the frames between are skipped by rate), on their own thread.
        self._surface_period_s = 1.0 / surface_params.rate_hz if value["surface"] else None
        self._next_surface_at = 0.0
        self.surfaces_skipped_by_rate = 0
        self._surfaces = StateWorker(self._dropped, name="viz-surface")
        self._subscribe(World, topics.WORLD, self.scene.world)
        self._subscribe(GameState, topics.GAME_STATE, self.scene.game_state)
        self._subscribe(Cursors, topics.CURSORS, self.scene.cursors)
        self.create_subscription(PointCloud2, topics.PARTICLES, self._particles, qos.for_topic(topics.PARTICLES))
        self._subscribe(FlowState, topics.FLOWS, self.scene.flows)
        self._subscribe(Scores, topics.SCORES, self.scene.scores)
        self._subscribe(SimStats, topics.SIM_STATS, self.scene.sim_stats)
        self._subscribe(CommandResult, topics.COMMAND_RESULT, self.scene.command_result)
        self._subscribe(RainControl, topics.RAIN, self.scene.rain)
        self._check_timer = self.create_timer(CHECK_PERIOD_S, self._check_outputs)
        self._held_timer = self.create_timer(HELD_PERIOD_S, self._rec.send_held)
        self._panel_timer = self.create_timer(
            PANEL_PERIOD_S, lambda: self._worker.submit(PANEL_JOB, self.scene.refresh_panel, None, latest_only=True)
        )
        self.get_logger().info(f"logging to Rerun: {_describe(outputs)}")
        if self.outputs.web_url:
            self.get_logger().info(f"web viewer: {self.outputs.web_url}")
            print(f"Open the Catchwater viewer in a browser: {self.outputs.web_url}", flush=True)

    def _subscribe(self, msg_type, topic: str, handle) -> None:
        latest_only = topic in LATEST_ONLY

        def callback(msg):
            if self._gate.admit(topic, msg):
                self._worker.submit(topic, handle, msg, latest_only=latest_only)

        self.create_subscription(msg_type, topic, callback, qos.reader(topic))

    def _particles(self, msg: PointCloud2) -> None:
        self.frames_received += 1
        try:
            xyz = self.scene.particles(msg)
        except Exception as exc:  # noqa: BLE001 - any cloud, however made, is dropped, never the bridge
            self._dropped(topics.PARTICLES, exc)
            return
        if self._surface_period_s is None:
            return
        if xyz is None:  # skipped by the particle rate (simulated time): no surface either
            self.surfaces_skipped_by_rate += 1
            return
        now, period = time.monotonic(), self._surface_period_s
        if now < self._next_surface_at - RATE_SLACK * period:
            self.surfaces_skipped_by_rate += 1
            return
        # On schedule (a frame a little late does not push the next one back), with no debt after a pause.
        self._next_surface_at = max(self._next_surface_at, now - period) + period
        frame = (xyz, self.scene.sim_time, self.scene.last_speeds, self.scene.last_tags)
        self._surfaces.submit(SURFACE_JOB, lambda f: self.scene.free_water(*f), frame, latest_only=True)

    @property
    def surfaces_skipped(self) -> int:
        """Frames that got no surface: skipped by rate, or replaced while the last one was being built."""
        return self.surfaces_skipped_by_rate + self._surfaces.skipped

    def _dropped(self, topic: str, exc: Exception) -> None:
        """A message that could not be logged: malformed content (a ValueError) is a warning, anything else a bug."""
        report = self.get_logger().warning if isinstance(exc, ValueError) else self.get_logger().error
        report(f"dropped a message on {topic}: {type(exc).__name__}: {exc}", throttle_duration_sec=WARN_THROTTLE_S)

    def _warn(self, text: str) -> None:
        self.get_logger().warning(text, throttle_duration_sec=WARN_THROTTLE_S)

    def _check_outputs(self) -> None:
        for problem in self.outputs.check():
            self.get_logger().error(problem)

    def destroy_node(self) -> None:
        """Log what the state thread still holds, flush and finalise the recording (a complete .rrd), stop the
        web viewer, then leave the graph."""
        closing = node_main.closing_logger(self.get_name())
        took = [time.monotonic()]  # when each step of the close ended: a slow close says which step it was
        self._surfaces.close(DRAIN_TIMEOUT_S)
        if self._reconstructor is not None:
            self._reconstructor.close()
        took.append(time.monotonic())
        if not self._worker.close(DRAIN_TIMEOUT_S):
            closing.error(f"state thread still busy after {DRAIN_TIMEOUT_S} s; closing the recording anyway")
        took.append(time.monotonic())
        self._rec.send_held(all_of_them=True)  # live viewers end on the newest state too
        for note in self.outputs.close():
            closing.info(note)
        took.append(time.monotonic())
        super().destroy_node()
        names = ("surfaces", "state", "outputs")
        steps = ", ".join(f"{name} {b - a:.1f} s" for name, (a, b) in zip(names, pairwise(took), strict=True))
        closing.info(f"closed in {took[-1] - took[0]:.1f} s ({steps})")
        closing.info(
            f"recording closed: {self.frames_received} particle frames received, {self.scene.frames_logged} logged, "
            f"{self.scene.frames_skipped_by_rate} skipped by the particle rate, "
            f"{sum(self.scene.cloud_limit.refused.values())} over the cloud limits {self.scene.cloud_limit.refused}; "
            f"{self.scene.surfaces_logged} surfaces, {self.surfaces_skipped} frames without one "
            f"({self.surfaces_skipped_by_rate} by rate, {self._surfaces.skipped} while busy); "
            f"live: {self._rec.left_out} rows left out, {self._rec.replaced} held and replaced by a newer one"
        )


def _describe(outputs: Outputs) -> str:
    modes = [
        "native viewer" if outputs.spawn else "",
        f"web viewer on port {outputs.web_port}" if outputs.web else "",
        f"server {outputs.connect}" if outputs.connect else "",
        f"file {outputs.save}" if outputs.save else "",
    ]
    served = f" (bridge gRPC server on {outputs.bind}:{outputs.grpc_port})" if outputs.serves else ""
    return ", ".join(m for m in modes if m) + served


def main(argv: list[str] | None = None) -> int:
    """The node's flags become parameter overrides; the rest is every node's ``main`` (bad value → exit 2)."""
    argv = list(sys.argv if argv is None else argv)
    _, overrides = cli.node_arguments(argv)
    make = lambda: VizNode(parameter_overrides=overrides)  # noqa: E731
    return node_main.run(make, "catchwater-viz", (ValueError,), argv, shutdown_deadline_s=SHUTDOWN_DEADLINE_S)


if __name__ == "__main__":
    sys.exit(main())
