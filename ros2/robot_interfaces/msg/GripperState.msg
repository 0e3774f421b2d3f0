# ``/feedback/gripper/*``: ``name`` ["FINGER"], position [0, 100] % (0 open, 100 closed), state 0 IDLE, 1 RUNNING, 2 STALL, 3 UNKNOWN.
std_msgs/Header header
string[] name
float64[] position
uint8[] state
