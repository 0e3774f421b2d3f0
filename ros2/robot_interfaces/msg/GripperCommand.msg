# ``/control/gripper/*``: ``position`` one closure in [0, 100] % (0 open, 100 closed); ``name`` empty or ["FINGER"]; ``state`` is ignored, as the document defines.
std_msgs/Header header
string[] name
float64[] position
uint8[] state
