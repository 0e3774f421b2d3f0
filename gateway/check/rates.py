"""Topic rates, in the robot's own time: one check per topic that has stamps.

The document gives no rates; the gateway's ``_gateway/info`` declares none either (a
topic's rate is the backend's). The nominal rates here are the robot's as the
simulator models it (``rgw sim``'s defaults); a robot or a gateway that runs another
rate is checked against ``--rate NAME=HZ``. A rate is messages per second of the
stamps' time, so a simulator at ``--speed 5`` or a loaded machine gives the same
figure; a topic passes at :data:`LEAST` of its nominal rate or more (what is lost
below that is lost on the way, which a client would see too), and its stamps never go
back.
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


def nominal(ctx: Context, name: str) -> float:
    return ctx.options.rates.get(name, NOMINAL_HZ[name])


def _rate(name: str) -> Callable[[Context], str]:
    def fn(ctx: Context) -> str:
        ctx.need(name)
        s = ctx.sample(name)
        if s.count < 3:
            raise CheckFailed(f"{s.count} messages in the sample: no rate")
        if s.robot_span() <= 0:
            raise Skip("no stamps to measure the rate in robot time")
        monotonic(s, strict=True)
        hz, want = s.published_rate(), nominal(ctx, name)
        got = s.rate() / hz if hz else 0.0
        detail = (
            f"{hz:.1f} Hz in robot time (nominal {want:g}); {s.count} messages over "
            f"{s.robot_span():.2f} s, {got:.0%} of them received here"
        )
        if hz < LEAST * want:
            raise CheckFailed(f"{detail}: below {LEAST:.0%} of the nominal rate")
        return detail

    fn.__doc__ = f"{name} comes at its nominal rate (robot time), stamps increasing."
    return fn


for _name in NOMINAL_HZ:
    register(Check(f"rates.{_name}", BY_NAME[_name].section, _rate(_name)))
