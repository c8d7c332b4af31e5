# Every seated player's cursor (best-effort; the latest one wins). Signed like the game's state, since the
# keyboard client turns its ghost from what it reads here.
std_msgs/Header header
Cursor[] cursors
# Ed25519 signature by the game over the message with this field zeroed (catchwater_msgs_py.signing).
uint8[64] signature
