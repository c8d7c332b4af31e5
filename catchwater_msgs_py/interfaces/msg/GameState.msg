# The phase and turn of the game (reliable, transient-local).
uint8 PHASE_LOBBY=0
uint8 PHASE_BUILDING=1
uint8 PHASE_RAINING=2
uint8 PHASE_OVER=3

std_msgs/Header header
uint8 phase
Player[] players
# Player ids in seat order.
uint32[] seat_order
# Player id whose turn it is, 0 when nobody's.
uint32 current_player
# Turns completed so far.
uint32 turn
# When the current turn times out (zero when no timeout).
# In the lobby: when building starts unless the table fills or all are ready first (0: not yet set).
builtin_interfaces/Time turn_deadline
bool raining
# Winner's player id, 0 while none; draw is true when the game ended without one.
uint32 winner
bool draw
# Winning margin over fair share, as a fraction (0.25 = 25 %).
float64 margin
uint64 world_revision
# Human-readable summary of why the game ended (empty while running).
string result
# Simulation time of the Scores message that decided the game (0 when no score report ended it):
# the final scores are that message's, whatever the simulation reports after.
float64 decided_sim_time
# Ed25519 signature by the game server over the message with this field zeroed (catchwater_msgs_py.signing).
uint8[64] signature
# Seats at the table (the rules' max_players): the lobby starts at once when they are all taken.
uint8 max_players
# The game's newest events (at most 16), oldest first: what every player's screen tells as the game's log.
GameEvent[] story
