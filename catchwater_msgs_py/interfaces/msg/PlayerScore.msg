# One player's score; volumes in cubic metres.
uint32 player
# Water delivered to the player's ground zone.
float64 volume
# Of volume, what pipes ran onto the zone's ground; the rest landed there as rain, spray or jets.
float64 by_pipe
# Total delivered to the ground times the player's share of the ground area.
float64 fair_share
# volume / fair_share (0 while nothing has been delivered).
float64 ratio
