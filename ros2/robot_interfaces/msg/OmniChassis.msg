# Swerve modules in the order LF, RF, LB, RB: ``position`` steering angle in [-pi/2, pi/2] rad, ``speed`` wheel speed in [-1, 1] m/s. Used by the feedback ``/feedback/omni_chassis_motors`` and, checked, by the command ``/control/omni_chassis``.
std_msgs/Header header
float64[] position
float64[] speed
