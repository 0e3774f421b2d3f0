"""The catalog: every endpoint of the interface document V0.4.0, as data.

The gateway, the ROS 2 bridge, the ``rgw`` tool and ``docs/interface.md`` all derive from
``ENDPOINTS``; nothing else lists endpoints by hand. Kinds are from the robot's side:
``pub`` the robot publishes, ``sub`` the robot subscribes (clients send commands), ``srv``
a service, ``act`` an action. ``twin`` is the simulation name (sections 1-3 only).
``qos`` picks the transport class: ``command``, ``state``, ``sensor`` or ``image``.
``command`` names the Struct that checks a command topic whose ROS type is a standard one.
``json`` names the Struct a std_msgs/String topic carries as JSON in ``data``.
``extra`` marks an endpoint that is not in the document: the simulator serves it because
the real sensor's driver does (the wrist cameras' camera_info, as RealSense drivers
publish); ``all_names()`` is the document's names only.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, Final, Literal

import msgspec

Kind = Literal["pub", "sub", "srv", "act"]
Qos = Literal["command", "state", "sensor", "image", "service", "action"]
Profile = Literal["sim", "plain"]


class Endpoint(msgspec.Struct, frozen=True, kw_only=True):
    name: str
    kind: Kind
    type: str
    section: str
    since: str
    summary: str
    twin: str = ""
    twin_since: str = ""
    qos: Qos = "state"
    command: str = ""
    frame_id: str = ""
    aliases: tuple[str, ...] = ()
    json: str = ""
    extra: bool = False

    def served_name(self, profile: Profile) -> str:
        """The name served under a names profile (ruling 9)."""
        return self.twin if profile == "sim" and self.twin else self.name

    def names(self) -> tuple[str, ...]:
        return (self.name, self.twin) if self.twin else (self.name,)

    @property
    def ros_best_effort(self) -> bool:
        """Whether the ROS 2 bridge publishes it best effort (sensor data QoS, depth 5:
        the images, the IMUs, the lidars and the camera info), as ROS drivers of such
        sensors do; a ROS subscriber with the default reliable QoS gets nothing."""
        return self.kind == "pub" and self.qos in ROS_BEST_EFFORT


#: The transport classes the ROS 2 bridge publishes best effort.
ROS_BEST_EFFORT: Final = ("sensor", "image")


def _e(
    name: str, kind: Kind, type: str, section: str, since: str, summary: str, **kw: Any
) -> Endpoint:
    qos = kw.pop("qos", {"sub": "command", "srv": "service", "act": "action"}.get(kind, "state"))
    return Endpoint(
        name=name,
        kind=kind,
        type=type,
        section=section,
        since=since,
        summary=summary,
        qos=qos,
        **kw,
    )


J, W, H, B, S, Y = (
    "1. Low-level joints",
    "2. Whole-body coordination",
    "3. Dexterous hands and grippers",
    "4. Mobile base",
    "5. Sensors",
    "6. System state",
)
RI, NI = "robot_interfaces", "nav_interfaces"


def _sides() -> Iterator[tuple[str, str]]:
    yield from (("left", "Left"), ("right", "Right"))


ENDPOINTS: Final[tuple[Endpoint, ...]] = (
    # 1. Low-level joints
    _e(
        "/feedback/joint",
        "pub",
        "sensor_msgs/msg/JointState",
        J,
        "0.2",
        "Positions (rad), velocities (rad/s) and efforts (Nm) of the 20 joints",
        twin="/feedback/joint_sim",
    ),
    _e(
        "/control/joint_position",
        "sub",
        "sensor_msgs/msg/JointState",
        J,
        "0.2",
        "Position targets (rad) for any subset of named joints",
        twin="/control/joint_position_sim",
        command="JointPositionCommand",
    ),
    # 2. Whole-body coordination
    _e(
        "/control/set_property",
        "srv",
        f"{RI}/srv/SetProperty",
        W,
        "0.3.0",
        "Set speed ratio, tool frames, safety level, drag, sleep, run mode, impedance",
        twin="/control/set_property_sim",
        twin_since="0.3",
    ),
    _e(
        "/control/move_robot",
        "act",
        f"{RI}/action/MoveRobot",
        W,
        "0.2",
        "Joint moves, straight-line moves, joint / end-effector streaming, stop",
        twin="/control/move_robot_sim",
    ),
    _e(
        "/feedback/robot_server_state",
        "pub",
        f"{RI}/msg/RobotServerState",
        W,
        "0.2",
        "Controller status, run mode, queue ids, motors, joints, wrenches, poses",
        twin="/feedback/robot_server_state_sim",
    ),
    _e(
        "/control/streaming_command",
        "sub",
        f"{RI}/msg/StreamingCommand",
        W,
        "0.2",
        "Frames of an open joint or end-effector stream",
        twin="/control/streaming_command_sim",
    ),
    # 3. Dexterous hands and grippers
    *(
        _e(
            f"/feedback/hand/{s}",
            "pub",
            f"{RI}/msg/HandState",
            H,
            "0.2",
            f"{S_} hand: position %, velocity %/s, current %, state per joint",
            twin=f"/feedback_sim/hand/{s}",
        )
        for s, S_ in _sides()
    ),
    *(
        _e(
            f"/control/hand/{s}",
            "sub",
            f"{RI}/msg/HandCommand",
            H,
            "0.2",
            f"{S_} hand: position / velocity / current command in %",
            twin=f"/control_sim/hand/{s}",
        )
        for s, S_ in _sides()
    ),
    *(
        _e(
            f"/feedback/gripper/{s}",
            "pub",
            f"{RI}/msg/GripperState",
            H,
            "0.2",
            f"{S_} gripper: closure % (0 open, 100 closed) and state",
            twin=f"/feedback_sim/gripper/{s}",
        )
        for s, S_ in _sides()
    ),
    *(
        _e(
            f"/control/gripper/{s}",
            "sub",
            f"{RI}/msg/GripperCommand",
            H,
            "0.2",
            f"{S_} gripper: closure command %",
            twin=f"/control_sim/gripper/{s}",
        )
        for s, S_ in _sides()
    ),
    # 4. Mobile base
    _e(
        "/mapping_node/set_map_name",
        "srv",
        f"{NI}/srv/SetMapName",
        B,
        "0.3.2",
        "Name the map that the next mapping run saves (before start_mapping)",
    ),
    _e("/mapping_node/start_mapping", "srv", "std_srvs/srv/Trigger", B, "0.3.2", "Start mapping"),
    _e(
        "/mapping_node/finish_mapping",
        "srv",
        "std_srvs/srv/Trigger",
        B,
        "0.3.2",
        "Finish mapping and save the map",
    ),
    _e(
        "/localization_node/start_localization",
        "srv",
        "std_srvs/srv/Trigger",
        B,
        "0.3.2",
        "Start localization (also runs at start-up)",
    ),
    _e(
        "/localization_node/stop_localization",
        "srv",
        "std_srvs/srv/Trigger",
        B,
        "0.3.2",
        "Stop localization",
    ),
    _e(
        "/localization_node/reset_localization",
        "srv",
        "std_srvs/srv/Trigger",
        B,
        "0.3.2",
        "Stop localization, then start it again",
    ),
    _e(
        "/localization_node/relocalization",
        "srv",
        f"{NI}/srv/SetPose",
        B,
        "0.3.2",
        "Relocalize from an initial pose guess with covariance",
    ),
    _e(
        "/map_manager/get_map_list",
        "srv",
        f"{NI}/srv/GetMapList",
        B,
        "0.3.2",
        "Names of the valid maps in the map folder",
    ),
    _e(
        "/map_manager/get_map_folder",
        "srv",
        f"{NI}/srv/GetString",
        B,
        "0.3.2",
        "The folder the maps are stored in",
    ),
    _e(
        "/map_manager/get_map_name",
        "srv",
        f"{NI}/srv/GetString",
        B,
        "0.3.2",
        "The map loaded for localization",
    ),
    _e(
        "/map_manager/get_current_map_info",
        "srv",
        f"{NI}/srv/GetMapInfo",
        B,
        "0.3.2",
        "Metadata, name and path of the loaded map",
    ),
    _e("/map_manager/load_map", "srv", f"{NI}/srv/LoadMap", B, "0.3.2", "Load a map by name"),
    _e("/map_manager/remove_map", "srv", f"{NI}/srv/DeleteMap", B, "0.3.2", "Delete a map by name"),
    _e(
        "/feedback/odom",
        "pub",
        "nav_msgs/msg/Odometry",
        B,
        "0.2",
        "Wheel odometry, frame odom, child base_footprint",
        frame_id="odom",
    ),
    _e(
        "/control/cmd_vel",
        "sub",
        "geometry_msgs/msg/Twist",
        B,
        "0.2",
        "Base velocity: linear.x [-1, 1] m/s, angular.z [-1, 1] rad/s",
        command="VelocityCommand",
    ),
    _e(
        "/feedback/omni_chassis_motors",
        "pub",
        f"{RI}/msg/OmniChassis",
        B,
        "0.2",
        "Swerve modules LF, RF, LB, RB: steering (rad) and wheel speed (m/s)",
    ),
    _e(
        "/control/omni_chassis",
        "sub",
        f"{RI}/msg/OmniChassis",
        B,
        "0.2",
        "Swerve module command: steering [-pi/2, pi/2] rad, speed [-1, 1] m/s",
        command="OmniChassisCommand",
    ),
    _e(
        "/feedback/chassis_pose",
        "pub",
        "geometry_msgs/msg/PoseStamped",
        B,
        "0.2",
        "Base pose in the map (needs navigation)",
        frame_id="map",
    ),
    _e(
        "/control/nav2_pose",
        "sub",
        "geometry_msgs/msg/PoseStamped",
        B,
        "0.2",
        "Navigate to a pose in the map, with obstacle avoidance",
        command="NavGoal",
    ),
    _e(
        "/control/ctrl_pose",
        "sub",
        "geometry_msgs/msg/PoseStamped",
        B,
        "0.2",
        "Move relative to the current pose: straight lines and turns, no avoidance",
        command="RelativeGoal",
    ),
    _e(
        "/save_charging_pose",
        "srv",
        "std_srvs/srv/Empty",
        B,
        "0.3",
        "Save the current pose as the charging pose (0.7-1 m in front of the charger)",
    ),
    _e(
        "/auto_charing",
        "act",
        f"{NI}/action/AutoCharging",
        B,
        "0.3",
        "Find the charger and dock (spelled so in the document)",
        aliases=("/auto_charging",),
    ),
    # 5. Sensors
    _e(
        "/camera/left_eye",
        "pub",
        "sensor_msgs/msg/Image",
        S,
        "0.2",
        "Head stereo, left",
        qos="image",
        frame_id="left_eye",
    ),
    _e(
        "/camera/right_eye",
        "pub",
        "sensor_msgs/msg/Image",
        S,
        "0.2",
        "Head stereo, right",
        qos="image",
        frame_id="right_eye",
    ),
    _e(
        "/camera/kfc_compressed",
        "pub",
        "sensor_msgs/msg/CompressedImage",
        S,
        "0.2",
        "Head stereo, JPEG",
        qos="image",
        frame_id="kfc_compressed",
    ),
    _e(
        "/camera/left_eye_resize",
        "pub",
        "sensor_msgs/msg/Image",
        S,
        "0.2",
        "Head stereo, left, downscaled",
        qos="image",
        frame_id="left_eye_resize",
    ),
    _e(
        "/camera/right_eye_resize",
        "pub",
        "sensor_msgs/msg/Image",
        S,
        "0.2",
        "Head stereo, right, downscaled",
        qos="image",
        frame_id="right_eye_resize",
    ),
    _e(
        "/camera/kfc_calib_data",
        "pub",
        "std_msgs/msg/String",
        S,
        "0.3",
        "Stereo calibration as JSON (ruling 19)",
        qos="sensor",
        json="StereoCalibration",
    ),
    *(
        entry
        for side, link in (("front", "front"), ("rear", "rear"))
        for entry in (
            _e(
                f"/orbbec/{side}/rgb",
                "pub",
                "sensor_msgs/msg/Image",
                S,
                "0.3",
                f"Chassis camera, {side}, colour",
                qos="image",
                frame_id=f"chassis_camera_{link}_link",
            ),
            _e(
                f"/orbbec/{side}/depth",
                "pub",
                "sensor_msgs/msg/Image",
                S,
                "0.3",
                f"Chassis camera, {side}, depth",
                qos="image",
                frame_id=f"chassis_depth_{link}_link",
            ),
            _e(
                f"/orbbec/{side}/camera_info",
                "pub",
                "sensor_msgs/msg/CameraInfo",
                S,
                "0.3",
                f"Chassis camera, {side}, intrinsics",
                qos="sensor",
                frame_id=f"chassis_camera_{link}_link",
            ),
        )
    ),
    *(
        entry
        for cam, side in (("camera_l", "left"), ("camera_r", "right"))
        for entry in (
            _e(
                f"/{cam}/color/image_rect_raw",
                "pub",
                "sensor_msgs/msg/Image",
                S,
                "0.3.0",
                f"Wrist camera, {side}, colour",
                qos="image",
                frame_id=f"{cam}_color_optical_frame",
            ),
            _e(
                f"/{cam}/depth/image_rect_raw",
                "pub",
                "sensor_msgs/msg/Image",
                S,
                "0.3.0",
                f"Wrist camera, {side}, depth",
                qos="image",
                frame_id=f"{cam}_depth_optical_frame",
            ),
            _e(
                f"/{cam}/color/camera_info",
                "pub",
                "sensor_msgs/msg/CameraInfo",
                S,
                "0.3.0",
                f"Wrist camera, {side}, intrinsics of colour and depth (sim extra, as "
                "RealSense drivers publish; not in the document)",
                qos="sensor",
                frame_id=f"{cam}_color_optical_frame",
                extra=True,
            ),
        )
    ),
    _e(
        "/imu/chassis/refined",
        "pub",
        "sensor_msgs/msg/Imu",
        S,
        "0.2",
        "Chassis IMU",
        qos="sensor",
        frame_id="imu_chassis_link",
    ),
    _e(
        "/laser_scan/front",
        "pub",
        "sensor_msgs/msg/LaserScan",
        S,
        "0.2",
        "Front lidar",
        qos="sensor",
        frame_id="laser_forward_link",
    ),
    _e(
        "/laser_scan/rear",
        "pub",
        "sensor_msgs/msg/LaserScan",
        S,
        "0.2",
        "Rear lidar",
        qos="sensor",
        frame_id="laser_back_link",
    ),
    # 6. System state
    _e(
        "/supervisor/system_status",
        "pub",
        "supervisor_interfaces/msg/SystemStatus",
        Y,
        "0.2",
        "Current and start-up system mode",
    ),
    _e(
        "/supervisor/change_system_mode",
        "act",
        "supervisor_interfaces/action/ChangeSystemMode",
        Y,
        "0.2",
        "Switch system mode (1-4), optionally as the start-up mode",
    ),
)

#: Services that change nothing: a read-only gateway (``--read-only``) and the secure
#: example's ``viewer`` role may call them.
READ_ONLY_SERVICES: Final = frozenset(
    {
        "/map_manager/get_map_list",
        "/map_manager/get_map_folder",
        "/map_manager/get_map_name",
        "/map_manager/get_current_map_info",
    }
)

BY_NAME: Final[dict[str, Endpoint]] = {n: e for e in ENDPOINTS for n in (*e.names(), *e.aliases)}


def served(profile: Profile) -> tuple[tuple[str, Endpoint], ...]:
    """The (name, endpoint) pairs a gateway serves under a names profile, aliases included."""
    out = []
    for e in ENDPOINTS:
        out.append((e.served_name(profile), e))
        out.extend((a, e) for a in e.aliases)
    return tuple(out)


def all_names() -> tuple[str, ...]:
    """The 71 names of the document: every plain name and every twin."""
    return tuple(n for e in ENDPOINTS if not e.extra for n in e.names())


def extras() -> tuple[Endpoint, ...]:
    """The endpoints served beyond the document (sim extras)."""
    return tuple(e for e in ENDPOINTS if e.extra)
