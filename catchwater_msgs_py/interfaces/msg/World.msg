# The whole pipe structure. Published by the game server only (reliable, transient-local).
std_msgs/Header header
# This game's identity: a random number made with its journal, the same across restarts of the game node.
# Scores and FlowState carry the game id of the World they were simulated on; receivers drop others.
uint64 game_id
# Increases by one with every accepted change of parts; never goes back (also not across restarts).
uint64 revision
# Grid size in cells (nx, ny, nz).
int32[3] size
# Cell edge, metres.
float64 cell_size
Part[] parts
Link[] links
Zone[] zones
# Ed25519 signature by the game server over the message with this field zeroed (catchwater_msgs_py.signing).
uint8[64] signature
