# The game server's answer to one PlayerCommand.
uint8 OK=0
uint8 BAD_MAC=1
uint8 UNKNOWN_PLAYER=2
uint8 NOT_YOUR_TURN=3
uint8 GAME_OVER=4
uint8 OCCUPIED=5
uint8 OUT_OF_BOUNDS=6
uint8 UNKNOWN_PART=7
uint8 INVALID_ORIENTATION=8
uint8 STALE_SEQ=9
uint8 MALFORMED=10
uint8 NOTHING_TO_UNDO=11
uint8 RAIN_ALREADY=12
uint8 RATE_LIMITED=13
uint8 WRONG_PHASE=14
uint8 NOT_SEATED=15

std_msgs/Header header
uint32 player
# seq of the command answered.
uint64 seq
# The command kind answered (PlayerCommand kinds).
uint8 kind
bool accepted
# OK or one of the rejection codes above.
uint8 code
# Human-readable reason, empty when accepted.
string reason
# World revision after the command.
uint64 world_revision
# The part placed or removed, 0 if none.
uint32 part_id
# Ed25519 signature by the game server over the message with this field zeroed (catchwater_msgs_py.signing).
uint8[64] signature
