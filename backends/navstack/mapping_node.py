"""``/mapping_node/*``: set_map_name, start_mapping, finish_mapping (MAPPING mode).

Ruling 13: the name comes first and must be new, so a long run cannot fail at its end;
finish_mapping saves the map under it and does not load it.
"""

from __future__ import annotations

from typing import Any, Final

import msgspec

from gateway.provider import Provider
from schemas import SetMapName_Response, Trigger_Response

from .stack import NavError, NavStack

P: Final = "/mapping_node/"
NODE: Final = "mapping_node"


class MappingNode(Provider):
    provides = frozenset(P + s for s in ("set_map_name", "start_mapping", "finish_mapping"))

    def __init__(self, stack: NavStack) -> None:
        self.stack = stack

    def available(self, name: str) -> bool:
        return NODE in self.stack.running

    def call(self, name: str, request: Any) -> msgspec.Struct:
        st = self.stack
        st.require(NODE, name)
        op = name.removeprefix(P)
        try:
            if op == "set_map_name":
                return SetMapName_Response(success=True, message=st.set_map_name(request.map_name))
            text = st.start_mapping() if op == "start_mapping" else st.finish_mapping()
        except NavError as e:
            if op == "set_map_name":
                return SetMapName_Response(success=False, message=str(e))
            return Trigger_Response(success=False, message=str(e))
        return Trigger_Response(success=True, message=text)
