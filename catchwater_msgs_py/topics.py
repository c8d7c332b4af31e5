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

#: Node names (each its own OS process).
GAME_NODE = "game"
SIM_NODE = "sim"
VIZ_NODE = "viz"

#: Frame of every pose and point cloud.
WORLD_FRAME = "world"
