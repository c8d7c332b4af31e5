# The whole pipe structure. Published by the game server only (reliable, transient-local).
std_msgs/Header header
# Increases by one with every accepted change of parts; never goes back (also not across restarts).
uint64 revision
# Grid size in cells (nx, ny, nz).
int32[3] size
# Cell edge, metres.
float64 cell_size
Part[] parts
Link[] links
Zone[] zones
