"""Every validation rule has a failing case, and its message names the field and rule."""

from __future__ import annotations

import math

import msgspec
import pytest

import schemas as S
from gateway.transport import CODEC, PayloadError

NAN = float("nan")
Q = [1.0, 0.0, 0.0, 0.0]  # w first, for arm poses
POSE = [0.4, 0.2, 0.3, *Q]

CASES: list[tuple[str, type, dict, str, str, str]] = [
    # id, type, payload, field, code, words in the message
    (
        "unknown field",
        S.MoveRobot_Goal,
        {"type": "StopMove", "motion_group": "Torso", "x": 1},
        "x",
        "unknown_field",
        "unknown field",
    ),
    (
        "missing field",
        S.MoveRobot_Goal,
        {"type": "MoveJoint", "target": [0.0] * 7},
        "motion_group",
        "missing_field",
        "required for MoveJoint",
    ),
    (
        "empty group (ROS's default goal)",
        S.MoveRobot_Goal,
        {"type": "MoveLine", "motion_group": "", "target": POSE},
        "motion_group",
        "missing_field",
        "required for MoveLine",
    ),
    (
        "wrong type",
        S.MoveRobot_Goal,
        {"type": "MoveJoint", "motion_group": "Torso", "target": ["a", 0, 0]},
        "target[0]",
        "wrong_type",
        "Expected `float`",
    ),
    (
        "nested wrong type",
        S.JointPositionCommand,
        {"header": {"stamp": {"sec": "now"}}},
        "header.stamp.sec",
        "wrong_type",
        "Expected `int`",
    ),
    (
        "move type enum",
        S.MoveRobot_Goal,
        {"type": "Jump", "motion_group": "Torso"},
        "type",
        "bad_enum",
        "'MoveJoint'",
    ),
    (
        "group enum",
        S.MoveRobot_Goal,
        {"type": "StopMove", "motion_group": "Legs"},
        "motion_group",
        "bad_enum",
        "'WholeBody'",
    ),
    (
        "MoveJoint length",
        S.MoveRobot_Goal,
        {"type": "MoveJoint", "motion_group": "Primary", "target": [0.0] * 6},
        "target",
        "bad_length",
        "MoveJoint on Primary needs 7 values, got 6",
    ),
    (
        "MoveJoint WholeBody length",
        S.MoveRobot_Goal,
        {"type": "MoveJoint", "motion_group": "WholeBody", "target": [0.0] * 14},
        "target",
        "bad_length",
        "needs 20",
    ),
    (
        "MoveJoint range",
        S.MoveRobot_Goal,
        {"type": "MoveJoint", "motion_group": "Torso", "target": [0.0, 3.5, 0.0]},
        "target[1]",
        "out_of_range",
        "[-pi, pi]",
    ),
    (
        "MoveLine group",
        S.MoveRobot_Goal,
        {"type": "MoveLine", "motion_group": "WholeBody", "target": POSE},
        "motion_group",
        "bad_enum",
        "MoveLine takes",
    ),
    (
        "MoveLine BothArms length",
        S.MoveRobot_Goal,
        {"type": "MoveLine", "motion_group": "BothArms", "target": POSE},
        "target",
        "bad_length",
        "needs 14",
    ),
    (
        "MoveLine quaternion",
        S.MoveRobot_Goal,
        {"type": "MoveLine", "motion_group": "Primary", "target": [0.4, 0.2, 0.3, 1, 0, 0, 0.1]},
        "target[3:7]",
        "not_unit_quaternion",
        "unit norm",
    ),
    (
        "MoveLine second pose quaternion",
        S.MoveRobot_Goal,
        {
            "type": "MoveLine",
            "motion_group": "BothArms",
            "target": [*POSE, 0.4, -0.2, 0.3, 0, 0, 0, 0],
        },
        "target[10:14]",
        "not_unit_quaternion",
        "norm 0",
    ),
    (
        "streaming start target",
        S.MoveRobot_Goal,
        {"type": "StartJointStreaming", "motion_group": "Primary", "target": [0.0] * 7},
        "target",
        "bad_length",
        "must be empty",
    ),
    (
        "EE streaming group",
        S.MoveRobot_Goal,
        {"type": "StartEEPoseStreaming", "motion_group": "Torso"},
        "motion_group",
        "bad_enum",
        "StartEEPoseStreaming takes",
    ),
    (
        "property type",
        S.SetProperty_Request,
        {"property_type": "Turbo", "value": "1"},
        "property_type",
        "bad_enum",
        "'SpeedRatio'",
    ),
    (
        "SpeedRatio range",
        S.SetProperty_Request,
        {"property_type": "SpeedRatio", "value": "1.5"},
        "value",
        "out_of_range",
        "[0.01, 1]",
    ),
    (
        "SpeedRatio number",
        S.SetProperty_Request,
        {"property_type": "SpeedRatio", "value": "fast"},
        "value",
        "wrong_type",
        "not a number",
    ),
    (
        "SpeedRatio nan",
        S.SetProperty_Request,
        {"property_type": "SpeedRatio", "value": "nan"},
        "value",
        "not_finite",
        "finite",
    ),
    (
        "SafeLevel range",
        S.SetProperty_Request,
        {"property_type": "SafeLevel", "value": "0.05"},
        "value",
        "out_of_range",
        "[0.1, 1]",
    ),
    (
        "Tcp length",
        S.SetProperty_Request,
        {"property_type": "TcpPrimary", "value": "0, 0, 0.1"},
        "value",
        "bad_length",
        "7 numbers",
    ),
    (
        "Tcp quaternion",
        S.SetProperty_Request,
        {"property_type": "TcpSecondary", "value": "0, 0, 0.1, 2, 0, 0, 0"},
        "value",
        "not_unit_quaternion",
        "unit norm",
    ),
    (
        "ClearError value",
        S.SetProperty_Request,
        {"property_type": "ClearError", "value": "x"},
        "value",
        "bad_value",
        "empty string",
    ),
    (
        "EnableDrag flag",
        S.SetProperty_Request,
        {"property_type": "EnableDrag", "value": "yes"},
        "value",
        "bad_enum",
        '"1" or "0"',
    ),
    (
        "SwitchRunMode",
        S.SetProperty_Request,
        {"property_type": "SwitchRunMode", "value": "4"},
        "value",
        "bad_enum",
        "3 (Cartesian impedance)",
    ),
    (
        "JointStiffness length",
        S.SetProperty_Request,
        {"property_type": "JointStiffness", "value": "50, 50, 10"},
        "value",
        "bad_length",
        "one value or 14",
    ),
    (
        "JointDamping negative",
        S.SetProperty_Request,
        {"property_type": "JointDamping", "value": "-1"},
        "value",
        "out_of_range",
        ">= 0",
    ),
    (
        "CartStiffness negative",
        S.SetProperty_Request,
        {"property_type": "CartStiffness", "value": "-200"},
        "value",
        "out_of_range",
        ">= 0",
    ),
    (
        "joint name",
        S.JointPositionCommand,
        {"name": ["ELBOW"], "position": [0.1]},
        "name[0]",
        "unknown_name",
        "unknown joint 'ELBOW'",
    ),
    (
        "joint duplicate",
        S.JointPositionCommand,
        {"name": ["NECK1", "NECK1"], "position": [0.1, 0.2]},
        "name[1]",
        "duplicate",
        "twice",
    ),
    (
        "joint lengths",
        S.JointPositionCommand,
        {"name": ["NECK1", "NECK2"], "position": [0.1]},
        "position",
        "bad_length",
        "one value per name",
    ),
    (
        "joint range",
        S.JointPositionCommand,
        {"name": ["NECK1"], "position": [4.0]},
        "position[0]",
        "out_of_range",
        "[-pi, pi]",
    ),
    (
        "joint empty",
        S.JointPositionCommand,
        {"name": [], "position": []},
        "name",
        "bad_length",
        "at least one",
    ),
    (
        "joint velocity",
        S.JointPositionCommand,
        {"name": ["NECK1"], "position": [0.1], "velocity": [1.0]},
        "velocity",
        "not_allowed",
        "must be empty",
    ),
    (
        "stream id",
        S.StreamingCommand,
        {"request_id": 0, "position": [0.0] * 7},
        "request_id",
        "out_of_range",
        ">= 1",
    ),
    (
        "stream length",
        S.StreamingCommand,
        {"request_id": 3, "position": [0.0] * 5},
        "position",
        "bad_length",
        "3 or 7 or 14 or 20",
    ),
    (
        "hand name",
        S.HandCommand,
        {"name": ["PINKY"], "mode": 0, "value": [1]},
        "name[0]",
        "unknown_name",
        "unknown hand joint",
    ),
    (
        "hand duplicate spelling",
        S.HandCommand,
        {"name": ["THUMB MCP", "thumbmcp"], "mode": 0, "value": [1, 2]},
        "name[1]",
        "duplicate",
        "twice",
    ),
    (
        "hand mode",
        S.HandCommand,
        {"name": ["INDEX MCP"], "mode": 3, "value": [1]},
        "mode",
        "bad_enum",
        "0, 1, 2",
    ),
    (
        "hand position range",
        S.HandCommand,
        {"name": ["INDEX MCP"], "mode": 0, "value": [-5]},
        "value[0]",
        "out_of_range",
        "[0, 100]",
    ),
    (
        "hand velocity range",
        S.HandCommand,
        {"name": ["INDEX MCP"], "mode": 1, "value": [150]},
        "value[0]",
        "out_of_range",
        "[-100, 100]",
    ),
    (
        "hand lengths",
        S.HandCommand,
        {"name": ["INDEX MCP", "RING MCP"], "mode": 2, "value": [1]},
        "value",
        "bad_length",
        "one value per name",
    ),
    (
        "gripper name",
        S.GripperCommand,
        {"name": ["THUMB"], "position": [50]},
        "name[0]",
        "unknown_name",
        "FINGER",
    ),
    (
        "gripper range",
        S.GripperCommand,
        {"position": [101]},
        "position[0]",
        "out_of_range",
        "[0, 100]",
    ),
    ("gripper length", S.GripperCommand, {"position": []}, "position", "bad_length", "one closure"),
    (
        "cmd_vel range",
        S.VelocityCommand,
        {"linear": {"x": 1.5}},
        "linear.x",
        "out_of_range",
        "[-1, 1] m/s",
    ),
    (
        "cmd_vel angular",
        S.VelocityCommand,
        {"angular": {"z": -2}},
        "angular.z",
        "out_of_range",
        "rad/s",
    ),
    (
        "cmd_vel lateral",
        S.VelocityCommand,
        {"linear": {"y": 0.1}},
        "linear.y",
        "not_allowed",
        "linear.x and angular.z only",
    ),
    (
        "omni length",
        S.OmniChassisCommand,
        {"position": [0, 0, 0], "speed": [0, 0, 0, 0]},
        "position",
        "bad_length",
        "needs 4",
    ),
    (
        "omni steer range",
        S.OmniChassisCommand,
        {"position": [0, 0, 2.0, 0], "speed": [0, 0, 0, 0]},
        "position[2]",
        "out_of_range",
        "rad",
    ),
    (
        "omni speed range",
        S.OmniChassisCommand,
        {"position": [0, 0, 0, 0], "speed": [0, 1.1, 0, 0]},
        "speed[1]",
        "out_of_range",
        "m/s",
    ),
    (
        "nav frame",
        S.NavGoal,
        {"header": {"frame_id": "odom"}},
        "header.frame_id",
        "bad_value",
        "map frame",
    ),
    (
        "nav quaternion",
        S.NavGoal,
        {"pose": {"orientation": {"w": 0.5}}},
        "pose.orientation",
        "not_unit_quaternion",
        "unit norm",
    ),
    (
        "nav z",
        S.NavGoal,
        {"pose": {"position": {"z": 0.2}}},
        "pose.position.z",
        "not_allowed",
        "floor",
    ),
    (
        "nav tilt",
        S.RelativeGoal,
        {"pose": {"orientation": {"x": 0.7071068, "w": 0.7071068}}},
        "pose.orientation",
        "not_allowed",
        "about z only",
    ),
    (
        "map name empty",
        S.SetMapName_Request,
        {"map_name": ""},
        "map_name",
        "bad_value",
        "not be empty",
    ),
    (
        "map name escape",
        S.LoadMap_Request,
        {"map_name": "../etc/passwd"},
        "map_name",
        "bad_value",
        "letters, digits and underscore",
    ),
    (
        "map name long",
        S.DeleteMap_Request,
        {"map_name": "a" * 65},
        "map_name",
        "bad_value",
        "at most 64",
    ),
    (
        "relocalization covariance",
        S.SetPose_Request,
        {"pose": {"covariance": [0.1] * 6}},
        "pose.covariance",
        "bad_length",
        "needs 36",
    ),
    (
        "relocalization quaternion",
        S.SetPose_Request,
        {"pose": {"pose": {"orientation": {"w": 2}}}},
        "pose.pose.orientation",
        "not_unit_quaternion",
        "unit norm",
    ),
    (
        "system mode",
        S.ChangeSystemMode_Goal,
        {"target_mode": {"mode": 99}},
        "target_mode.mode",
        "bad_enum",
        "1, 2, 3, 4",
    ),
    (
        "system mode name",
        S.ChangeSystemMode_Goal,
        {"target_mode": {"mode": 3, "mode_name": "ACT"}},
        "target_mode.mode_name",
        "bad_value",
        "'MAPPING'",
    ),
    ("goal id", S.GetResultRequest, {"goal_id": "xyz"}, "goal_id", "bad_value", "32 lowercase"),
]


