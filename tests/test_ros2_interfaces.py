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


@pytest.mark.parametrize("name", STANDARD)
def test_standard_types_match_ros(name: str) -> None:
    from gateway.ros2.convert import ros_class

    try:
        cls = ros_class(name)
    except ImportError:
        pytest.skip(f"{name.split('/')[0]} is not installed")
    ros_fields = cls.get_fields_and_field_types()
    assert [f.name for f in msgspec.structs.fields(S.MESSAGES[name])] == list(ros_fields)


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
