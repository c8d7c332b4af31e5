# One player's ghost part, for drawing and for the keyboard client's status line.
uint8 MODE_MOVE=0
uint8 MODE_ROTATE=1
uint32 player
uint8 part_type
int32[3] cell
uint8 orientation
uint8 mode
# Whether committing it now would be accepted, and if not, why.
bool legal
string reason
# The links committing would make; the ghost appears as part id 0.
Link[] links
