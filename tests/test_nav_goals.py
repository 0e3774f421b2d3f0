"""/control/nav2_pose end to end, through a real gateway on Zenoh and the real physics:
a goal beyond the doorway is reached on a short path, unreachable goals fail at once
with the reason, a newer goal replaces the running one, a client's cmd_vel cancels,
and outside AUTONOMOUS a goal is refused; no protective stop ever triggers."""

from __future__ import annotations

import asyncio
import math
import os
import re
import signal
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from skimage.graph import MCP_Geometric

from backends.navstack.costmap import ARMS_BOX, Costmap, CostmapParams
from backends.navstack.map_store import FREE, OCCUPIED, GridMap
from backends.navstack.navigator import HOLD_S, LOCKSTEP_S, Navigator
from backends.navstack.planner import GlobalPlanner, PlanError, path_length
from backends.navstack.scan import Scan
from backends.navstack.se2 import wrap
from backends.sim import SimBackend
from backends.sim.reference_map import reference_map, scene_model
from gateway.client import GoalFailed, Robot, connect, connect_async
from gateway.server import Gateway
from gateway.transport.keys import key_of
from schemas import JOINT_NAMES, NAV_TERMINAL, NavigationStatus
from schemas.protocol import SimReply

from .conftest import free_port, locator
from .sim_helpers import NavWatch, sim_until, sim_wait

#: goals driven in the robot's time on an unpaced simulator: 30-80 s of wall time on two
#: quiet cores, 2-3 times that beside two CPU hogs (the suite's loaded runs)
pytestmark = pytest.mark.timeout(600)

DOOR_GOAL = (3.8, -0.25, 0.0)
#: where box_0 (0.4 m x 0.4 m) appears: on the straight way from the start to the doorway
BOX = (1.6, 0.0)


@dataclass
class Nav:
    b: SimBackend
    robot: Robot
    w: NavWatch
    endpoint: str
    gw: Gateway


@pytest.fixture(scope="module")
def nav(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Nav]:
    port = free_port()
    b = SimBackend(speed=0.0)
    gw = Gateway(b, listen=[locator(port)], state_dir=tmp_path_factory.mktemp("state"))
    model, data = b.robot.model, b.robot.data
    boxes = {model.body(f"obstacle_{n}").id for n in ("box_0", "box_1")}
    touches: list[float] = []

    def contacts(_: Any) -> None:
        for c in data.contact[: data.ncon]:
            if {model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]} & boxes:
                touches.append(data.time)

    b.on_cycle(contacts)
    try:
        with connect(locator(port), timeout=30) as robot:
            watch = NavWatch(robot)
            assert sim_until(b, lambda: bool(watch.truth), 5.0)
            yield Nav(b, robot, watch, locator(port), gw)
            watch.close()
            stops = [e for e in watch.events if e.code == "protective_stop"]
            assert not stops, f"a protective stop: {stops[0]}"
            assert not touches, f"the robot touched a box at t = {touches[:3]}"
    finally:
        gw.close()


