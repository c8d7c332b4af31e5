# Every seated player's cursor (best-effort; the latest one wins).
std_msgs/Header header
Cursor[] cursors
