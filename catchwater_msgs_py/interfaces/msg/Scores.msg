# Scores and the water ledger; every volume in cubic metres. The ledger is exact:
# fallen = in_flight + in_catchers + in_pipes + delivered + lost.
std_msgs/Header header
# World.game_id of the game simulated: a Scores of another game is dropped by every receiver.
uint64 game_id
# Simulation time, seconds since the simulation started.
float64 sim_time
# Simulated seconds of rain so far, and whether the rain's duration (RainControl.duration_s) has
# passed in simulated time and the water still on its way has landed (or had 6 s to): the game
# decides the end of the rain on this, not on its wall clock.
float64 rain_time
bool rain_over
PlayerScore[] players
float64 fallen
float64 in_flight
float64 in_catchers
float64 in_pipes
float64 delivered
float64 lost
# lost by cause (their sum): water that left the world box, rain the particle budget turned away,
# and water in flight, in catchers or in pipes when the simulation restarted.
float64 lost_out_of_bounds
float64 lost_refused
float64 lost_at_restart
# Ed25519 signature by the sim over the message with this field zeroed (catchwater_msgs_py.signing).
uint8[64] signature
