"""The optional ROS 2 side: interface packages generated from the schemas (``idl``),
built into the environment from the pip wheels (``build``: ``rgw ros2-interfaces
install``), typed converters between msgspec Structs and ROS messages (``convert``) and
the rclpy bridge (``bridge``).

``idl`` and ``build`` work without rclpy; the rest needs it (``pip install -e ".[ros2]"``).
"""
