"""Topic rates, in the robot's own time: one check per topic that has stamps.

The document gives no rates. A topic is checked against, in this order: ``--rate
NAME=HZ`` (the owner's word), the rate the gateway declares in ``_gateway/info``
(``rate``, contract 1.18: the backend's, e.g. ``rgw sim --joint-rate 100``), else the
robot's rate as the simulator models it by default (:data:`NOMINAL_HZ`).

The rate is read from the stamps' spacing in the robot's time (one over the lower
quartile of the intervals), so a simulator at ``--speed 3`` gives the same figure, and
samples a loaded machine drops on the way (state topics drop rather than queue) do not
count against the robot; the detail says what share arrived. A topic passes at
:data:`LEAST` of its rate or more, with stamps that always increase.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Final

from schemas import BY_NAME

from .context import Context
from .fields import monotonic
from .registry import Check, CheckFailed, Skip, register

#: Nominal rates (Hz) by plain name.
NOMINAL_HZ: Final[dict[str, float]] = {
    "/feedback/joint": 200.0,
    "/feedback/robot_server_state": 50.0,
    "/feedback/hand/left": 50.0,
    "/feedback/hand/right": 50.0,
    "/feedback/gripper/left": 50.0,
    "/feedback/gripper/right": 50.0,
    "/feedback/odom": 50.0,
    "/feedback/omni_chassis_motors": 50.0,
    "/feedback/chassis_pose": 50.0,
    "/imu/chassis/refined": 100.0,
    "/laser_scan/front": 10.0,
    "/laser_scan/rear": 10.0,
    "/camera/left_eye": 15.0,
    "/camera/right_eye": 15.0,
    "/camera/kfc_compressed": 15.0,
    "/camera/left_eye_resize": 15.0,
    "/camera/right_eye_resize": 15.0,
    "/orbbec/front/rgb": 15.0,
    "/orbbec/front/depth": 15.0,
    "/orbbec/front/camera_info": 15.0,
    "/orbbec/rear/rgb": 15.0,
    "/orbbec/rear/depth": 15.0,
    "/orbbec/rear/camera_info": 15.0,
    "/camera_l/color/image_rect_raw": 15.0,
    "/camera_l/depth/image_rect_raw": 15.0,
    "/camera_l/color/camera_info": 15.0,
    "/camera_r/color/image_rect_raw": 15.0,
    "/camera_r/depth/image_rect_raw": 15.0,
    "/camera_r/color/camera_info": 15.0,
}
#: The least fraction of the nominal rate that passes.
LEAST: Final = 0.7


def nominal(ctx: Context, name: str) -> tuple[float, str]:
    """The rate ``name`` should come at, and whose word it is."""
    if name in ctx.options.rates:
        return ctx.options.rates[name], "--rate"
    listed = ctx.listed(name)
    if listed is not None and listed.rate > 0:
        return listed.rate, "declared"
    return NOMINAL_HZ[name], "nominal"


def _rate(name: str) -> Callable[[Context], str]:
    def fn(ctx: Context) -> str:
        ctx.need(name)
        s = ctx.sample(name)
        if s.count < 3:
            raise CheckFailed(f"{s.count} messages in the sample: no rate")
        if s.robot_span() <= 0:
            raise Skip("no stamps to measure the rate in robot time")
        monotonic(s, strict=True)
        hz, (want, whose) = s.published_rate(), nominal(ctx, name)
        got = s.rate() / hz if hz else 0.0
        detail = (
            f"{hz:.1f} Hz in robot time ({whose} {want:g}); {s.count} messages over "
            f"{s.robot_span():.2f} s, {got:.0%} of them received here"
        )
        if hz < LEAST * want:
            raise CheckFailed(f"{detail}: below {LEAST:.0%} of the {whose} rate")
        return detail

    fn.__doc__ = f"{name} comes at its nominal rate (robot time), stamps increasing."
    return fn


for _name in NOMINAL_HZ:
    register(Check(f"rates.{_name}", BY_NAME[_name].section, _rate(_name)))
