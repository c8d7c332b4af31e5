# The flow network's state (reliable, keep-last 1).
std_msgs/Header header
# World.game_id of the game simulated (see Scores.game_id).
uint64 game_id
# World revision the network was built from.
uint64 world_revision
# Simulation time, seconds.
float64 sim_time
PartFlow[] parts
# Ed25519 signature by the sim over the message with this field zeroed (catchwater_msgs_py.signing).
uint8[64] signature
