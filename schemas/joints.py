"""Section 1 of the document: the 20 joints and low-level joint position control."""

from __future__ import annotations

from ._base import PI, CommandError, check_finite, check_names, check_one_per_name, struct
from .sensors import JointState

#: The 20 joints in feedback order, which is also the WholeBody order.
JOINT_NAMES: tuple[str, ...] = (
    "ANKLE", "KNEE", "BUTTOCK", "WAIST", "NECK1", "NECK2",
    *(f"LEFT_J{i}" for i in range(1, 8)),
    *(f"RIGHT_J{i}" for i in range(1, 8)),
)  # fmt: skip
JOINT_INDEX: dict[str, int] = {n: i for i, n in enumerate(JOINT_NAMES)}

#: Joints of each motion group, in the order a target lists them.
MOTION_GROUPS: dict[str, tuple[str, ...]] = {
    "Primary": JOINT_NAMES[6:13],
    "Secondary": JOINT_NAMES[13:20],
    "BothArms": JOINT_NAMES[6:20],
    "Torso": JOINT_NAMES[0:3],
    "WholeBody": JOINT_NAMES,
}

POSITION_RANGE = (-PI, PI)  # rad
VELOCITY_RANGE = (-PI, PI)  # rad/s
EFFORT_RANGE = (-100.0, 100.0)  # Nm


@struct
class JointPositionCommand(JointState):
    """``/control/joint_position``: a sensor_msgs/JointState with ``name`` and ``position``.

    Rules: ``name`` lists 1-20 distinct joints of ``JOINT_NAMES`` in any order;
    ``position`` has one finite value per name, in [-pi, pi] rad; ``velocity`` and
    ``effort`` stay empty (the controller plans velocities within its limits).
    """

    def __post_init__(self) -> None:
        check_names(
            "name", self.name, lambda n: n if n in JOINT_INDEX else None, JOINT_NAMES, "joint"
        )
        check_one_per_name("position", self.position, self.name)
        check_finite("position", self.position)
        for i, v in enumerate(self.position):
            if not POSITION_RANGE[0] <= v <= POSITION_RANGE[1]:
                raise CommandError(
                    "out_of_range", f"{v} rad is out of range [-pi, pi] rad", f"position[{i}]"
                )
        if self.velocity:
            raise CommandError("not_allowed", "must be empty: position control only", "velocity")
        if self.effort:
            raise CommandError("not_allowed", "must be empty: position control only", "effort")
