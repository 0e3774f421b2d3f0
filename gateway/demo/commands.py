"""The commanded targets of a robot that someone else drives: what ``rgw demo record``
and ``rgw demo from-mcap`` keep as each frame's ``action``.

Commands are topics like any other on Zenoh (and ``rgw record`` keeps them), so a
recorder sees what every client sent: ``/control/joint_position`` (named joints),
``/control/streaming_command`` (a joint stream: 20 values are the whole body, 14 both
arms, 7 one arm, 3 the torso), ``/control/gripper/*``, ``/control/hand/*`` (position
mode) and ``/control/cmd_vel``. A stream frame does not say its group (its request_id
does, to the one client that opened it), so a 7-value frame is taken for the arm whose
joints it is nearer to, as a stream's targets stay near where the arm is. An entry
nobody has commanded is the state measured in the same frame (where the robot holds),
and a base command older than the base's own watchdog (0.5 s) counts as stopped.
Motions sent as move_robot goals (MoveJoint, MoveLine) are queries, not topics: their
targets are not seen, so their joints read as held.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np
import numpy.typing as npt

from schemas.hands import HAND_JOINTS
from schemas.joints import JOINT_NAMES, MOTION_GROUPS

from .layout import Layout

#: the base's command watchdog (backends.sim.chassis.WATCHDOG_S; the document's 0.5 s)
CMD_VEL_TIMEOUT: Final = 0.5
#: the command topics (plain names) a recorder follows
TOPICS: Final = (
    "/control/joint_position",
    "/control/streaming_command",
    "/control/gripper/left",
    "/control/gripper/right",
    "/control/hand/left",
    "/control/hand/right",
    "/control/cmd_vel",
)
_INDEX: Final = {n: i for i, n in enumerate(JOINT_NAMES)}
_GROUP_IDX: Final = {g: [_INDEX[n] for n in names] for g, names in MOTION_GROUPS.items()}


def _get(msg: Any, field: str, default: Any = None) -> Any:
    if isinstance(msg, dict):
        return msg.get(field, default)
    return getattr(msg, field, default)


class Commands:
    """The latest commanded value of each entry of ``layout``, fed with :meth:`on`."""

    def __init__(self, layout: Layout) -> None:
        self.layout = layout
        self.target = np.full(layout.size, np.nan)
        self._cmd_vel_at = -1e9

    def on(self, topic: str, msg: Any, t: float, state: npt.NDArray[np.float64]) -> None:
        """A command ``msg`` (a Struct or its dict) on plain ``topic`` at robot time ``t``;
        ``state`` is the measured state then (to tell a 7-value stream's arm)."""
        tgt = self.target
        if topic == "/control/joint_position":
            for n, q in zip(_get(msg, "name", []), _get(msg, "position", []), strict=False):
                if n in _INDEX:
                    tgt[_INDEX[n]] = float(q)
        elif topic == "/control/streaming_command":
            pos = [float(v) for v in _get(msg, "position", []) or []]
            idx: list[int] | None = None
            if len(pos) == 20:
                idx = _GROUP_IDX["WholeBody"]
            elif len(pos) == 14:
                idx = _GROUP_IDX["BothArms"]
            elif len(pos) == 3:
                idx = _GROUP_IDX["Torso"]
            elif len(pos) == 7:
                left, right = _GROUP_IDX["Primary"], _GROUP_IDX["Secondary"]
                p = np.asarray(pos)
                near_left = np.abs(state[left] - p).sum() <= np.abs(state[right] - p).sum()
                idx = left if near_left else right
            if idx is not None:
                tgt[idx] = pos
        elif topic.startswith("/control/gripper/") and self.layout.end_effector == "grippers":
            side = topic.rsplit("/", 1)[1].upper()
            values = _get(msg, "position", []) or []
            if values:
                tgt[self.layout.index(f"{side}_GRIPPER")] = float(values[0])
        elif topic.startswith("/control/hand/") and self.layout.end_effector == "hands":
            side = topic.rsplit("/", 1)[1].upper()
            if int(_get(msg, "mode", 0) or 0) == 0:
                names = _get(msg, "name", []) or list(HAND_JOINTS)
                for n, v in zip(names, _get(msg, "value", []) or [], strict=False):
                    key = f"{side}_HAND {str(n).strip().upper()}"
                    if key in self.layout.names:
                        tgt[self.layout.index(key)] = float(v)
        elif topic == "/control/cmd_vel":
            lin, ang = _get(msg, "linear", {}) or {}, _get(msg, "angular", {}) or {}
            tgt[-3:] = [
                float(_get(lin, "x", 0.0)),
                float(_get(lin, "y", 0.0)),
                float(_get(ang, "z", 0.0)),
            ]
            self._cmd_vel_at = t

    def action(self, state: npt.NDArray[np.float64], t: float) -> npt.NDArray[np.float64]:
        """This frame's action: the commanded entries, the state elsewhere."""
        a = np.where(np.isnan(self.target), state, self.target)
        if t - self._cmd_vel_at > CMD_VEL_TIMEOUT:
            a[-3:] = 0.0
        return a