@pytest.mark.parametrize(
    ("type_", "payload", "field", "code", "words"),
    [c[1:] for c in CASES],
    ids=[c[0] for c in CASES],
)
@pytest.mark.parametrize("fmt", ["json", "msgpack"])
def test_rule(type_: type, payload: dict, field: str, code: str, words: str, fmt: str) -> None:
    wire = msgspec.json.encode(payload) if fmt == "json" else msgspec.msgpack.encode(payload)
    with pytest.raises(PayloadError) as exc:
        CODEC.decode(wire, type_, fmt)  # type: ignore[arg-type]
    e = exc.value
    assert (e.field, e.code) == (field, code), e.message
    assert words in e.message
    assert e.message.startswith(field)


NAN_CASES = [
    (
        S.MoveRobot_Goal,
        {"type": "MoveJoint", "motion_group": "Torso", "target": [0, NAN, 0]},
        "target[1]",
    ),
    (
        S.MoveRobot_Goal,
        {"type": "MoveLine", "motion_group": "Torso", "target": [0, 0, math.inf]},
        "target[2]",
    ),
    (S.JointPositionCommand, {"name": ["NECK1"], "position": [NAN]}, "position[0]"),
    (S.StreamingCommand, {"request_id": 1, "position": [0.0] * 6 + [NAN]}, "position[6]"),
    (S.HandCommand, {"name": ["INDEX MCP"], "mode": 1, "value": [NAN]}, "value[0]"),
    (S.GripperCommand, {"position": [NAN]}, "position[0]"),
    (S.VelocityCommand, {"linear": {"x": NAN}}, "linear.x"),
    (S.VelocityCommand, {"angular": {"x": -math.inf}}, "angular.x"),
    (S.OmniChassisCommand, {"position": [0, 0, 0, NAN], "speed": [0] * 4}, "position[3]"),
    (S.NavGoal, {"pose": {"position": {"x": NAN}}}, "pose.position.x"),
    (S.RelativeGoal, {"pose": {"orientation": {"z": NAN}}}, "pose.orientation[2]"),
    (S.SetPose_Request, {"pose": {"covariance": [0.0] * 35 + [NAN]}}, "pose.covariance[35]"),
]


