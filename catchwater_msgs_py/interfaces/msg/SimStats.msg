# Simulation performance (best-effort).
std_msgs/Header header
# Particles alive.
uint32 particles
# Simulation steps taken and simulation time, seconds.
uint64 step
float64 sim_time
# Wall time of the last published frame's work, milliseconds, and its share per stage.
float64 frame_ms
float64 sph_ms
float64 collision_ms
float64 flow_ms
float64 publish_ms
# Substeps per frame and their time step, seconds.
uint32 substeps
float64 dt
# Simulated seconds per wall second; below 1 means the simulation runs slow (it never skips physics).
float64 real_time_factor
