"""SetProperty: what each property does, given the value ``parse_property`` checked.

``schemas.wholebody.parse_property`` turns the request's string into a typed value
(float, bool, int, tuple or None) and refuses bad ones; each handler here takes that
value, refuses what the robot's state forbids now (raising CommandError with the rule)
and posts the command the loop applies. One table, keyed by the property type.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from schemas import CommandError

from .commands import (
    ClearError,
    SetCartesianGains,
    SetJointGains,
    SetTcp,
    SwitchMode,
    UpdateLimits,
)
from .modes import SWITCH_RUN_MODES, RunMode, Status

if TYPE_CHECKING:
    from .controller import Controller

ARM_JOINT_COUNT: Final = 14


def _speed_ratio(ctl: Controller, value: float) -> str:
    ctl.speed_ratio = float(value)
    ctl.post(UpdateLimits())
    return f"speed ratio {value:g}"


def _safe_level(ctl: Controller, value: float) -> str:
    ctl.safe_level = float(value)
    ctl.post(UpdateLimits())
    return f"safety level {value:g}"


def _tcp(side: str, prop: str) -> Callable[[Controller, tuple[float, ...]], str]:
    def apply(ctl: Controller, value: tuple[float, ...]) -> str:
        if ctl.goals.busy():
            raise CommandError("busy", f"{prop} cannot change while a motion runs", "value")
        ctl.post(SetTcp(side, tuple(value)))
        return f"{side} tool frame set"

    return apply


def _clear_error(ctl: Controller, value: None) -> str:
    ctl.post(ClearError())
    return "errors cleared" if ctl.status == Status.ERROR else "no error to clear"


def _refuse_drag_in_error(ctl: Controller) -> None:
    if ctl.status == Status.ERROR:
        raise CommandError("robot_error", "drag refused: the robot is in Error", "value")


def _refuse_asleep(ctl: Controller, what: str) -> None:
    if ctl.requested_mode == RunMode.SLEEP:
        raise CommandError(
            "robot_asleep",
            f'{what} refused: the robot sleeps (EnableSleep "0" wakes it first)',
            "value",
        )


def _switch(ctl: Controller, mode: RunMode) -> None:
    """Post a switch to ``mode``; entering drag or sleep remembers the mode to go back to.

    The modes requested from client threads are tracked here, as they are posted, so two
    requests in one control cycle see each other."""
    cur = ctl.requested_mode
    if mode == cur:
        return
    if mode in (RunMode.DRAG, RunMode.SLEEP):
        ctl.resume_mode[mode] = cur
    ctl.requested_mode = mode
    ctl.post(SwitchMode(mode))


def _enable_drag(ctl: Controller, value: bool) -> str:
    with ctl.mode_lock:
        if value:
            _refuse_asleep(ctl, "drag")
            _refuse_drag_in_error(ctl)
            _switch(ctl, RunMode.DRAG)
            return "drag on"
        if ctl.requested_mode != RunMode.DRAG:
            return "drag is not on: run mode unchanged"
        back = ctl.resume_mode[RunMode.DRAG]
        _switch(ctl, back)
        return f"drag off, holding the pose in {back.value.replace('_', ' ')}"


def _enable_sleep(ctl: Controller, value: bool) -> str:
    with ctl.mode_lock:
        if value:
            _switch(ctl, RunMode.SLEEP)
            return "asleep: motors disabled"
        if ctl.requested_mode != RunMode.SLEEP:
            return "not asleep: run mode unchanged"
        back = ctl.resume_mode[RunMode.SLEEP]
        _switch(ctl, back)
        return f"awake, holding the pose in {back.value.replace('_', ' ')}"


def _switch_run_mode(ctl: Controller, value: int) -> str:
    mode = SWITCH_RUN_MODES[int(value)]
    with ctl.mode_lock:
        _refuse_asleep(ctl, "SwitchRunMode")
        if mode == RunMode.DRAG:
            _refuse_drag_in_error(ctl)
        _switch(ctl, mode)
    return f"run mode {mode.value.replace('_', ' ')}"


def _joint_gains(prop: str) -> Callable[[Controller, tuple[float, ...]], str]:
    def apply(ctl: Controller, value: tuple[float, ...]) -> str:
        arr = np.full(ARM_JOINT_COUNT, value[0]) if len(value) == 1 else np.asarray(value, float)
        if prop == "JointStiffness":
            ctl.post(SetJointGains(stiffness=arr))
        else:
            ctl.post(SetJointGains(damping=arr))
        return f"{prop} set"

    return apply


def _cart_stiffness(ctl: Controller, value: float) -> str:
    ctl.post(SetCartesianGains(stiffness=float(value)))
    return "Cartesian stiffness set"


def _cart_damping_ratio(ctl: Controller, value: float) -> str:
    ctl.post(SetCartesianGains(damping_ratio=float(value)))
    return "Cartesian damping ratio set"


#: property type -> handler(controller, parsed value) -> the reply's message
HANDLERS: Final[dict[str, Callable[[Controller, Any], str]]] = {
    "SpeedRatio": _speed_ratio,
    "SafeLevel": _safe_level,
    "TcpPrimary": _tcp("left", "TcpPrimary"),
    "TcpSecondary": _tcp("right", "TcpSecondary"),
    "ClearError": _clear_error,
    "EnableDrag": _enable_drag,
    "EnableSleep": _enable_sleep,
    "SwitchRunMode": _switch_run_mode,
    "JointStiffness": _joint_gains("JointStiffness"),
    "JointDamping": _joint_gains("JointDamping"),
    "CartStiffness": _cart_stiffness,
    "CartDampingRatio": _cart_damping_ratio,
}


def apply_property(ctl: Controller, prop: str, value: Any) -> str:
    """Apply one parsed property; returns the reply's message or raises CommandError."""
    handler = HANDLERS.get(prop)
    if handler is None:
        raise CommandError("bad_enum", f"unknown property {prop!r}", "property_type")
    return handler(ctl, value)
