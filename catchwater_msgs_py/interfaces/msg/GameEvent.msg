# One event of the game's story, as the game's rules wrote it (GameState.story).
# Events since the game began, counting from 1: a screen shows each once however often GameState comes.
uint32 index
# Whose doing it was (a player id); 0 for the game's own (rain, turns, the verdict).
uint32 player
# The part it is about (placed, undone); 0 for none.
uint32 part
string text
