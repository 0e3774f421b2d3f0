# ``/feedback/hand/*``: per joint (order of ``name``, ruling 1) position [0, 100] %, velocity %/s, current %, state 0 IDLE, 1 RUNNING, 2 STALL, 3 UNKNOWN.
std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] current
uint8[] state
