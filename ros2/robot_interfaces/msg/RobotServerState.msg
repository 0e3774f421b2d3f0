# The controller's state. Arrays of 20 follow the joint order; ``force_sensor`` is the left wrench then the right (N, Nm); ``ee_pose`` is left then right [x, y, z, qw, qx, qy, qz]; ``torso_pose_X_Z_RY`` is [m, m, rad]; ``timestamp`` is in nanoseconds of the backend clock.
uint64 timestamp
string status
string run_mode
uint64 latest_queued_id
uint64 latest_finished_id
uint64 latest_errordrop_id
string[] motor_status
float64[] motor_temperature
uint8[] motor_error_code
float64[] joint_position
float64[] joint_velocity
float64[] joint_torque
float64[] force_sensor
float64[] ee_pose
float64[] torso_pose_x_z_ry
