# A player's patch of ground: the ground cells i in [min_cell[0], max_cell[0]),
# j in [min_cell[1], max_cell[1]). Water reaching the ground there counts for the owner.
uint32 owner
int32[2] min_cell
int32[2] max_cell
