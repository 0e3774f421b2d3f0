"""The ROS 2 interface packages are exactly the document's; the standard types agree
with the schemas.

The generated .msg/.srv/.action files are parsed with ROS's own parser
(rosidl_adapter) and compared, field by field, with the document's field lists kept in
the repository (tests/data/document_ros_types.json, transcribed from the document, not
from the schemas); so are the built rclpy classes. The standard types are compared with
the installed rclpy classes.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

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


#: The document's field lists of the robot's own types, transcribed by hand into the
#: repository (not derived from the schemas): tests/data/document_ros_types.json.
DOCUMENT: dict[str, Any] = {
    k: v
    for k, v in json.loads(
        (ROOT / "tests" / "data" / "document_ros_types.json").read_text(encoding="utf-8")
    ).items()
    if not k.startswith("_")
}
PARTS = {
    "msg": ("fields",),
    "srv": ("request", "response"),
    "action": ("goal", "result", "feedback"),
}
GENERATED = sorted(
    p.relative_to(ROOT).as_posix()
    for p in (ROOT / "ros2").rglob("*")
    if p.suffix in (".msg", ".srv", ".action")
)


def _type_name(path: str) -> str:
    p = Path(path)
    return f"{p.parts[-3]}/{p.parts[-2]}/{p.stem}"


def _document(type_name: str, part: str) -> list[tuple[str, str]]:
    return [(name, t) for t, name in DOCUMENT[type_name][part]]


def test_every_generated_type_has_the_documents_field_list() -> None:
    assert {_type_name(p) for p in GENERATED} == set(DOCUMENT)


@pytest.mark.parametrize("path", GENERATED)
def test_generated_types_are_exactly_the_documents(path: str) -> None:
    """Every field, in order, with its type, and no field the document does not have
    (ruling 10: the extras the server adds live on Zenoh only)."""
    p = ROOT / path
    pkg, kind, name = p.parts[-3], p.parts[-2], p.stem
    type_name = f"{pkg}/{kind}/{name}"
    specs: dict[str, Any]
    if kind == "msg":
        specs = {"fields": parser.parse_message_file(pkg, str(p))}
    elif kind == "srv":
        spec = parser.parse_service_file(pkg, str(p))
        specs = {"request": spec.request, "response": spec.response}
    else:
        spec = parser.parse_action_file(pkg, str(p))
        specs = {"goal": spec.goal, "result": spec.result, "feedback": spec.feedback}
    for part in PARTS[kind]:
        got = list(_fields(specs[part]).items())
        assert got == _document(type_name, part), f"{type_name} {part}"


@pytest.mark.parametrize("type_name", sorted(DOCUMENT))
def test_built_types_are_exactly_the_documents(type_name: str, ros2_interfaces: Path) -> None:
    """What a ROS client imports (the built rclpy classes) has the document's fields."""
    import importlib

    pkg, kind, name = type_name.split("/")
    cls = getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    if kind == "msg":
        classes = {"fields": cls}
    elif kind == "srv":
        classes = {"request": cls.Request, "response": cls.Response}
    else:
        classes = {"goal": cls.Goal, "result": cls.Result, "feedback": cls.Feedback}
    for part, c in classes.items():
        got = list(c.get_fields_and_field_types())
        assert got == [n for n, _ in _document(type_name, part)], f"{type_name} {part}"


def test_the_schemas_zenoh_extras_are_what_the_ros_types_leave_out() -> None:
    """Each field a schema has beyond the document is named Zenoh-only (ruling 10), and
    nothing the document has is left out of ROS."""
    for type_name, entry in DOCUMENT.items():
        kind = type_name.split("/")[1]
        structs: dict[str, Any]
        if kind == "msg":
            structs = {"fields": S.MESSAGES[type_name]}
        elif kind == "srv":
            srv = S.SERVICES[type_name]
            structs = {"request": srv.Request, "response": srv.Response}
        else:
            act = S.ACTIONS[type_name]
            structs = {"goal": act.Goal, "result": act.Result, "feedback": act.Feedback}
        for part, cls in structs.items():
            documented = {n for _, n in entry[part]}
            for f in msgspec.structs.fields(cls):
                ros_name = idl.ROS_FIELD_NAMES.get((cls.__name__, f.name), f.name)
                extra = (cls.__name__, f.name) in idl.ZENOH_ONLY
                assert (ros_name in documented) != extra, f"{type_name} {part}: {f.name}"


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
    """Ruling 10: success/message exist on Zenoh only; the ROS SetProperty is the
    document's, and so are MoveRobot's result (no message) and feedback (none) and
    AutoCharging's result (no message)."""
    ros = ROOT / "ros2"
    text = (ros / "robot_interfaces" / "srv" / "SetProperty.srv").read_text()
    assert text.split("---")[1].split() == ["uint64", "request_id"]
    assert {"success", "message"} <= set(S.SetProperty_Response.__struct_fields__)
    _, result, feedback = (
        (ros / "robot_interfaces" / "action" / "MoveRobot.action").read_text().split("---")
    )
    assert result.split() == ["bool", "success", "uint64", "request_id"]
    assert feedback.split() == []
    assert "message" in S.MoveRobot_Result.__struct_fields__
    text = (ros / "nav_interfaces" / "action" / "AutoCharging.action").read_text()
    assert text.split("---")[1].split() == ["bool", "result"]
