"""The charging contacts: the dock's (site ``charging_contacts`` on ``charging_dock``) and
the robot's (site ``base_charging_contacts`` on the back of the base, at the same
height: the robot backs onto the dock, as its hands reach out ahead of the base), and
whether they touch.

Both pads are sprung, PAD_REACH proud of their faces. With ``n`` the dock's outward
normal (its body's x axis) and ``t`` its side, and ``d = p_robot - p_dock`` between the
two sites:

* ``along = d . n``: where the robot's pad tip is along the normal, from the dock's pad
  tip; the pads meet when ``along <= 0`` (the faces are then at most 2 PAD_REACH apart);
* ``lateral = d . t`` and ``dz``: the pads overlap when ``|lateral| <= LATERAL_TOL`` and
  ``|dz| <= VERTICAL_TOL``;
* ``angle``: between the robot's back (its -x axis) and ``-n``, that is between its
  heading and ``n``; the pads seat within ANGLE_TOL.

The robot charges while all four hold. This is the simulator's stand-in for the
charger's voltage on the robot's contacts: a docking controller reads it as a real
robot reads its battery's charging flag, never the world model.
"""

from __future__ import annotations

import math
from typing import Final

import mujoco

from schemas import Header, Time
from schemas.protocol import SimCharging

PAD_REACH: Final = 0.01  # m, each pad proud of its face
LATERAL_TOL: Final = 0.03  # m, half the pads' overlap width
VERTICAL_TOL: Final = 0.02  # m
ANGLE_TOL: Final = math.radians(10.0)
ROBOT_SITE: Final = "base_charging_contacts"
DOCK_SITE: Final = "charging_contacts"


class ChargingContacts:
    """Reads the two sites of a compiled model (the loop's data) and says whether the
    robot charges."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.d = data
        self.robot = model.site(ROBOT_SITE).id
        self.dock = model.site(DOCK_SITE).id

    def state(self, stamp: Time) -> SimCharging:
        d = self.d
        pr, pd = d.site_xpos[self.robot], d.site_xpos[self.dock]
        rd = d.site_xmat[self.dock].reshape(3, 3)
        rr = d.site_xmat[self.robot].reshape(3, 3)
        n, t = rd[:, 0], rd[:, 1]
        delta = pr - pd
        along, lateral, dz = float(delta @ n), float(delta @ t), float(delta[2])
        heading = rr[:, 0]
        # the robot's back is to the dock when its x axis is n: the angle between them
        angle = math.atan2(float(n[0] * heading[1] - n[1] * heading[0]), float(heading[:2] @ n[:2]))
        charging = (
            along <= 0.0
            and abs(lateral) <= LATERAL_TOL
            and abs(dz) <= VERTICAL_TOL
            and abs(angle) <= ANGLE_TOL
        )
        return SimCharging(
            header=Header(stamp=stamp, frame_id="world"),
            charging=charging,
            along=along,
            lateral=lateral,
            vertical=dz,
            angle=angle,
        )
