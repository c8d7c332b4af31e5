# One placed part of the pipe structure.
# Part type codes (one per entry of catchwater_model.parts.CATALOGUE).
uint8 TYPE_STRAIGHT=1
uint8 TYPE_ELBOW=2
uint8 TYPE_TEE=3
uint8 TYPE_CROSS=4
uint8 TYPE_FIVE_WAY=5
uint8 TYPE_VERTICAL_CATCHER=6
uint8 TYPE_HORIZONTAL_CATCHER=7

# Unique within a game, never reused (also not after an undo).
uint32 id
# One of the TYPE_* codes.
uint8 type
# Grid cell (i, j, k); the cell spans [i, i+1) x [j, j+1) x [k, k+1) cell edges, k = 0 on the ground.
int32[3] cell
# Index 0..23 into the table of grid-aligned rotations (catchwater_model.orientation).
uint8 orientation
# The same rotation as a unit quaternion (part frame -> world frame), for standard tools.
geometry_msgs/Quaternion rotation
# Player id of the player who placed it.
uint32 owner
