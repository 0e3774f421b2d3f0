"""A scripted demonstrator for the simulator's grasp scene (``rgw sim --scene grasp``):
reach above the box, go down, close the right gripper on it, lift it, put it back down,
let go and rise, with the box somewhere else each episode (``_sim/place_box``).

The plan is made on the client with the controller's own kinematics (Pinocchio, the
same MJCF: the ``[sim]`` extra) and sent as what a policy would send: one WholeBody
joint stream frame per tick (the 20 targets, all but the right arm held where they
were) and the gripper's closure, through :class:`~gateway.demo.actuator.Actuator`.
Those are the episode's actions, exactly as sent. The targets between the key poses
follow a minimum-jerk profile in joint space. The robot's base is taken to stand at
the world's origin, as ``rgw sim`` starts it (the box's pose is in the world).

Each episode's box pose comes from :func:`box_pose` (``seed``, episode index), so a
test or a replay can put the box back where an episode had it.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from gateway.client import Robot
from gateway.control.kinematics import Kinematics, pose_to_se3
from gateway.robot import HOME
from gateway.robot.mjcf import mjcf
from gateway.robot.parts import parse_end_effector
from gateway.transport.keys import key_of
from schemas.joints import JOINT_NAMES
from schemas.protocol import SimReply

from .actuator import Actuator
from .dataset import Dataset
from .layout import Layout
from .observer import Observer
from .rollout import Outcome, drive

#: where the box stands when nothing moved it (backends.sim.world.GRASP_BOX)
BOX: Final = (0.35, -0.25, 0.90)
BOX_HALF: Final = 0.02
#: how far the script moves the box between episodes (m, each axis; rad)
SPREAD_XY: Final = 0.03
SPREAD_YAW: Final = 0.3
#: the right tool's frame from its flange (the fingers' grasp point), as TcpSecondary
TCP: Final = (0.0, 0.0, -0.1, 1.0, 0.0, 0.0, 0.0)
RIGHT: Final = slice(13, 20)
HOME_Q: Final = np.array([HOME[n] for n in JOINT_NAMES])
#: how many times in a row an episode cut short by the robot is tried again
RETRIES: Final = 3
TASK: Final = "pick up the orange box, lift it and put it back down"
#: the phases: (name, seconds, tool height above the box's centre (m) at the end, gripper %)
PHASES: Final = (
    ("reach", 1.6, 0.06, 0.0),
    ("descend", 0.8, 0.01, 0.0),
    ("grasp", 1.2, 0.01, 100.0),  # the fingers stall on the box well within it
    ("lift", 1.2, 0.095, 100.0),
    ("hold", 0.4, 0.095, 100.0),
    ("place", 0.8, 0.02, 100.0),  # let go 1 cm up: pressing it on the stand is a collision
    ("release", 0.5, 0.02, 0.0),
    ("retreat", 0.6, 0.07, 0.0),
)


class PlanError(RuntimeError):
    """No joint solution for a key pose of the plan (the message names it)."""


@dataclass(frozen=True)
class BoxPose:
    x: float
    y: float
    yaw: float


def box_pose(seed: int, episode: int) -> BoxPose:
    """Where episode ``episode`` of a script seeded ``seed`` puts the box."""
    rng = np.random.default_rng([seed, episode])
    dx, dy = rng.uniform(-SPREAD_XY, SPREAD_XY, 2)
    yaw = rng.uniform(-SPREAD_YAW, SPREAD_YAW)
    return BoxPose(BOX[0] + float(dx), BOX[1] + float(dy), float(yaw))


def min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


class GraspScript:
    """Plans an episode's actions (``layout``: grippers) at ``fps``."""

    def __init__(self, layout: Layout, fps: int) -> None:
        if layout.end_effector != "grippers":
            raise PlanError("the grasp script drives the right gripper: record with grippers")
        self.layout, self.fps = layout, fps
        tools = parse_end_effector("grippers")
        self.kin = Kinematics(mjcf(tools=tools, rigid=True), HOME_Q)
        self.kin.set_tcp("right", list(TCP))

    def _ik(
        self, q_near: npt.NDArray[np.float64], box: BoxPose, dz: float, what: str
    ) -> npt.NDArray[np.float64]:
        # the gripper points down, turned with the box (a square: the nearest quarter turn)
        yaw = (box.yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4
        pose = [box.x, box.y, BOX[2] + dz, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        res = self.kin.ik(q_near, "right", pose_to_se3(pose))
        if res.error > 1e-3 or res.rot_error > 1e-2:
            raise PlanError(
                f"{what}: no joint solution for the tool at {pose[:3]} "
                f"(off by {res.error * 1000:.1f} mm, {res.rot_error:.3f} rad)"
            )
        return res.q

    def plan(self, q_start: npt.NDArray[np.float64], box: BoxPose) -> list[npt.NDArray[np.float64]]:
        """The action of every tick, from the joints ``q_start`` (20, measured)."""
        q = np.asarray(q_start, dtype=float).copy()
        n = self.layout.size
        gripper = self.layout.index("RIGHT_GRIPPER")
        actions: list[npt.NDArray[np.float64]] = []
        prev_arm = q[RIGHT].copy()
        near = HOME_Q.copy()
        for name, seconds, dz, grip in PHASES:
            sol = self._ik(near, box, dz, name)
            near = sol
            arm = sol[RIGHT]
            ticks = max(1, round(seconds * self.fps))
            for k in range(1, ticks + 1):
                s = min_jerk(k / ticks)
                a = np.zeros(n)
                a[:20] = q
                a[RIGHT] = prev_arm + s * (arm - prev_arm)
                a[gripper] = grip
                actions.append(a)
            prev_arm = arm
        return actions


def place_box(robot: Robot, box: BoxPose, timeout: float = 10.0) -> None:
    """``_sim/place_box``: the box (and its stand) to ``box``, at rest."""
    robot.node.query(
        key_of("_sim/place_box", robot.node.namespace),
        SimReply,
        {"x": box.x, "y": box.y, "yaw": box.yaw},
        timeout,
    )


def replay(actions: list[npt.NDArray[np.float64]]) -> Callable[[int, object], object]:
    """The loop's ``next_action`` for a planned list of actions (None past its end)."""
    return lambda k, _obs: actions[k] if k < len(actions) else None


def clear_error(robot: Robot, timeout: float = 10.0) -> None:
    """``set_property ClearError``: out of a protective stop, once the robot is still."""
    robot.call("/control/set_property", {"property_type": "ClearError", "value": ""}, timeout)


def reset(robot: Robot, observer: Observer, box: BoxPose, timeout: float = 60.0) -> None:
    """Between episodes: the gripper open, the right arm home, the box to ``box``, and
    0.3 s of robot time for it all to settle."""
    robot.right_gripper.open().wait(timeout)
    robot.right_arm.move_joint(HOME_Q[RIGHT]).result(timeout)
    place_box(robot, box)
    observer.tick(observer.now() + 0.3, timeout)


def demonstrate(
    robot: Robot,
    dataset: Dataset,
    episodes: int,
    *,
    seed: int = 0,
    task: str = TASK,
    stop: threading.Event | None = None,
    report: Callable[[int, BoxPose, Outcome], None] | None = None,
) -> list[Outcome]:
    """Record ``episodes`` scripted grasps into ``dataset`` (appended after its last
    episode; the box poses are ``box_pose(seed, index)``). An episode the robot cut
    short is discarded; one whose stream the robot ended while it was not stopped
    (the watchdog: this client fell behind) is tried again, up to :data:`RETRIES` times
    in a row."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    stop = stop or threading.Event()
    script = GraspScript(dataset.layout, dataset.fps)
    observer = Observer(robot, "grippers", [c.name for c in dataset.layout.cameras])
    outcomes: list[Outcome] = []
    try:
        tries = 0
        while sum(o.finished for o in outcomes) < episodes:
            index = len(dataset.episodes)
            box = box_pose(seed, index)
            reset(robot, observer, box)
            actions = script.plan(observer.state()[:20], box)
            ep = dataset.episode(task)
            with Actuator(robot, dataset.layout) as act:
                out = drive(
                    observer,
                    act,
                    replay(actions),
                    dataset.fps,
                    task=task,
                    episode=ep,
                    stop=stop,
                )
                protective = act.protective()
            outcomes.append(out)
            if report is not None:
                report(index, box, out)
            if out.finished:
                ep.save()
                tries = 0
                continue
            ep.discard()
            tries += 1
            # the robot ended it: the stream's watchdog (this client fell behind, on a
            # loaded machine) or a protective stop (the collision observer, which a late
            # burst of frames can trip at the lift); in the simulator the script clears
            # it and tries the episode again; Ctrl-C ends the run
            if stop.is_set() or tries >= RETRIES:
                break
            if protective:
                clear_error(robot)
    finally:
        observer.close()
    return outcomes
