"""``/map_manager/*``: the map folder's services (always running, ruling 11).

A well-formed request that cannot be done (no such map, the loaded map to remove)
answers ``success = false`` with the reason in ``message`` and changes nothing.
"""

from __future__ import annotations

from typing import Any, Final

import msgspec

from gateway.provider import Provider
from schemas import (
    DeleteMap_Response,
    GetMapInfo_Response,
    GetMapList_Response,
    GetString_Response,
    LoadMap_Response,
    MapMetaData,
    Point,
    Pose,
)

from .stack import NavError, NavStack

P: Final = "/map_manager/"


class MapManager(Provider):
    provides = frozenset(
        P + s
        for s in (
            "get_map_list",
            "get_map_folder",
            "get_map_name",
            "get_current_map_info",
            "load_map",
            "remove_map",
        )
    )

    def __init__(self, stack: NavStack) -> None:
        self.stack = stack

    def call(self, name: str, request: Any) -> msgspec.Struct:
        st = self.stack
        op = name.removeprefix(P)
        if op == "get_map_list":
            names = st.store.names()
            return GetMapList_Response(
                map_list=names, success=True, message=f"{len(names)} maps in {st.store.folder}"
            )
        if op == "get_map_folder":
            return GetString_Response(data=str(st.store.folder), success=True, message="")
        if op == "get_map_name":
            if st.loaded is None:
                return GetString_Response(success=False, message="no map is loaded")
            return GetString_Response(data=st.loaded, success=True, message="")
        if op == "get_current_map_info":
            g = st.loaded_grid
            if st.loaded is None or g is None:
                return GetMapInfo_Response(success=False, message="no map is loaded")
            return GetMapInfo_Response(
                map_info=MapMetaData(
                    map_load_time=st.load_time,
                    resolution=g.resolution,
                    width=g.width,
                    height=g.height,
                    origin=Pose(position=Point(x=g.origin[0], y=g.origin[1])),
                ),
                map_name=st.loaded,
                map_path=str(st.store.path(st.loaded)),
                success=True,
                message="",
            )
        resp = LoadMap_Response if op == "load_map" else DeleteMap_Response
        try:
            text = (
                st.load_map(request.map_name)
                if op == "load_map"
                else st.remove_map(request.map_name)
            )
        except NavError as e:
            return resp(success=False, message=str(e))
        return resp(success=True, message=text)