@pytest.mark.parametrize(
    ("type_", "payload", "field"), NAN_CASES, ids=[f"{t.__name__}:{f}" for t, _, f in NAN_CASES]
)
def test_non_finite_numbers_are_refused(type_: type, payload: dict, field: str) -> None:
    with pytest.raises(PayloadError) as exc:
        CODEC.decode(msgspec.msgpack.encode(payload), type_, "msgpack")  # type: ignore[arg-type]
    assert exc.value.field == field
    assert exc.value.code == "not_finite"
    assert "finite" in exc.value.message


def test_malformed_payload() -> None:
    with pytest.raises(PayloadError) as exc:
        CODEC.decode(b"{not json", S.MoveRobot_Goal, "json")
    assert exc.value.code == "malformed"


def test_python_construction_checks_too() -> None:
    with pytest.raises(S.CommandError, match="target: MoveJoint on Torso needs 3 values"):
        S.MoveRobot_Goal(type="MoveJoint", motion_group="Torso", target=[0.0])


@pytest.mark.parametrize(
    "payload", [{"type": "StopMove"}, {"type": "StopMove", "motion_group": ""}]
)
def test_stop_move_needs_no_group(payload: dict) -> None:
    """Ruling 24: StopMove stops the whole robot; over ROS its group is "" by default."""
    goal = CODEC.decode(msgspec.json.encode(payload), S.MoveRobot_Goal, "json")
    assert (goal.type, goal.motion_group, goal.target) == ("StopMove", "", [])


