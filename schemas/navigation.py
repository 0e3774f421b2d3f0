"""Section 4 of the document, services: mapping, localization, maps and charging."""

from __future__ import annotations

import re
from typing import Final

import msgspec

from ._base import CommandError, Lenient, Strict, action, message, quote, service
from .chassis import check_covariance, check_planar_pose
from .geometry import Pose, PoseWithCovariance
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
    """``force``: dock even when the battery does not need it."""

    force: bool = False


class AutoCharging_Feedback(Lenient):
    """``state``: "running", "succeeded" or "failed"."""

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
