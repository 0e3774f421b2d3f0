"""The optional ROS 2 side: interface packages generated from the schemas, generic
conversion between msgspec Structs and ROS messages, and the rclpy bridge.

Only ``idl`` works without ROS; the rest needs rclpy (``pip install -e ".[ros2]"``).
"""
