# The flow network's state (reliable, keep-last 1).
std_msgs/Header header
# World revision the network was built from.
uint64 world_revision
# Simulation time, seconds.
float64 sim_time
PartFlow[] parts