def send_goal(robot: Robot, x: float, y: float, yaw: float, sec: int, frame: str = "map") -> None:
    robot.publish(
        "/control/nav2_pose",
        {
            "header": {"frame_id": frame, "stamp": {"sec": sec}},
            "pose": {
                "position": {"x": x, "y": y},
                "orientation": {"z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
            },
        },
    )


def wait_state(
    w: NavWatch,
    sec: int,
    states: set[str],
    timeout: float = 60.0,
    b: SimBackend | None = None,
) -> NavigationStatus:
    """The goal's first status in ``states``, within ``timeout`` s of the robot's time
    where ``b`` is given (and ten times that of wall time at most: a loaded machine runs
    the simulation slower than real time), else of wall time."""
    deadline = time.monotonic() + (10 * timeout if b is not None else timeout)
    t_end = b.robot.time + timeout if b is not None else math.inf
    while time.monotonic() < deadline and (b is None or b.robot.time < t_end):
        s = w.by_stamp(sec)
        if s and s[-1].state in states:
            return s[-1]
        time.sleep(0.01)
    raise AssertionError(
        f"goal {sec}: no state in {states}; saw {[x.state for x in w.by_stamp(sec)]}"
    )


def still(w: NavWatch) -> bool:
    """The base moved less than 3 mm over the last 20 ground-truth samples (0.4 s)."""
    with w.lock:
        a, c = w.truth[-20], w.truth[-1]
    return math.dist(a[1:3], c[1:3]) < 0.003


def shortest_path(
    start: tuple[float, float], goal: tuple[float, float], box: tuple[float, float]
) -> float:
    """The shortest path of the base's centre that keeps the robot's half width (the
    arms', 0.40 m: ``ARMS_BOX``) from
    every wall of the reference map and from the box (0.2 m half size) at ``box``: a
    geodesic on the 8-connected grid (which runs up to 8 % long, so the bound is the
    stricter for it)."""
    g = reference_map(scene_model("room"))
    cx = np.floor((np.array([box[0] - 0.2, box[0] + 0.2]) - g.origin[0]) / g.resolution)
    cy = np.floor((np.array([box[1] - 0.2, box[1] + 0.2]) - g.origin[1]) / g.resolution)
    g.cells[int(cy[0]) : int(cy[1]) + 1, int(cx[0]) : int(cx[1]) + 1] = OCCUPIED
    cm = Costmap(g)
    free = cm.field.dist >= ARMS_BOX[2]
    costs = np.where(free, 1.0, np.inf)
    s, e = cm.cell(*start), cm.cell(*goal)
    assert s is not None and e is not None
    cum, _ = MCP_Geometric(costs, fully_connected=True).find_costs([s], [e])
    return float(cum[e]) * g.resolution


def test_planner_refuses_what_it_cannot_reach() -> None:
    cells = np.full((60, 80), FREE, np.int8)
    cells[[0, -1], :] = OCCUPIED
    cells[:, [0, -1]] = OCCUPIED
    cells[20:41, 50] = OCCUPIED  # a closed box at x in [2.5, 3.5], y in [1, 2]
    cells[20:41, 70] = OCCUPIED
    cells[20, 50:71] = OCCUPIED
    cells[40, 50:71] = OCCUPIED
    cm = Costmap(GridMap(cells, 0.05), CostmapParams(robot_radius=0.33))  # a narrow robot
    pl = GlobalPlanner()
    with pytest.raises(PlanError, match="enclosed"):
        pl.plan(cm, (1.0, 1.0), (3.0, 1.5))
    with pytest.raises(PlanError, match="outside the map"):
        pl.plan(cm, (1.0, 1.0), (9.0, 1.5))
    with pytest.raises(PlanError, match="inside an obstacle"):
        pl.plan(cm, (1.0, 1.0), (2.5, 1.5))
    with pytest.raises(PlanError, match="does not fit"):
        pl.plan(cm, (1.0, 1.0), (2.35, 1.5))
    path = pl.plan(cm, (0.5, 0.5), (3.0, 2.5))
    assert path_length(path) < 1.1 * math.dist((0.5, 0.5), (3.0, 2.5))
    assert (cm.clearance(path) >= cm.params.robot_radius - 0.03).all()


def test_refused_outside_autonomous(nav: Nav) -> None:
    robot, w = nav.robot, nav.w
    r = robot.action(
        "/supervisor/change_system_mode", {"target_mode": {"mode": 2}}, timeout=60
    ).result
    assert r.success, r.message
    try:
        start = w.pose()
        send_goal(robot, 1.0, 0.0, 0.0, sec=1)
        deadline = time.monotonic() + 10
        while not [e for e in w.events if e.source.endswith("nav2_pose")]:
            assert time.monotonic() < deadline, "no event for the refused goal"
            time.sleep(0.01)
        ev = [e for e in w.events if e.source.endswith("nav2_pose")][-1]
        assert ev.code == "unavailable" and "AUTONOMOUS" in ev.message, ev
        assert not w.by_stamp(1), "a refused goal gets no status"

        async def refused() -> str:
            async with connect_async(nav.endpoint, timeout=30) as arobot:
                handle = await arobot.base.navigate_to(1.0, 0.0, 0.0)
                with pytest.raises(GoalFailed, match="AUTONOMOUS") as e:
                    await handle
                assert handle.state == "refused"
                return e.value.code

        assert asyncio.run(refused()) == "rejected"
        # a goal in another frame is refused by its schema, naming the field (here by
        # the client already; the gateway decodes with the same schema)
        with pytest.raises(ValueError, match=r"header\.frame_id"):
            send_goal(robot, 1.0, 0.0, 0.0, sec=2, frame="odom")
        assert math.dist(w.pose()[:2], start[:2]) < 0.01, "the base did not move"
    finally:
        r = robot.action(
            "/supervisor/change_system_mode", {"target_mode": {"mode": 1}}, timeout=60
        ).result
        assert r.success, r.message


def test_refused_while_not_localized(nav: Nav) -> None:
    robot, w = nav.robot, nav.w
    assert robot.call("/localization_node/stop_localization").success
    try:
        send_goal(robot, 1.0, 0.0, 0.0, sec=5)
        deadline = time.monotonic() + 10
        while not [e for e in w.events if e.code == "not_ready"]:
            assert time.monotonic() < deadline, "no event for the goal"
            time.sleep(0.01)
        ev = [e for e in w.events if e.code == "not_ready"][-1]
        assert ev.source.endswith("nav2_pose") and "start_localization" in ev.message
        assert not w.by_stamp(5)
    finally:
        assert robot.call("/localization_node/start_localization").success


def test_unreachable_goals_fail_at_once_with_the_reason(
    nav: Nav,
) -> None:
    robot, w = nav.robot, nav.w
    start = w.pose()
    for sec, (x, y), why in (
        (10, (3.0, 2.0), "inside an obstacle"),  # in the inner wall
        (11, (9.0, 0.0), "outside the map"),
        (12, (4.8, 2.8), "does not fit"),  # in the corner, closer to the walls than the base
        (13, (1e308, 0.0), "outside the map"),  # was OverflowError, its cell being inf
    ):
        t0 = nav.b.robot.time
        send_goal(robot, x, y, 0.0, sec=sec)
        s = wait_state(w, sec, {"failed", "reached", "canceled"}, timeout=10, b=nav.b)
        assert nav.b.robot.time - t0 < 2.0  # at once: before the robot's clock moved 2 s
        assert s.state == "failed" and why in s.reason, s
        deadline = time.monotonic() + 10
        while not any(e.code == "goal_failed" and why in e.message for e in w.events):
            assert time.monotonic() < deadline, f"no goal_failed event naming {why!r}"
            time.sleep(0.01)
    assert math.dist(w.pose()[:2], start[:2]) < 0.01, "the base did not move"


def test_a_goal_beyond_the_doorway_behind_an_obstacle_is_reached(
    nav: Nav,
) -> None:
    """From the start pose to a goal beyond the 1 m doorway; once the base drives, a
    box the map does not have appears on the straight way: the lidars see it, the path
    is replanned around it, the goal is reached within 0.1 m and 0.15 rad on a path at
    most 1.25 times the shortest one around the box from where the box appeared, and
    nothing of the robot ever touches the box (MuJoCo's contacts, each cycle: checked by
    the fixture); beside two CPU hogs too (docs/navigation.md, "Under load")."""
    b, robot, w = nav.b, nav.robot, nav.w
    start = w.pose()
    t0 = b.robot.time
    key = key_of("_sim/place_obstacle", robot.node.namespace)
    try:
        send_goal(robot, *DOOR_GOAL, sec=20)
        wait_state(w, 20, {"driving"}, timeout=10, b=b)
        assert sim_until(b, lambda: w.pose()[0] > 0.1, 10.0), "it does not drive"
        paths_before = len(w.paths)
        r = robot.node.query(key, SimReply, {"name": "box_0", "x": BOX[0], "y": BOX[1]}, 5.0)
        assert r.success, r.message
        t_box = b.robot.time
        s = wait_state(w, 20, {"reached", "failed", "canceled"}, timeout=120, b=b)
        assert s.state == "reached", s
        sim_wait(b, 0.5)  # let it settle
    finally:
        robot.node.query(key, SimReply, {"name": "box_0", "park": True}, 5.0)
    states = [x.state for x in w.by_stamp(20)]
    assert states[0] == "planning" and "driving" in states
    assert len(w.paths) > paths_before, "no new path around the box"
    assert sim_until(
        b, lambda: any(e.code == "goal_reached" and e.level == "info" for e in w.events)
    )
    x, y, yaw = w.pose()
    assert math.dist((x, y), DOOR_GOAL[:2]) <= 0.1
    assert abs(wrap(yaw - DOOR_GOAL[2])) <= 0.15
    with w.lock:
        tr = np.array([p[1:3] for p in w.truth if p[0] >= t_box])
    assert t_box > t0 and math.dist(tr[0], start[:2]) < 1.2, "the box came too late"
    driven = float(np.hypot(*np.diff(tr, axis=0).T).sum())
    around = shortest_path((float(tr[0, 0]), float(tr[0, 1])), DOOR_GOAL[:2], box=BOX)
    assert driven <= 1.25 * around, (driven, around)
    last = w.paths[-1]
    assert last.header.frame_id == "map"
    end = last.poses[-1].pose.position
    assert math.dist((end.x, end.y), DOOR_GOAL[:2]) < 1e-6
    assert len(w.by_stamp(20)) >= 5  # at 5 Hz while it ran


def test_a_new_goal_replaces_the_running_one_and_cmd_vel_cancels(nav: Nav) -> None:
    """Through the SDK: ``navigate_to`` twice, the first ends canceled naming the
    second; the second's ``cancel()`` (a zero cmd_vel, ruling 16) cancels it."""
    b, robot, w = nav.b, nav.robot, nav.w
    first = robot.base.navigate_to(2.0, -1.2, math.pi)
    assert sim_until(b, lambda: first.state == "driving", 10.0), first
    sim_wait(b, 1.0)
    second = robot.base.navigate_to(2.0, -1.5, math.pi)
    with pytest.raises(GoalFailed, match=f"replaced by goal {first.goal_id + 1}") as e:
        first.result(timeout=10)
    assert e.value.code == "canceled"
    assert sim_until(b, lambda: second.state == "driving", 10.0), second
    assert second.goal_id == first.goal_id + 1
    sim_wait(b, 1.0)
    second.cancel()
    with pytest.raises(GoalFailed, match="cmd_vel") as e:
        second.result(timeout=10)
    assert e.value.code == "canceled" and second.state == "canceled"
    assert sim_until(
        b, lambda: any(ev.code == "goal_canceled" and "cmd_vel" in ev.message for ev in w.events)
    )

    assert sim_until(b, lambda: still(w), 3.0)  # and the base comes to rest


def test_a_goal_flood_is_coalesced_and_a_stop_drops_what_is_pending(nav: Nav) -> None:
    """300 goals in a burst (each its own stamp), then a client's zero cmd_vel: goals
    are planned off Zenoh's callback thread and only the newest pending one is, so a
    handful of paths are planned, every replaced goal ends ``canceled`` naming its
    successor, and after the stop no goal starts again: nothing drives, the base comes
    to rest and stays there. (Planned on the callback thread, the goals queued: 1,105
    goals in 3 s kept starting for 25 s after another client's stop.)"""
    b, robot, w = nav.b, nav.robot, nav.w
    n, first = 300, 1000
    last = first + n - 1
    paths0 = len(w.paths)
    for i in range(n):
        send_goal(robot, 2.0, -1.2 - 0.001 * i, math.pi, sec=first + i)
    # the newest goal begun (cmd_vel goes at a higher priority and would overtake the
    # flood), then another client's stop
    wait_state(w, last, {"planning", "driving"}, timeout=60)
    with connect(nav.endpoint, timeout=30) as other:
        other.publish("/control/cmd_vel", {})
        end = wait_state(w, last, set(NAV_TERMINAL), timeout=60)
    assert end.state == "canceled" and "cmd_vel" in end.reason, end
    with w.lock:  # (a status message may be dropped in the flood: the state class drops)
        stopped_at = len(w.status)
        ended = [
            s for s in w.status if s.state in NAV_TERMINAL and first <= s.goal_stamp.sec <= last
        ]
    replaced = [s for s in ended if s.goal_stamp.sec != last]
    # 299 end, each said once on a topic that drops under congestion: most come on a
    # quiet machine, 44 came at a load of 15
    assert len(replaced) >= 10, f"{len(replaced)} of {n - 1} replaced goals were said to end"
    assert all(s.state == "canceled" and "replaced by goal" in s.reason for s in replaced)
    assert len(w.paths) - paths0 <= 30, f"{len(w.paths) - paths0} of {n} goals planned"
    sim_wait(b, 3.0)
    with w.lock:
        after = [s for s in w.status[stopped_at:] if s.state not in NAV_TERMINAL]
    assert not after, f"goals ran after the stop: {[(s.goal_id, s.state) for s in after][:5]}"
    assert sim_until(b, lambda: still(w), 3.0)


def test_a_blocked_doorway_fails_after_the_recoveries(nav: Nav) -> None:
    """A box appears in the doorway once the base drives towards it: there is no other
    way, so the navigator stops, backs up and replans (state ``recovering``, the reason
    naming the behaviour) before the goal fails with the reason; the box is never
    touched and the base ends at rest."""
    b, robot, w = nav.b, nav.robot, nav.w
    key = key_of("_sim/place_obstacle", robot.node.namespace)
    x0 = w.pose()[0]
    side = 1.0 if x0 > 3.0 else -1.0  # the doorway lies ahead whichever room it is in
    goal = (3.0 - side * 1.6, -1.0, 0.0)
    nav_ = robot.base.navigate_to(*goal)
    try:
        assert sim_until(b, lambda: nav_.state == "driving", 10.0), nav_
        assert sim_until(b, lambda: abs(w.pose()[0] - 3.0) < 1.6, 20.0), "no approach"
        r = robot.node.query(key, SimReply, {"name": "box_1", "x": 3.0 - side * 0.25}, 5.0)
        assert r.success, r.message
        with pytest.raises(GoalFailed, match="blocked") as e:
            nav_.result(timeout=120)
        assert e.value.code == "aborted"
        reasons = [s.reason for s in w.of(nav_.goal_id) if s.state == "recovering"]
        assert any("back up" in r for r in reasons) and any("stop" in r for r in reasons)
        assert sim_until(b, lambda: still(w), 3.0)
    finally:
        robot.node.query(key, SimReply, {"name": "box_1", "park": True}, 5.0)


def test_the_obstacle_layer_marks_and_clears() -> None:
    """What a lidar sees that the map does not have becomes lethal on the costmap, and
    is cleared once beams pass where it was; returns on the map's own walls are left to
    the static layer (the walls are not thickened)."""
    cells = np.full((80, 120), FREE, np.int8)
    cells[:, -1] = OCCUPIED  # a wall at x = 5.95
    cm = Costmap(GridMap(cells, 0.05))
    static_lethal = cm.lethal.copy()
    n = 271
    angles = np.linspace(-math.pi / 4, math.pi / 4, n)

    def scan(first: float) -> Scan:
        r = np.full(n, 5.0)
        r[np.abs(angles) < 0.05] = first  # something ahead, in the middle beams
        return Scan.from_ranges(
            0.0, "laser_forward_link", r, -math.pi / 4, angles[1] - angles[0], 0.05, 12.0
        )

    pose = (1.0, 2.0, 0.0)  # the lidar at x = 1.31: beams end at 6.31 ... beyond the wall
    assert cm.integrate(pose, scan(1.5))
    ahead = cm.cell(1.31 + 1.5 + 0.02, 2.0)
    assert ahead is not None and cm.obstacles[ahead] and cm.lethal[ahead]
    for _ in range(20):  # the obstacle left: beams now pass through its cell
        cm.integrate(pose, scan(4.0))
    assert not cm.obstacles[ahead]
    assert not cm.obstacles.any() and (cm.lethal == static_lethal).all()
    # returns on the map's own wall (within range now) stay with the static layer
    near = (4.0, 2.0, 0.0)
    for _ in range(3):
        cm.integrate(near, scan(6.0 - 4.31))
    assert not cm.obstacles.any(), "the wall was thickened by its own returns"


@pytest.mark.slow
def test_the_outline_is_the_robots_and_the_doorway_path_clears_the_arms() -> None:
    """Issue 12: the arms and hands stick out beyond the base (a hand hit the doorway's
    frame, a protective stop). Every collision geom of the robot at home (MuJoCo's
    bounding boxes, in the base's frame) lies inside the costmap's outline, which the
    controller's arc check uses; the lethal band keeps the centre within 0.07 m of the
    doorway's middle, and the path from beyond the doorway to the dock's corner keeps the
    arms' half width from the walls."""
    import mujoco

    from backends.navstack.costmap import BASE_HALF
    from gateway.robot import HOME, mjcf

    model = mujoco.MjModel.from_xml_string(mjcf(floating=True))
    data = mujoco.MjData(model)
    for n in JOINT_NAMES:
        data.qpos[model.jnt_qposadr[model.joint(n).id]] = HOME[n]
    mujoco.mj_forward(model, data)
    base = model.body("base").id
    rot, org = data.xmat[base].reshape(3, 3), data.xpos[base]
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    pts = []
    for g in range(model.ngeom):
        if model.geom_group[g] == 1 and (model.geom_contype[g] or model.geom_conaffinity[g]):
            c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
            corners = c + signs * h
            world_pts = data.geom_xpos[g] + corners @ data.geom_xmat[g].reshape(3, 3).T
            pts.append((world_pts - org) @ rot)
    xy = np.concatenate(pts)[:, :2]
    tol = 0.02  # the tyres reach 1 cm beyond the chassis' box; driving, the check pads 3 cm
    in_base = (np.abs(xy[:, 0]) <= BASE_HALF[0] + tol) & (np.abs(xy[:, 1]) <= BASE_HALF[1] + tol)
    in_arms = (
        (xy[:, 0] >= ARMS_BOX[0] - tol)
        & (xy[:, 0] <= ARMS_BOX[1] + tol)
        & (np.abs(xy[:, 1]) <= ARMS_BOX[2] + tol)
    )
    assert (in_base | in_arms).all(), xy[~(in_base | in_arms)][:5]
    assert not in_base.all(), "the arms reach beyond the base (else this test tests nothing)"
    # in the doorway (x = 3, y in [-0.5, 0.5]): through it the robot fits; turned along
    # the wall the base would still fit, but the hands would be in the frame
    cm = Costmap(reference_map(scene_model("room")))
    poses = np.array([[3.0, 0.0, 0.0], [3.0, 0.0, math.pi], [3.0, 0.0, -math.pi / 2]])
    assert cm.footprint_clear(poses).tolist() == [True, True, False]
    assert cm.lethal[cm.cell(3.0, 0.0)] == 0 and cm.lethal[cm.cell(3.0, 0.1)] == 1
    path = GlobalPlanner().plan(cm, (4.0, 1.5), (-1.65, -2.06))
    assert (cm.clearance(path) >= ARMS_BOX[2]).all(), float(cm.clearance(path).min())


def speed_at(w: NavWatch, t: float | None = None) -> float:
    """The base's ground-truth speed (m/s) over the 0.1 s before the robot's time ``t``
    (the newest sample's when None), waited for (ground truth comes over Zenoh)."""
    deadline = time.monotonic() + 30
    while True:
        with w.lock:
            t_new = w.truth[-1][0]
            at = t_new if t is None else t
            tr = np.array([p[:3] for p in w.truth if at - 0.1 <= p[0] <= at])
        if t_new >= at and len(tr) >= 2 and tr[-1, 0] - tr[0, 0] >= 0.05:
            return math.dist(tr[0, 1:], tr[-1, 1:]) / float(tr[-1, 0] - tr[0, 0])
        assert time.monotonic() < deadline, f"no ground truth around t = {at:.2f}"
        time.sleep(0.01)


def _driving_a_long_stretch(nav: Nav) -> tuple[Navigator, Any, Any]:
    """A goal along a long straight stretch in whichever room the base is, once it
    drives: the navigator, its estimators' process and the goal's handle."""
    navigator = next(p for p in nav.gw.providers if isinstance(p, Navigator))
    eng = navigator.stack.engine
    assert eng is not None
    pose = nav.w.pose()
    goal = (-1.5, -1.0, math.pi) if pose[0] < 3.0 else (3.9, 2.0, math.pi / 2)
    handle = nav.robot.base.navigate_to(*goal)
    assert sim_until(nav.b, lambda: handle.state == "driving", 10.0), handle
    return navigator, eng, handle


def test_a_stalled_control_tick_stops_the_base(nav: Nav) -> None:
    """The estimators' process stops (SIGSTOP, as a loaded machine starves it) while the
    base drives a goal at speed: the navigator's last twist runs for HOLD_S of the
    robot's time, then the base is told to stop and brakes at its own limits, instead of
    driving (or turning) on blind until the chassis's 0.5 s watchdog; once the process
    goes on, the goal is reached. (Before, the base ran on at full speed: the turns
    overshot and the corners were passed, docs/navigation.md "Under load".)"""
    b, w = nav.b, nav.w
    navigator, eng, handle = _driving_a_long_stretch(nav)
    t_end = b.robot.time + 20.0
    while speed_at(w) < 0.3:
        assert b.robot.time < t_end, "the base never drove at 0.3 m/s"
        sim_wait(b, 0.04)
    holds = len(navigator.holds)
    os.kill(eng.pid, signal.SIGSTOP)
    try:
        t0 = b.robot.time
        sim_wait(b, 0.8)
    finally:
        os.kill(eng.pid, signal.SIGCONT)
    v0 = speed_at(w, t0)
    # told to stop HOLD_S after the last tick (which came before t0), braking at the
    # chassis's 0.8 m/s^2: 0.06 m/s left 0.6 s in (from 0.32; the 0.5 s watchdog after
    # the last tick left 0.2), at rest by 0.8 s
    assert speed_at(w, t0 + 0.6) < 0.4 * v0, (v0, speed_at(w, t0 + 0.6))
    assert speed_at(w, t0 + 0.8) < 0.03
    assert len(navigator.holds) > holds and navigator.holds[-1] - t0 < HOLD_S + 0.05
    assert handle.result(timeout=300).state == "reached"


def test_an_unpaced_simulator_waits_for_a_late_control_tick(nav: Nav) -> None:
    """Lockstep: on an unpaced simulator (``speed=0``) the robot's time does not run on
    while the estimators' process is late with the next control tick (stopped here for
    0.3 s of wall time, as a loaded machine starves it): the loop waits, the base is not
    held, the goal goes on where it was. (Before, the robot's time ran 0.21 s on in
    those 0.3 s, past HOLD_S, so the hold stopped the base; a machine that starved the
    process often enough failed goals "no progress" or ended them 16 cm off.)"""
    b = nav.b
    navigator, eng, handle = _driving_a_long_stretch(nav)
    sim_wait(b, 0.5)
    holds, gave_up = len(navigator.holds), len(navigator.lockstep_timeouts)
    os.kill(eng.pid, signal.SIGSTOP)
    try:
        time.sleep(0.3)  # wall time: what the robot's time does meanwhile is the test
        t_cmd, t_stopped = navigator._cmd_t, b.robot.time
    finally:
        os.kill(eng.pid, signal.SIGCONT)
    assert t_cmd is not None and t_stopped - t_cmd <= LOCKSTEP_S + 0.01, (t_stopped, t_cmd)
    assert len(navigator.holds) == holds and len(navigator.lockstep_timeouts) == gave_up
    assert handle.result(timeout=300).state == "reached"


@pytest.mark.parametrize("goal", [(0.5, 2.3, 0.0), (2.3, -1.0, 0.0)])
def test_a_goal_facing_a_wall_close_ahead_is_reached_within_the_tolerances(
    nav: Nav, goal: tuple[float, float, float]
) -> None:
    """Goals 0.65 m from a wall, facing along it or towards it, where the outline fits
    but its turn on the spot towards the goal's heading does not fit at the goal: the
    plan's last stretch runs along the goal's heading from where the turn fits, or the
    base turns where it fits inside the 4 cm circle; reached by the robot's estimate
    within 4 cm and 0.1 rad (the stack's own tolerances: 0.04 m, 0.04 rad), by the
    ground truth within 6 cm (localization's own 1-2 cm on top). (They ended "no
    progress" 0.23-0.27 m short and 22-75 deg off, issue 24.)"""
    b, w = nav.b, nav.w
    handle = nav.robot.base.navigate_to(*goal)
    s = handle.result(timeout=600)
    found = re.search(r"by localization ([\d.]+) cm and ([\d.]+) deg", s.reason)
    assert found, s.reason
    assert float(found[1]) <= 4.0 and math.radians(float(found[2])) <= 0.1, s.reason
    sim_wait(b, 0.5)
    x, y, yaw = w.pose()
    assert math.dist((x, y), goal[:2]) <= 0.06 and abs(wrap(yaw - goal[2])) <= 0.1
