# A player's command to the game server. The server answers every command with a CommandResult.
uint8 SELECT_PART=1
uint8 MOVE=2
uint8 ROTATE=3
uint8 TOGGLE_MODE=4
uint8 COMMIT=5
uint8 CANCEL=6
uint8 PLACE=7
uint8 UNDO=8
uint8 REQUEST_RAIN=9
uint8 LEAVE=10
# Ends one's turn without placing; a whole round of passes (or time-outs) starts the rain.
uint8 PASS=11
# In the lobby: ready to start (building starts once every seated player is ready).
uint8 READY=12
# Sent by a joined client every 0.5 s, never answered: the game's sign that the player is there.
uint8 HEARTBEAT=13

std_msgs/Header header
# Player id from JoinGame.
uint32 player
# Strictly increasing per player; a repeated or older seq is rejected (replay protection).
uint64 seq
# One of the kinds above.
uint8 kind
# SELECT_PART, PLACE: a Part.TYPE_* code.
uint8 part_type
# MOVE: cursor displacement in cells, exactly one axis +-1.
int32[3] delta
# ROTATE: world axis 0 = x, 1 = y, 2 = z, and a quarter-turn count -1 or +1 (right-handed).
uint8 axis
int8 turns
# PLACE: absolute cell and orientation index 0..23 (bots; people use the cursor).
int32[3] cell
uint8 orientation
# PLACE: the orientation as a quaternion instead, when use_rotation is true (must be one of the 24).
bool use_rotation
geometry_msgs/Quaternion rotation
# HMAC-SHA256 over all fields above (catchwater_msgs_py.auth), under the key agreed at JoinGame.
uint8[32] mac
