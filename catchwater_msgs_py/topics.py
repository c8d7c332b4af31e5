"""Every topic and service name of the game, defined once (docs/architecture.md)."""

NAMESPACE = "/catchwater"

JOIN = f"{NAMESPACE}/join"
COMMAND = f"{NAMESPACE}/command"
COMMAND_RESULT = f"{NAMESPACE}/command_result"
WORLD = f"{NAMESPACE}/world"
CURSORS = f"{NAMESPACE}/cursors"
GAME_STATE = f"{NAMESPACE}/game_state"
RAIN = f"{NAMESPACE}/rain"
PARTICLES = f"{NAMESPACE}/particles"
FLOWS = f"{NAMESPACE}/flows"
SCORES = f"{NAMESPACE}/scores"
SIM_STATS = f"{NAMESPACE}/sim_stats"

#: The message type of each topic (ROS 2 type names): the recorder bags these, and only as these types.
TYPES = {
    COMMAND: "catchwater_msgs/msg/PlayerCommand",
    COMMAND_RESULT: "catchwater_msgs/msg/CommandResult",
    WORLD: "catchwater_msgs/msg/World",
    CURSORS: "catchwater_msgs/msg/Cursors",
    GAME_STATE: "catchwater_msgs/msg/GameState",
    RAIN: "catchwater_msgs/msg/RainControl",
    PARTICLES: "sensor_msgs/msg/PointCloud2",
    FLOWS: "catchwater_msgs/msg/FlowState",
    SCORES: "catchwater_msgs/msg/Scores",
    SIM_STATS: "catchwater_msgs/msg/SimStats",
}
#: Node names (each its own OS process).
GAME_NODE = "game"
SIM_NODE = "sim"
VIZ_NODE = "viz"

#: Frame of every pose and point cloud.
WORLD_FRAME = "world"
