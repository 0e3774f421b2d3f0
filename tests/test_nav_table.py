"""Goals beside and under the table of ``room``, end to end through a real gateway on
Zenoh and the real physics: the table top (0.71-0.75 m high) overhangs its leg, the
lidars at 0.3 m see only the leg, and the robot is 1.4 m tall. Each goal is either
reached with nothing of the robot touching the table, or refused at once as inside an
obstacle or too close to one for the base (the reference map has the top's footprint,
backends/sim/reference_map.py); no protective stop. (Before, (1.8, 0.95, 90 deg) was
planned under the top and ended in a protective stop when the thigh and shank hit it,
issue 24.)"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import pytest

from backends.navstack.map_store import FREE, OCCUPIED, GridMap
from backends.navstack.se2 import wrap
from backends.sim import SimBackend
from backends.sim.reference_map import reference_map, robot_height, scene_model
from backends.sim.world import TABLE
from gateway.client import Robot, connect
from gateway.server import Gateway

from .conftest import free_port, locator
from .sim_helpers import NavWatch, sim_until, sim_wait

#: goals driven in the robot's time on an unpaced simulator (as test_nav_goals): the
#: gateway's start and a goal take minutes of wall time beside CPU hogs
pytestmark = pytest.mark.timeout(600)

#: the robot's geoms are in group 1 (backends/sim/world.py)
ROBOT_GROUP = 1


@dataclass
class Table:
    b: SimBackend
    robot: Robot
    w: NavWatch
    touches: list[float]


@pytest.fixture(scope="module")
def table(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Table]:
    port = free_port()
    b = SimBackend(speed=0.0)
    gw = Gateway(b, listen=[locator(port)], state_dir=tmp_path_factory.mktemp("state"))
    model, data = b.robot.model, b.robot.data
    table_body = model.body("table").id
    touches: list[float] = []

    def contacts(_: Any) -> None:
        for c in data.contact[: data.ncon]:
            on_table = model.geom_bodyid[[c.geom1, c.geom2]] == table_body
            other = c.geom2 if on_table[0] else c.geom1
            if on_table.any() and model.geom_group[other] == ROBOT_GROUP:
                touches.append(data.time)

    b.on_cycle(contacts)
    try:
        with connect(locator(port), timeout=30) as robot:
            watch = NavWatch(robot)
            assert sim_until(b, lambda: bool(watch.truth), 5.0)
            yield Table(b, robot, watch, touches)
            watch.close()
    finally:
        gw.close()


def no_stop(t: Table) -> None:
    stops = [e for e in t.w.events if e.code == "protective_stop"]
    assert not stops, f"a protective stop: {stops[0]}"
    assert not t.touches, f"the robot touched the table at t = {t.touches[:3]}"


def at(g: GridMap, x: float, y: float) -> int:
    c = int((x - g.origin[0]) // g.resolution)
    r = int((y - g.origin[1]) // g.resolution)
    return int(g.cells[r, c])


def test_the_table_is_the_one_the_goals_are_about() -> None:
    x, y, hx, hy, h = TABLE
    assert (x - hx, x + hx, y - hy, y + hy, h) == pytest.approx((1.4, 2.2, 1.0, 2.2, 0.75))


def test_the_reference_map_has_the_table_tops_footprint() -> None:
    """The top's footprint is occupied out to its edges (x 1.4-2.2, y 1.0-2.2), though
    only its leg (x, y 1.75-1.85 / 1.55-1.65) reaches the lidars' height; the floor a
    cell beyond its edges is free."""
    g = reference_map(scene_model("room"))
    for x, y in ((1.5, 1.15), (1.42, 1.02), (2.18, 2.18), (1.42, 2.18), (2.18, 1.02)):
        assert at(g, x, y) == OCCUPIED, (x, y)
    for x, y in ((1.33, 1.6), (2.27, 1.6), (1.8, 0.93), (0.5, 0.5)):
        assert at(g, x, y) == FREE, (x, y)


def test_what_the_reference_map_marks_is_what_is_below_the_robots_top() -> None:
    """Static geoms meeting the band from the floor to the robot's height at home (from
    its model: the head's top, 1.6-1.9 m) are marked, boxes and cylinders alike; a
    shelf above the head and a movable box are not."""
    top = robot_height()
    assert 1.6 <= top <= 1.9, top
    model = mujoco.MjModel.from_xml_string(
        f"""<mujoco><worldbody>
        <geom type="box" pos="0 0 1.25" size="3 0.05 1.25"/>
        <geom type="box" pos="0 1 {top - 0.05:g}" size="0.2 0.2 0.02"/>
        <geom type="cylinder" pos="1 1 1.0" size="0.2 0.02"/>
        <geom type="box" pos="-1 1 {top + 0.05:g}" size="0.2 0.2 0.02"/>
        <body pos="2 1 0.2"><freejoint/><geom type="box" size="0.2 0.2 0.2"/></body>
        </worldbody></mujoco>"""
    )
    g = reference_map(model)
    assert at(g, 0.0, 1.0) == OCCUPIED  # a board just below the robot's top
    assert at(g, 1.0, 1.0) == OCCUPIED and at(g, 1.15, 1.0) == OCCUPIED  # the disc
    assert at(g, -1.0, 1.0) == FREE  # just above it
    assert at(g, 2.0, 1.0) == FREE  # movable
    assert np.count_nonzero(g.cells == OCCUPIED) > 0


@pytest.mark.parametrize(
    ("goal", "why"),
    [
        # beside the top's -y edge (y = 1.0), facing it: the goal; 0.65 m from
        # the leg, so the lidars' costmap had it free
        ((1.8, 0.95, math.pi / 2), "does not fit"),
        # under the top, 0.5 m from the leg
        ((1.5, 1.15, 0.0), "inside an obstacle"),
        # beside the top's +x edge (x = 2.2), facing it, 0.75 m from the leg
        ((2.6, 1.6, math.pi), "does not fit"),
    ],
)
def test_a_goal_under_or_too_close_to_the_top_is_refused_at_once(
    table: Table, goal: tuple[float, float, float], why: str
) -> None:
    t = table
    start, t0 = t.w.pose(), t.b.robot.time
    nav = t.robot.base.navigate_to(*goal)
    assert nav.wait(120), nav
    assert t.b.robot.time - t0 < 2.0, "at once: before the robot's clock moved 2 s"
    s = nav.status
    assert s is not None and s.state == "failed" and why in s.reason, s
    sim_wait(t.b, 0.5)
    assert math.dist(t.w.pose()[:2], start[:2]) < 0.01, "the base did not move"
    no_stop(t)


@pytest.mark.parametrize(
    "goal",
    [
        # facing the top's -x edge (x = 1.4): the hands' box ends 0.23 m short of it,
        # where the outline's turn on the spot fits too (the goals 0.65 m from a face,
        # whose turn does not fit, are test_nav_goals' walls: at load average 14 one
        # here ended "no progress" 8 cm short, no contact)
        (0.6, 1.6, 0.0),
        # facing the top's -y edge (y = 1.0) from below the table, as the goal
        # would be where the robot fits: the hands 0.18 m short of it
        (1.8, 0.25, math.pi / 2),
    ],
)
def test_a_goal_beside_the_table_where_the_robot_fits_is_reached_without_touching_it(
    table: Table, goal: tuple[float, float, float]
) -> None:
    t = table
    nav = t.robot.base.navigate_to(*goal)
    assert nav.wait(900), nav
    s = nav.status
    assert s is not None and s.state == "reached", s
    sim_wait(t.b, 0.5)
    x, y, yaw = t.w.pose()
    assert math.dist((x, y), goal[:2]) <= 0.1 and abs(wrap(yaw - goal[2])) <= 0.15
    no_stop(t)