def test_property_values_parse() -> None:
    p = S.parse_property
    assert p("SpeedRatio", "0.5") == 0.5
    assert p("EnableDrag", "1") is True
    assert p("SwitchRunMode", "3") == 3
    assert p("ClearError", "") is None
    assert p("JointStiffness", ", ".join(["50"] * 14)) == (50.0,) * 14
    # A quaternion within the tolerance is normalised before use.
    tcp = p("TcpPrimary", "0, 0, 0.1, 1.0005, 0, 0, 0")
    assert isinstance(tcp, tuple) and tcp[3] == 1.0


def test_hand_names_accept_both_spellings() -> None:
    cmd = S.HandCommand(name=["thumbmcp", "Index Mcp", "LITTLEMCP"], mode=0, value=[1, 2, 3])
    assert cmd.canonical_names() == ["THUMB MCP", "INDEX MCP", "LITTLE MCP"]


def test_a_hand_command_without_names_addresses_the_six_joints() -> None:
    """The document: ``name`` defaults to the six joints; ``value`` then has six entries."""
    cmd = CODEC.decode(
        CODEC.encode({"mode": 0, "value": [10, 20, 30, 40, 50, 60]}, "json"),
        S.HandCommand,
        "json",
    )
    assert cmd.canonical_names() == list(S.HAND_JOINTS)
    with pytest.raises(PayloadError) as exc:
        CODEC.decode(CODEC.encode({"mode": 0, "value": [10, 20]}, "json"), S.HandCommand, "json")
    assert exc.value.code == "bad_length" and exc.value.field == "value"


@pytest.mark.parametrize(
    ("cov", "code", "field"),
    [
        (
            [0.1, 0.05] + [0.0] * 4 + [0.0] + [0.1] + [0.0] * 28,
            "not_symmetric",
            "pose.covariance[1]",
        ),
        ([-0.1] + [0.0] * 35, "not_psd", "pose.covariance"),
    ],
)
def test_a_relocalization_covariance_must_be_a_covariance(
    cov: list[float], code: str, field: str
) -> None:
    """A covariance that is not symmetric, or not positive semi-definite, names the
    field and the rule (code, rule, field: the order of every error)."""
    with pytest.raises(S.CommandError) as exc:
        S.SetPose_Request(pose=S.PoseWithCovariance(covariance=cov))
    assert (exc.value.code, exc.value.field) == (code, field)
    assert "must be" in exc.value.rule
