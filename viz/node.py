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

import rclpy
import rerun as rr
from catchwater_msgs.msg import CommandResult, Cursors, FlowState, GameState, Scores, SimStats, World
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from catchwater_game.trust import Gate
from catchwater_msgs_py import env, qos, topics
from viz import cli
from viz.blueprint import default_blueprint
from viz.colours import SPEED_FULL_SCALE_M_PER_S
from viz.outputs import DEFAULT_GRPC_PORT, DEFAULT_SERVER_MEMORY_LIMIT, DEFAULT_WEB_PORT, LiveOutputs, Outputs
from viz.scene import DEFAULT_PARTICLE_RADIUS_M, Scene
from viz.work import StateWorker

#: Rerun application id: recordings of one game from several processes share it.
APPLICATION_ID = "catchwater"
#: How often the outputs are flushed and checked, seconds.
CHECK_PERIOD_S = 1.0
#: At most one warning per this many seconds for the same kind of bad message.
WARN_THROTTLE_S = 5.0
#: How long closing waits for the state thread to log what it still holds, seconds.
DRAIN_TIMEOUT_S = 10.0
#: Topics whose newest message replaces a pending older one (latched state, not a series).
LATEST_ONLY = frozenset({topics.WORLD, topics.GAME_STATE, topics.CURSORS, topics.FLOWS})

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
}
_OUTPUT_FIELDS = ("spawn", "web", "connect", "save", "grpc_port", "web_port", "multi_host", "server_memory_limit")


class VizNode(Node):
    """Bridges the game's ROS topics to one Rerun recording.

    Particles are logged in the subscription callback; every other message
    goes to a :class:`~viz.work.StateWorker`, so that mesh building never holds
    up a particle frame (rclpy's MultiThreadedExecutor was measured to drop
    more frames than this: its dispatch loop competes for the GIL).
    """

    def __init__(self, **kwargs):
        super().__init__(topics.VIZ_NODE, **kwargs)
        for name, (default, description) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=description, read_only=True))
        value = {name: self.get_parameter(name).value for name in PARAMETERS}
        outputs = Outputs(**{name: value[name] for name in _OUTPUT_FIELDS})
        self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=value["recording_id"] or None)
        self.scene = Scene(
            self._rec,
            particle_radius_m=value["particle_radius"],
            speed_full_scale_m_per_s=value["speed_full_scale"],
            warn=self._warn,
        )
        self.outputs = LiveOutputs(self._rec, outputs, default_blueprint())
        self.scene.start()
        self.frames_received = 0
        self._worker = StateWorker(self._dropped)
        #: Signatures, freshness and content checked before anything reaches the scene (docs/security.md).
        self._gate = Gate(lambda text: self.get_logger().warning(text))
        self._subscribe(World, topics.WORLD, self.scene.world)
        self._subscribe(GameState, topics.GAME_STATE, self.scene.game_state)
        self._subscribe(Cursors, topics.CURSORS, self.scene.cursors)
        self.create_subscription(PointCloud2, topics.PARTICLES, self._particles, qos.for_topic(topics.PARTICLES))
        self._subscribe(FlowState, topics.FLOWS, self.scene.flows)
        self._subscribe(Scores, topics.SCORES, self.scene.scores)
        self._subscribe(SimStats, topics.SIM_STATS, self.scene.sim_stats)
        self._subscribe(CommandResult, topics.COMMAND_RESULT, self.scene.command_result)
        self._check_timer = self.create_timer(CHECK_PERIOD_S, self._check_outputs)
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
            self.scene.particles(msg)
        except ValueError as exc:
            self._dropped(topics.PARTICLES, exc)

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
        if not self._worker.close(DRAIN_TIMEOUT_S):
            rclpy.logging.get_logger(topics.VIZ_NODE).error(
                f"state thread still busy after {DRAIN_TIMEOUT_S} s; closing the recording anyway"
            )
        self.outputs.close()
        super().destroy_node()
        # After the node is gone (its rosout publisher too), so this also reports after a shutdown signal.
        rclpy.logging.get_logger(topics.VIZ_NODE).info(
            f"recording closed: {self.frames_received} particle frames received, {self.scene.frames_logged} logged"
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
    argv = list(sys.argv if argv is None else argv)
    args, overrides = cli.node_arguments(argv)
    env.apply(multi_host=True if args.multi_host else None)
    rclpy.init(args=argv)
    node = None
    try:
        node = VizNode(parameter_overrides=overrides)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:  # OutputError and bad parameter values: say why, no traceback
        print(f"catchwater-viz: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
