"""The ROS 2 interface packages and the standard types agree with the schemas.

The generated .msg/.srv/.action files are parsed with ROS's own parser
(rosidl_adapter); the standard types are compared with the installed rclpy classes.
"""

from __future__ import annotations

from pathlib import Path

import msgspec
import pytest

import schemas as S
from gateway.ros2 import idl

from .conftest import ROOT

parser = pytest.importorskip("rosidl_adapter.parser")

ROS_PRIMITIVE = {
    "bool": "boolean",
    "float64": "double",
    "float32": "float",
    "string": "string",
    "uint8": "uint8",
    "uint32": "uint32",
    "uint64": "uint64",
    "int32": "int32",
}


def test_packages_are_current(tmp_path: Path) -> None:
    idl.write(tmp_path)
    fresh = {
        p.relative_to(tmp_path).as_posix(): p.read_text()
        for p in tmp_path.rglob("*")
        if p.is_file()
    }
    ours = {
        p.relative_to(ROOT / "ros2").as_posix(): p.read_text()
        for p in (ROOT / "ros2").rglob("*")
        if p.is_file()
    }
    assert ours == fresh, "ros2/ is stale: run `python -m gateway.ros2.idl ros2`"


def _fields(spec: object) -> dict[str, str]:
    out = {}
    for f in spec.fields:  # type: ignore[attr-defined]
        t = f.type
        base = f"{t.pkg_name}/{t.type}" if t.pkg_name else t.type
        out[f.name] = base + ("[]" if t.is_array else "")
    return out


def _expected(cls: type, pkg: str) -> dict[str, str]:
    out = {}
    for f in msgspec.structs.fields(cls):
        if (cls.__name__, f.name) in idl.ZENOH_ONLY:
            continue
        t = idl.ros_type(cls, f, pkg)
        if (
            "/" not in t.rstrip("[]")
            and t.rstrip("[]") not in idl._PRIMITIVE.values()
            and not t.startswith(("uint", "float", "int"))
        ):
            t = f"{pkg}/{t}"  # a type of the same package
        out[idl.ROS_FIELD_NAMES.get((cls.__name__, f.name), f.name)] = t
    return out


@pytest.mark.parametrize(
    "path",
    sorted(
        p.relative_to(ROOT).as_posix()
        for p in (ROOT / "ros2").rglob("*")
        if p.suffix in (".msg", ".srv", ".action")
    ),
)
def test_ros_parser_reads_what_the_schemas_say(path: str) -> None:
    p = ROOT / path
    pkg, kind, name = p.parts[-3], p.parts[-2], p.stem
    if kind == "msg":
        spec = parser.parse_message_file(pkg, str(p))
        assert _fields(spec) == _expected(S.MESSAGES[f"{pkg}/msg/{name}"], pkg)
    elif kind == "srv":
        spec = parser.parse_service_file(pkg, str(p))
        srv = S.SERVICES[f"{pkg}/srv/{name}"]
        assert _fields(spec.request) == _expected(srv.Request, pkg)
        assert _fields(spec.response) == _expected(srv.Response, pkg)
    else:
        spec = parser.parse_action_file(pkg, str(p))
        act = S.ACTIONS[f"{pkg}/action/{name}"]
        assert _fields(spec.goal) == _expected(act.Goal, pkg)
        assert _fields(spec.result) == _expected(act.Result, pkg)
        assert _fields(spec.feedback) == _expected(act.Feedback, pkg)


# the gateway's own types (robot_gateway/msg/...) have no ROS counterpart
STANDARD = sorted(n for n in S.MESSAGES if n.split("/")[0] not in (*idl.PACKAGES, "robot_gateway"))
#: standard types of packages no wheel provides: `rgw ros2-interfaces install` builds them
BUILT = [n for n in STANDARD if n.split("/")[0] in idl.STANDARD_PACKAGES]


def _same_fields(name: str) -> None:
    from gateway.ros2.convert import ros_class

    try:
        cls = ros_class(name)
    except ImportError:
        pytest.skip(f"{name.split('/')[0]} is not installed")
    ros_fields = cls.get_fields_and_field_types()
    assert [f.name for f in msgspec.structs.fields(S.MESSAGES[name])] == list(ros_fields)


@pytest.mark.parametrize("name", [n for n in STANDARD if n not in BUILT])
def test_standard_types_match_ros(name: str) -> None:
    _same_fields(name)


@pytest.mark.parametrize("name", BUILT)
def test_built_standard_types_match_ros(name: str, ros2_interfaces: Path) -> None:
    """tf2_msgs: built (where the installed ROS lacks it) with the robot's packages."""
    _same_fields(name)


def test_the_built_standard_packages_parse_as_ros_defines_them(tmp_path: Path) -> None:
    for rel, text in idl.standard_files().items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    d = tmp_path / "tf2_msgs"
    tf = parser.parse_message_file("tf2_msgs", str(d / "msg" / "TFMessage.msg"))
    assert _fields(tf) == {"transforms": "geometry_msgs/TransformStamped[]"}
    err = parser.parse_message_file("tf2_msgs", str(d / "msg" / "TF2Error.msg"))
    assert _fields(err) == {"error": "uint8", "error_string": "string"}
    assert {c.name: c.value for c in err.constants}["TIMEOUT_ERROR"] == 5
    srv = parser.parse_service_file("tf2_msgs", str(d / "srv" / "FrameGraph.srv"))
    assert _fields(srv.request) == {} and _fields(srv.response) == {"frame_yaml": "string"}
    act = parser.parse_action_file("tf2_msgs", str(d / "action" / "LookupTransform.action"))
    assert list(_fields(act.goal)) == [
        "target_frame",
        "source_frame",
        "source_time",
        "timeout",
        "target_time",
        "fixed_frame",
        "advanced",
    ]
    assert _fields(act.result) == {
        "transform": "geometry_msgs/TransformStamped",
        "error": "tf2_msgs/TF2Error",
    }
    assert _fields(act.feedback) == {}
    assert "<name>tf2_msgs</name>" in (d / "package.xml").read_text()


def test_a_document_name_ros_forbids_is_mapped() -> None:
    """torso_pose_X_Z_RY keeps its name on Zenoh; ROS 2 allows only lowercase."""
    text = (ROOT / "ros2" / "robot_interfaces" / "msg" / "RobotServerState.msg").read_text()
    assert "float64[] torso_pose_x_z_ry" in text
    assert "torso_pose_X_Z_RY" in {f.name for f in msgspec.structs.fields(S.RobotServerState)}


def test_ros_types_carry_no_zenoh_extras() -> None:
    """Ruling 10: success/message exist on Zenoh only; the ROS SetProperty is the document's."""
    text = (ROOT / "ros2" / "robot_interfaces" / "srv" / "SetProperty.srv").read_text()
    assert text.split("---")[1].split() == ["uint64", "request_id"]
    assert {"success", "message"} <= set(S.SetProperty_Response.__struct_fields__)
