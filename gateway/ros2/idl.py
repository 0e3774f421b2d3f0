"""ROS 2 interface packages (msg, srv, action files) generated from the schemas.

    python -m gateway.ros2.idl ros2/        # writes ros2/<package>/...

The robot's own types live in ``robot_interfaces``, ``nav_interfaces`` and
``supervisor_interfaces`` (the package names the document uses). Python types map to
ROS types (``float`` -> float64, ``str`` -> string, ``bytes`` -> uint8[], nested Structs
-> their registered type); integers and the document's float32 fields are named in
``FIELD_TYPES``. Build them with ``rgw ros2-interfaces install`` (:mod:`.build`: CMake
against the pip wheels) or with colcon in a ROS 2 workspace.
"""

from __future__ import annotations

import sys
import typing
from pathlib import Path
from typing import Final

import msgspec

from schemas import ACTIONS, MESSAGES, SERVICES, TFMessage

PACKAGES: Final = ("robot_interfaces", "nav_interfaces", "supervisor_interfaces")

#: Standard ROS packages the gateway's topics need that the ``ros-kilted-*`` wheels do
#: not provide: built by ``rgw ros2-interfaces install`` where the installed ROS lacks
#: them (a ROS installation has them, so they are not in ``ros2/``'s colcon workspace).
STANDARD_PACKAGES: Final = ("tf2_msgs",)

#: Field types that the Python types do not tell: integers, and the document's float32.
FIELD_TYPES: Final[dict[tuple[str, str], str]] = {
    ("RobotServerState", "timestamp"): "uint64",
    ("RobotServerState", "latest_queued_id"): "uint64",
    ("RobotServerState", "latest_finished_id"): "uint64",
    ("RobotServerState", "latest_errordrop_id"): "uint64",
    ("RobotServerState", "motor_error_code"): "uint8[]",
    ("StreamingCommand", "request_id"): "uint64",
    ("StreamingCommand", "position"): "float32[]",
    ("MoveRobot_Goal", "target"): "float32[]",
    ("MoveRobot_Result", "request_id"): "uint64",
    ("MoveRobot_Feedback", "request_id"): "uint64",
    ("MoveRobot_Feedback", "progress"): "float32",
    ("SetProperty_Response", "request_id"): "uint64",
    ("HandState", "state"): "uint8[]",
    ("HandCommand", "mode"): "uint8",
    ("GripperState", "state"): "uint8[]",
    ("GripperCommand", "state"): "uint8[]",
    ("SystemMode", "mode"): "uint8",
    ("ChangeSystemMode_Feedback", "progress"): "float32",
}

#: Fields the server adds on Zenoh only (ruling 10): the ROS types stay exactly as the
#: document defines them, so a ROS client written for the real robot works unchanged.
#: MoveRobot's feedback has no field in the document: its ROS feedback is empty (a ROS
#: client still sees that a goal is alive); MoveRobot's and AutoCharging's results have
#: no ``message`` there (the reason a goal failed is on Zenoh and in the bridge's log).
ZENOH_ONLY: Final[frozenset[tuple[str, str]]] = frozenset(
    {
        ("SetProperty_Response", "success"),
        ("SetProperty_Response", "message"),
        ("MoveRobot_Result", "message"),
        ("MoveRobot_Feedback", "request_id"),
        ("MoveRobot_Feedback", "progress"),
        ("MoveRobot_Feedback", "state"),
        ("AutoCharging_Result", "message"),
    }
)

#: Field names the document spells in ways ROS does not allow (lowercase only there).
ROS_FIELD_NAMES: Final[dict[tuple[str, str], str]] = {
    ("RobotServerState", "torso_pose_X_Z_RY"): "torso_pose_x_z_ry",
}

_NAMES: Final = {cls: name for name, cls in MESSAGES.items()}
_PRIMITIVE: Final = {bool: "bool", float: "float64", str: "string", int: "int64"}


def ros_type(owner: type, field: msgspec.structs.FieldInfo, package: str) -> str:
    """The ROS type of a Struct field, as written in a .msg file of ``package``."""
    override = FIELD_TYPES.get((owner.__name__, field.name))
    if override is not None:
        return override
    t = field.type
    suffix = ""
    if typing.get_origin(t) is list:
        (t,) = typing.get_args(t)
        suffix = "[]"
    if typing.get_origin(t) is typing.Literal:  # an enum of strings: a string in ROS
        t = type(typing.get_args(t)[0])
    if t is bytes:
        return "uint8[]"
    if t in _PRIMITIVE:
        if t is int:
            raise TypeError(f"{owner.__name__}.{field.name}: name its integer type in FIELD_TYPES")
        return _PRIMITIVE[t] + suffix
    if isinstance(t, type) and t in _NAMES:
        pkg, _, name = _NAMES[t].split("/")
        return (name if pkg == package else f"{pkg}/{name}") + suffix
    raise TypeError(f"{owner.__name__}.{field.name}: no ROS type for {t!r}")


def _block(cls: type, package: str) -> str:
    lines = []
    for f in msgspec.structs.fields(cls):
        if (cls.__name__, f.name) in ZENOH_ONLY:
            continue
        name = ROS_FIELD_NAMES.get((cls.__name__, f.name), f.name)
        lines.append(f"{ros_type(cls, f, package)} {name}")
    return "\n".join(lines)


def _header(cls: type) -> str:
    doc = " ".join((cls.__doc__ or "").split())
    return f"# {doc}\n" if doc else ""


