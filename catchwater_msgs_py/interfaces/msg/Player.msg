# A seated player (or spectator, seat 255) as the game server knows them.
uint8 NO_SEAT=255
uint32 id
string name
uint8 seat
Zone zone
# False after LEAVE; a player who left keeps their zone and score but has no turns.
bool active
# Parts undone so far (each costs undo_penalty of the player's volume).
uint32 undos
# In the lobby: said READY. While building with rain_rule "all": asked for rain.
bool ready
