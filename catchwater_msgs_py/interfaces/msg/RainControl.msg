# Rain on or off (reliable, transient-local, so a restarted simulation catches up).
std_msgs/Header header
# World.game_id of the game this rain belongs to.
uint64 game_id
bool raining
# Rain intensity, millimetres of water per hour over the world footprint.
float64 intensity_mm_per_h
# Simulation time (seconds since rain started counts from here) and how long the rain lasts, seconds.
float64 duration_s
# Seed of the simulation's random source, so a game can be replayed bit for bit.
uint32 seed
# The world revision the rain falls on: the simulation starts the rain only once it holds that revision
# (or a later one), so a simulation that is behind never rains on an older world. 0: no condition.
uint64 world_revision
# Ed25519 signature by the game server over the message with this field zeroed (catchwater_msgs_py.signing).
uint8[64] signature