def files() -> dict[str, str]:
    """Every file of the interface packages: relative path -> text."""
    out: dict[str, str] = {}
    deps: dict[str, set[str]] = {p: set() for p in PACKAGES}

    def note(pkg: str, text: str) -> None:
        for line in text.splitlines():
            if line and not line.startswith("#") and "/" in line.split()[0]:
                deps[pkg].add(line.split("/")[0])

    for name, cls in MESSAGES.items():
        pkg, _, base = name.split("/")
        if pkg in PACKAGES:
            body = _block(cls, pkg)
            note(pkg, body)
            out[f"{pkg}/msg/{base}.msg"] = _header(cls) + body + "\n"
    for name, srv in SERVICES.items():
        pkg, _, base = name.split("/")
        if pkg in PACKAGES:
            req, resp = _block(srv.Request, pkg), _block(srv.Response, pkg)
            note(pkg, req + "\n" + resp)
            out[f"{pkg}/srv/{base}.srv"] = _header(srv.Request) + req + "\n---\n" + resp + "\n"
    for name, act in ACTIONS.items():
        pkg, _, base = name.split("/")
        if pkg in PACKAGES:
            g, r, f = (_block(c, pkg) for c in (act.Goal, act.Result, act.Feedback))
            note(pkg, "\n".join((g, r, f)))
            deps[pkg].add("action_msgs")
            out[f"{pkg}/action/{base}.action"] = (
                _header(act.Goal) + g + "\n---\n" + r + "\n---\n" + f + "\n"
            )
    for pkg in PACKAGES:
        interfaces = sorted(p.split("/", 1)[1] for p in out if p.startswith(pkg + "/"))
        dep = sorted(deps[pkg] - {pkg})
        out[f"{pkg}/package.xml"] = _package_xml(pkg, dep)
        out[f"{pkg}/CMakeLists.txt"] = _cmake(pkg, interfaces, dep)
    return out


_ROBOT_DESCRIPTION: Final = """Interfaces of the robot's V0.4.0 secondary-development interface
    (generated by robot-gateway from its schemas)."""


def _package_xml(
    pkg: str, deps: list[str], version: str = "0.4.0", description: str = _ROBOT_DESCRIPTION
) -> str:
    depends = "".join(f"  <depend>{d}</depend>\n" for d in deps)
    return f"""<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>{pkg}</name>
  <version>{version}</version>
  <description>
    {description}
  </description>
  <maintainer email="robot-gateway@example.com">robot-gateway</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
{depends}  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
"""


def _cmake(pkg: str, interfaces: list[str], deps: list[str]) -> str:
    finds = "".join(f"find_package({d} REQUIRED)\n" for d in deps)
    files_ = "".join(f'  "{i}"\n' for i in interfaces)
    dep_line = f"  DEPENDENCIES {' '.join(deps)}\n" if deps else ""
    return f"""cmake_minimum_required(VERSION 3.8)
project({pkg})

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
{finds}
rosidl_generate_interfaces(${{PROJECT_NAME}}
{files_}{dep_line})

ament_export_dependencies(rosidl_default_runtime)
ament_package()
"""


# --- tf2_msgs, where the installed ROS lacks it ------------------------------------------
# The standard package's four interfaces, so that any ROS tool (tf2_ros's buffer server
# and client, rosbag2, RViz) finds what it expects. TFMessage comes from the schemas (what
# the gateway publishes); the other three the gateway does not use, written here as ROS
# defines them.

_TF2_ERROR: Final = """# An error of a tf2 lookup.
uint8 NO_ERROR = 0
uint8 LOOKUP_ERROR = 1
uint8 CONNECTIVITY_ERROR = 2
uint8 EXTRAPOLATION_ERROR = 3
uint8 INVALID_ARGUMENT_ERROR = 4
uint8 TIMEOUT_ERROR = 5
uint8 TRANSFORM_ERROR = 6

uint8 error
string error_string
"""

_FRAME_GRAPH: Final = """# The frame graph of a tf2 buffer, as YAML.
---
string frame_yaml
"""

_LOOKUP_TRANSFORM: Final = """# A transform lookup served by a tf2 buffer server.
# Simple API
string target_frame
string source_frame
builtin_interfaces/Time source_time
builtin_interfaces/Duration timeout

# Advanced API
builtin_interfaces/Time target_time
string fixed_frame

# Whether or not to use the advanced API
bool advanced

---
geometry_msgs/TransformStamped transform
tf2_msgs/TF2Error error
---
"""


def standard_files() -> dict[str, str]:
    """Every file of :data:`STANDARD_PACKAGES`: relative path -> text."""
    deps = ["action_msgs", "builtin_interfaces", "geometry_msgs"]
    interfaces = {
        "msg/TF2Error.msg": _TF2_ERROR,
        "msg/TFMessage.msg": _header(TFMessage) + _block(TFMessage, "tf2_msgs") + "\n",
        "srv/FrameGraph.srv": _FRAME_GRAPH,
        "action/LookupTransform.action": _LOOKUP_TRANSFORM,
    }
    out = {f"tf2_msgs/{rel}": text for rel, text in interfaces.items()}
    out["tf2_msgs/package.xml"] = _package_xml(
        "tf2_msgs",
        deps,
        version="0.42.0",
        description="Messages for tf2 (the standard package, generated by robot-gateway "
        "where the installed ROS lacks it).",
    )
    out["tf2_msgs/CMakeLists.txt"] = _cmake("tf2_msgs", sorted(interfaces), deps)
    return out


def write(root: Path) -> list[Path]:
    written = []
    for rel, text in files().items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    root = Path(args[0] if args else "ros2")
    n = len(write(root))
    print(f"wrote {n} files under {root}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
