"""Section 4 of the document, services: mapping, localization, maps and charging."""

from __future__ import annotations

import re
from typing import Final

import msgspec

from ._base import CommandError, Lenient, Strict, action, message, quote, service
from .chassis import check_covariance, check_planar_pose
from .geometry import Pose, PoseStamped, PoseWithCovariance
from .std import Header, Time

MAP_NAME_RE: Final = re.compile(r"[A-Za-z0-9_]+")
MAP_NAME_MAX: Final = 64


def check_map_name(field: str, name: str) -> None:
    """Map names are non-empty, at most 64 characters, letters, digits and underscore
    only: so a name is always a plain file name and cannot leave the map folder."""
    if not name:
        raise CommandError("bad_value", "must not be empty", field)
    if len(name) > MAP_NAME_MAX:
        raise CommandError(
            "bad_value", f"must be at most {MAP_NAME_MAX} characters, got {len(name)}", field
        )
    if not MAP_NAME_RE.fullmatch(name):
        raise CommandError(
            "bad_value", f"{quote(name)} may contain only letters, digits and underscore", field
        )


class SetMapName_Request(Strict):
    """The name of the map that the next ``start_mapping`` / ``finish_mapping`` saves."""

    map_name: str

    def __post_init__(self) -> None:
        check_map_name("map_name", self.map_name)


class Status_Response(Lenient):
    success: bool = False
    message: str = ""


class SetMapName_Response(Status_Response):
    pass


SetMapName = service("nav_interfaces/srv/SetMapName", SetMapName_Request, SetMapName_Response)


class SetPose_Request(Strict):
    """Relocalize from this initial guess in the map: planar pose (x, y in m; rotation
    about z as a unit quaternion x, y, z, w) and its 6x6 covariance."""

    pose: PoseWithCovariance = msgspec.field(default_factory=PoseWithCovariance)

    def __post_init__(self) -> None:
        check_planar_pose("pose.pose", self.pose.pose)
        check_covariance("pose.covariance", self.pose.covariance)


class SetPose_Response(Status_Response):
    pass


SetPose = service("nav_interfaces/srv/SetPose", SetPose_Request, SetPose_Response)


class GetMapList_Request(Strict):
    pass


class GetMapList_Response(Lenient):
    map_list: list[str] = msgspec.field(default_factory=list)
    success: bool = False
    message: str = ""


GetMapList = service("nav_interfaces/srv/GetMapList", GetMapList_Request, GetMapList_Response)


class GetString_Request(Strict):
    pass


class GetString_Response(Lenient):
    data: str = ""
    success: bool = False
    message: str = ""


GetString = service("nav_interfaces/srv/GetString", GetString_Request, GetString_Response)


@message("nav_msgs/msg/MapMetaData")
class MapMetaData(Strict):
    """Occupancy grid metadata: load time, resolution (m/cell), width and height (cells),
    origin (the pose of cell (0, 0) in the map frame)."""

    map_load_time: Time = msgspec.field(default_factory=Time)
    resolution: float = 0.0
    width: int = 0
    height: int = 0
    origin: Pose = msgspec.field(default_factory=Pose)


@message("nav_msgs/msg/OccupancyGrid")
class OccupancyGrid(Strict):
    """``/map``: the loaded map (or the one being built), row-major from the cell at
    ``info.origin``, values -1 unknown, 0 free, 100 occupied."""

    header: Header = msgspec.field(default_factory=Header)
    info: MapMetaData = msgspec.field(default_factory=MapMetaData)
    data: list[int] = msgspec.field(default_factory=list)


class GetMapInfo_Request(Strict):
    pass


class GetMapInfo_Response(Lenient):
    map_info: MapMetaData = msgspec.field(default_factory=MapMetaData)
    map_name: str = ""
    map_path: str = ""
    success: bool = False
    message: str = ""


GetMapInfo = service("nav_interfaces/srv/GetMapInfo", GetMapInfo_Request, GetMapInfo_Response)


class LoadMap_Request(Strict):
    """Load a map returned by ``get_map_list`` for localization."""

    map_name: str

    def __post_init__(self) -> None:
        check_map_name("map_name", self.map_name)


class LoadMap_Response(Status_Response):
    pass


LoadMap = service("nav_interfaces/srv/LoadMap", LoadMap_Request, LoadMap_Response)


class DeleteMap_Request(Strict):
    """Delete a map returned by ``get_map_list``."""

    map_name: str

    def __post_init__(self) -> None:
        check_map_name("map_name", self.map_name)


class DeleteMap_Response(Status_Response):
    pass


DeleteMap = service("nav_interfaces/srv/DeleteMap", DeleteMap_Request, DeleteMap_Response)


class AutoCharging_Goal(Strict):
    """``force`` (ruling 18): with ``force = true`` the robot docks again even when it is
    already on the dock (it drives off and docks anew); with ``force = false`` a robot
    already on the dock (charging) succeeds at once, without moving."""

    force: bool = False


class AutoCharging_Feedback(Lenient):
    """``state``: "running", "succeeded" or "failed" (the document's words, ruling 18)."""

    state: str = ""


class AutoCharging_Result(Lenient):
    """``result``: whether the robot docked and charges; ``message`` says why not."""

    result: bool = False
    message: str = ""


AutoCharging = action(
    "nav_interfaces/action/AutoCharging",
    AutoCharging_Goal,
    AutoCharging_Result,
    AutoCharging_Feedback,
)


@message("nav_msgs/msg/Path")
class Path(Strict):
    """A planned path: poses in ``header.frame_id`` (``map``), start first."""

    header: Header = msgspec.field(default_factory=Header)
    poses: list[PoseStamped] = msgspec.field(default_factory=list)


#: Where a navigation goal came from (``NavigationStatus.source``).
NAV_SOURCES: Final = ("nav2_pose", "ctrl_pose", "auto_charing")
#: ``NavigationStatus.state``: the first five while a goal runs, the last three end it.
NAV_STATES: Final = (
    "idle",
    "planning",
    "driving",
    "recovering",
    "docking",
    "reached",
    "failed",
    "canceled",
)
NAV_TERMINAL: Final = frozenset({"reached", "failed", "canceled"})


@message("robot_gateway/msg/NavigationStatus")
class NavigationStatus(Lenient):
    """``_gateway/navigation``: what became of the newest base goal (nav2_pose, ctrl_pose
    or auto_charing), at 5 Hz while it runs and on every change of ``state``.

    ``goal_id`` is a counter the gateway assigns (0: no goal yet); ``goal_stamp`` echoes
    the goal's ``header.stamp``, so a client matches its own goal; ``goal`` is the goal
    as received (``frame_id`` ``map``, or ``base_footprint`` for ctrl_pose);
    ``distance_remaining`` in m along the path (straight line for ctrl_pose); ``reason``
    says why a goal failed or was canceled, or what a recovery does. A goal replaced by a
    newer one ends ``canceled``, with the new goal's id in ``reason``.
    """

    stamp: Time = msgspec.field(default_factory=Time)
    goal_id: int = 0
    source: str = ""
    goal_stamp: Time = msgspec.field(default_factory=Time)
    goal: PoseStamped = msgspec.field(default_factory=PoseStamped)
    state: str = "idle"
    distance_remaining: float = 0.0
    reason: str = ""
