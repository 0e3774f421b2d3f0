"""Section 4, maps, localization and navigation: the map services that change nothing,
refusals of unsafe map names and bad goals, the pose in the map, and the supervisor's
rule that a node's services answer only in a mode that runs it (ruling 11)."""

from __future__ import annotations

import json

from schemas import MAP_NAME_RE

from ..transport.errors import ServiceError
from .context import Context
from .fields import frame, messages, ros_quaternion
from .registry import CheckFailed, Skip, check

B = "4. Mobile base"
POSE = "/feedback/chassis_pose"
MAPPING_MODE = 3


def _call(ctx: Context, name: str) -> object:
    ctx.need(name)
    try:
        return ctx.robot.call(name, timeout=ctx.options.timeout)
    except ServiceError as e:
        if e.code == "unavailable":
            raise Skip(f"unavailable: {e.message}") from None
        raise CheckFailed(f"{name}: [{e.code}] {e.message}") from None


@check("maps.list", f"{B} (get_map_list); ruling 12")
def map_list(ctx: Context) -> str:
    """get_map_list answers with names that follow the map-name rule."""
    r = _call(ctx, "/map_manager/get_map_list")
    names = list(getattr(r, "map_list", []))
    bad = [n for n in names if not MAP_NAME_RE.fullmatch(n)]
    if bad or not getattr(r, "success", False):
        raise CheckFailed(f"success {getattr(r, 'success', None)}, names breaking the rule {bad}")
    return f"{len(names)} maps: {', '.join(names[:5])}"


@check("maps.current", f"{B} (get_map_name, get_current_map_info)")
def current(ctx: Context) -> str:
    """get_map_name and get_current_map_info agree on the loaded map, with a positive
    resolution and size."""
    name = _call(ctx, "/map_manager/get_map_name")
    info = _call(ctx, "/map_manager/get_current_map_info")
    if not getattr(name, "success", False) or not getattr(info, "success", False):
        raise Skip(f"no map loaded: {getattr(name, 'message', '')}")
    if name.data != info.map_name:  # type: ignore[attr-defined]
        raise CheckFailed(f"get_map_name {name.data!r}, get_current_map_info {info.map_name!r}")  # type: ignore[attr-defined]
    mi = info.map_info  # type: ignore[attr-defined]
    if not (mi.resolution > 0 and mi.width > 0 and mi.height > 0):
        raise CheckFailed(f"map_info {mi}")
    return f"{info.map_name}: {mi.width} x {mi.height} at {mi.resolution:g} m"  # type: ignore[attr-defined]


@check("maps.folder", f"{B} (get_map_folder)")
def folder(ctx: Context) -> str:
    """get_map_folder answers with a folder."""
    r = _call(ctx, "/map_manager/get_map_folder")
    if not getattr(r, "success", False) or not getattr(r, "data", ""):
        raise CheckFailed(f"answered {r}")
    return str(r.data)  # type: ignore[attr-defined]


def _name_refused(ctx: Context, service: str, map_name: str) -> str:
    a = ctx.call_raw(service, json.dumps({"map_name": map_name}).encode())
    if a.code() != "bad_value" or a.field() != "map_name":
        raise CheckFailed(f"{service} {map_name!r}: {a.ok or a.err}; bad_value map_name")
    return f"[bad_value] {a.err.get('message')}"


@check("maps.refuse_unsafe_names", f"{B} (map names: letters, digits, underscore)")
def refuse_unsafe_names(ctx: Context) -> str:
    """Map names that could leave the map folder are refused naming map_name, by
    set_map_name, load_map and remove_map."""
    out = [
        _name_refused(ctx, "/mapping_node/set_map_name", "a/b"),
        _name_refused(ctx, "/map_manager/load_map", "../etc"),
        _name_refused(ctx, "/map_manager/remove_map", ""),
    ]
    return out[0]


@check("maps.refuse_relocalization", f"{B} (relocalization: a 36-value covariance)")
def refuse_relocalization(ctx: Context) -> str:
    """A relocalization guess with a 5-value covariance is refused naming it."""
    body = b'{"pose": {"pose": {"orientation": {"w": 1}}, "covariance": [0, 0, 0, 0, 0]}}'
    a = ctx.call_raw("/localization_node/relocalization", body)
    if a.code() != "bad_length" or a.field() != "pose.covariance":
        raise CheckFailed(f"got {a.ok or a.err}; bad_length pose.covariance expected")
    return f"[bad_length] {a.err.get('message')}"


@check("navigation.refuse_frame", f"{B} (nav2_pose in the map); ruling 16")
def refuse_frame(ctx: Context) -> str:
    """A navigation goal in frame odom is refused naming header.frame_id."""
    payload = b'{"header": {"frame_id": "odom"}, "pose": {"orientation": {"w": 1}}}'
    ev = ctx.put_raw("/control/nav2_pose", payload)
    if ev.code != "bad_value" or ev.field != "header.frame_id":
        raise CheckFailed(f"event [{ev.code}] field {ev.field!r}; bad_value header.frame_id")
    return f"[{ev.code}] {ev.message}"


@check("navigation.chassis_pose", f"{B} (chassis_pose in the map); ruling 14")
def chassis_pose(ctx: Context) -> str:
    """The pose in the map is in frame map with a unit quaternion (x, y, z, w)."""
    ctx.need(POSE)
    s = ctx.sample(POSE)
    if not s.count:
        raise Skip("no pose in the sample: localization does not run (ruling 14)")
    for m in messages(s):
        frame(POSE, m, "map")
        ros_quaternion(POSE, "pose.orientation", m.pose.orientation)
    p = s.messages[-1].pose.position
    return f"{s.count} poses, at ({p.x:.2f}, {p.y:.2f}) m"


@check("navigation.mode_runs_nodes", "6. System state; ruling 11")
def mode_runs_nodes(ctx: Context) -> str:
    """Outside MAPPING, mapping_node's services answer unavailable naming the mode
    that runs them."""
    st = ctx.sample("/supervisor/system_status").messages
    if not st:
        raise Skip("no /supervisor/system_status in the sample")
    mode = st[-1].current_mode.mode
    if mode == MAPPING_MODE:
        raise Skip("the robot is in MAPPING: mapping_node runs")
    if ctx.info.read_only:
        raise Skip("the gateway is read-only: set_map_name answers read_only in every mode")
    # a valid name: were mapping_node wrongly running, this only names the next map
    a = ctx.call_raw("/mapping_node/set_map_name", b'{"map_name": "rgw_check_probe"}')
    if a.code() != "unavailable" or "MAPPING" not in str(a.err.get("message", "")):
        raise CheckFailed(f"in mode {mode}: set_map_name answered {a.ok or a.err}")
    return f"mode {st[-1].current_mode.mode_name}: [unavailable] {a.err.get('message')}"
