# ``mode`` 0 UNDEFINED, 1 AUTONOMOUS, 2 TELEOPERATION, 3 MAPPING, 4 ACT, 99 STANDBY (all services stopped) and its ``mode_name``.
uint8 mode
string mode_name
