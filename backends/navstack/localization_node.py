"""``/localization_node/*``: start, stop, reset and relocalization (AUTONOMOUS,
TELEOPERATION and ACT modes). The relocalization's pose and covariance are checked by
their schema (finite, unit quaternion, planar, symmetric positive semi-definite)."""

from __future__ import annotations

from typing import Any, Final

import msgspec

from gateway.provider import Provider
from schemas import SetPose_Response, Trigger_Response

from .stack import NavError, NavStack

P: Final = "/localization_node/"
NODE: Final = "localization_node"


class LocalizationNode(Provider):
    provides = frozenset(
        P + s
        for s in ("start_localization", "stop_localization", "reset_localization", "relocalization")
    )

    def __init__(self, stack: NavStack) -> None:
        self.stack = stack

    def available(self, name: str) -> bool:
        return NODE in self.stack.running

    def call(self, name: str, request: Any) -> msgspec.Struct:
        st = self.stack
        st.require(NODE, name)
        op = name.removeprefix(P)
        try:
            if op == "relocalization":
                text = st.relocalize(request.pose.pose, request.pose.covariance)
                return SetPose_Response(success=True, message=text)
            text = {
                "start_localization": st.start_localization,
                "stop_localization": st.stop_localization,
                "reset_localization": st.reset_localization,
            }[op]()
        except NavError as e:
            if op == "relocalization":
                return SetPose_Response(success=False, message=str(e))
            return Trigger_Response(success=False, message=str(e))
        return Trigger_Response(success=True, message=text)
