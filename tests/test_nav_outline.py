"""The robot's outline in planning and control (issue 12): the plan through the 1 m
doorway around a box fits the outline at every pose and every turn, and the controller
following it (a unicycle integrated from its commands, no physics) never puts the
outline into a wall or the box. Fast: no MuJoCo, no gateway."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from backends.navstack.costmap import Costmap
from backends.navstack.heading_lattice import HeadingLattice
from backends.navstack.map_store import OCCUPIED, GridMap
from backends.navstack.nav_task import NavTask
from backends.navstack.planner import GlobalPlanner
from backends.navstack.se2 import wrap
from backends.sim.reference_map import reference_map, scene_model

BOX = (1.6, 0.0)  # as in test_nav_goals: on the straight way to the doorway
DOOR_GOAL = (3.8, -0.25, 0.0)


def room(*boxes: tuple[float, float]) -> GridMap:
    g = reference_map(scene_model("room"))
    for bx, by in boxes:  # a 0.4 m box, its cells occupied where it covers any part
        c = np.floor((np.array([bx - 0.2, bx + 0.2]) - g.origin[0]) / g.resolution)
        r = np.floor((np.array([by - 0.2, by + 0.2]) - g.origin[1]) / g.resolution)
        g.cells[int(r[0]) : int(r[1]) + 1, int(c[0]) : int(c[1]) + 1] = OCCUPIED
    return g


def poses_along(path: np.ndarray) -> tuple[np.ndarray, list[tuple[float, float, float]]]:
    """The poses driving the path facing along it, and its corners (x, y, turn)."""
    d = np.diff(path, axis=0)
    h = np.arctan2(d[:, 1], d[:, 0])
    poses = np.concatenate([path[:-1], h[:, None]], 1)
    corners = [
        (float(path[i + 1, 0]), float(path[i + 1, 1]), wrap(float(h[i + 1] - h[i])))
        for i in range(len(h) - 1)
        if abs(wrap(float(h[i + 1] - h[i]))) > 1e-6
    ]
    return poses, corners


def test_the_lattice_is_never_more_optimistic_than_the_outline() -> None:
    """Where the lattice says the outline fits at a heading, the exact outline check
    (the controller's) agrees, at random cells of the room."""
    cm = Costmap(room(BOX))
    lat = HeadingLattice(cm, padding=0.03, cost_weight=2.0, turn_cost=0.1)
    rr, cc = np.nonzero(~cm.lethal)
    pick = np.random.default_rng(1).choice(len(rr), 3000)
    xy = cm.centre(np.stack([rr[pick], cc[pick]], 1))
    for k in range(8):
        poses = np.concatenate([xy, np.full((len(pick), 1), k * math.pi / 4)], 1)
        exact = cm.footprint_clear(poses, padding=0.03)
        said = lat.free[k][rr[pick], cc[pick]]
        assert not (said & ~exact).any(), k
        assert said.sum() > 0.9 * exact.sum(), "the lattice is too pessimistic to be useful"


def test_a_star_on_the_lattice_costs_what_dijkstra_does() -> None:
    """The lattice's A* (the grid's cost-to-go as its heuristic, on the reweighted
    graph) finds paths exactly as cheap as Dijkstra's over the whole lattice; and the
    lattice of a new costmap version (the static layer's convolution kept, the obstacle
    layer's convolved in a window) is the one convolved whole."""
    from skimage.graph import MCP_Geometric

    from backends.navstack.heading_lattice import K, _hits

    cm = Costmap(room())
    first = HeadingLattice(cm, padding=0.03, cost_weight=2.0, turn_cost=0.1)
    box = (slice(68, 77), slice(100, 109))  # (1.6, 0.0): the 0.4 m box's cells
    cm.obstacles[box] = True
    cm._inflate()
    lat = HeadingLattice(cm, padding=0.03, cost_weight=2.0, turn_cost=0.1, previous=first)
    assert lat.static_hits is first.static_hits
    whole = _hits(cm.static | cm.obstacles, cm.resolution, 0.03) < 0.5
    assert (lat.free == (whole[:K] & ~cm.lethal[None])).all()
    assert not lat.free[:, 68:77, 100:109].any()  # the box is in it

    def cost(nodes: list[tuple[int, int, int]]) -> float:
        n = lat.h * lat.w
        ids = [k * n + r * lat.w + c for k, r, c in nodes]
        return float(sum(lat.graph[a, b] for a, b in itertools.pairwise(ids)))

    costs = 1.0 + 2.0 * cm.cost
    costs[cm.lethal] = np.inf
    for start, goal, k0 in (((0.1, 0.0), DOOR_GOAL[:2], 0), ((0.0, 1.5), (-1.6, -2.0), 2),
                            ((4.0, 1.5), (0.5, -1.0), 4)):  # fmt: skip
        s, g = cm.cell(*start), cm.cell(*goal)
        assert s is not None and g is not None
        to_goal, _ = MCP_Geometric(costs, fully_connected=True).find_costs([g])
        h = to_goal * cm.resolution
        plain = lat.search((k0, *s), g, 2 * h[s] + 1)
        astar = lat.search((k0, *s), g, 2 * h[s] + 1, heuristic=h)
        assert plain is not None and astar is not None
        assert astar[0] == plain[0] and astar[-1][1:] == g
        assert cost(astar) == pytest.approx(cost(plain), abs=1e-6), (start, goal)


def test_the_plan_around_a_box_into_the_doorway_fits_the_outline() -> None:
    """The disc of the robot's half width fits a diagonal way into the doorway that the
    robot does not (0.80 m wide, 0.84 m long); the plan goes in straight: every pose
    along it, facing along it, and every turn at its corners clear the outline."""
    cm = Costmap(room(BOX))
    pl = GlobalPlanner()
    path = pl.plan(cm, (0.1, 0.0), DOOR_GOAL[:2], 0.0)
    assert pl.last_search == "lattice"
    assert math.dist(path[-1], DOOR_GOAL[:2]) < 1e-9
    poses, corners = poses_along(path)
    assert cm.footprint_clear(poses, padding=0.03).all()
    for x, y, turn in corners:
        th = np.linspace(0.0, turn, 30)
        before = poses[np.argmin(np.hypot(poses[:, 0] - x, poses[:, 1] - y)) - 1, 2]
        sweep = np.stack([np.full(30, x), np.full(30, y), before + th], 1)
        assert cm.footprint_clear(sweep, padding=0.02).all(), (x, y, turn)
    # in the doorway (its wall at x in 2.95 .. 3.05) the heading is the doorway's axis
    at_door = np.abs(poses[:, 0] - 3.0) < 0.25
    assert (np.abs(wrap(poses[at_door, 2])) < 0.05).all()
    # open space needs no lattice: across the room the grid's path is kept
    pl.plan(cm, (0.0, 1.5), (-1.6, -2.0), 0.0)
    assert pl.last_search == "grid"


@pytest.mark.slow
def test_following_the_plan_never_touches_anything() -> None:
    """The navigator's task (planner, controller, replanning) drives a unicycle from
    the start pose; the box appears once it has moved 0.1 m. It reaches the goal beyond
    the doorway, and at no step is the outline (no margin) in a wall or the box."""
    cm = Costmap(room())
    truth = Costmap(room(BOX))
    task = NavTask(1, DOOR_GOAL, cm)
    pose = (0.0, 0.0, 0.0)
    task.plan(pose, 0.0)
    t, dt, placed = 0.0, 0.04, False
    while t < 90.0:
        changed = False
        if not placed and pose[0] > 0.1:
            cm.static = truth.static.copy()
            cm._static_df = truth._static_df
            cm._inflate()
            placed = changed = True
        out = task.tick(t, pose, dt, changed)
        if out.state in ("reached", "failed"):
            break
        v, w = out.cmd
        x, y, th = pose
        pose = (
            x + v * dt * math.cos(th + w * dt / 2),
            y + v * dt * math.sin(th + w * dt / 2),
            th + w * dt,
        )
        assert truth.footprint_clear(np.array([pose]), padding=0.0)[0], (t, pose)
        t += dt
    assert out.state == "reached", out
    assert math.dist(pose[:2], DOOR_GOAL[:2]) < 0.1 and abs(wrap(pose[2])) < 0.1


@pytest.mark.parametrize("offset", [0.03, 0.05])
def test_a_base_beside_a_corner_turns_to_the_next_segment_not_round_the_point(
    offset: float,
) -> None:
    """The controller on a unicycle, 0.12 m before a corner and ``offset`` m to the side
    of the path (where a late tick leaves it under load): it turns by what the path turns
    and drives on. (Aimed at the corner's point, the carrot's curvature 2 y / L^2 grew
    without bound as the base came level with it, and the base spun on the spot away
    from the next segment, then back: 0.35 rad the wrong way at 5 cm.)"""
    from backends.navstack.controller import Controller
    from backends.navstack.map_store import FREE

    cm = Costmap(GridMap(np.full((80, 80), FREE, np.int8), 0.05, origin=(-1.0, -2.5, 0.0)))
    corners = np.array([(0.55, -0.15), (0.64, -0.62), (1.04, -1.0), (1.7, -1.0)])
    ctl = Controller()
    ctl.set_path(GlobalPlanner().densify(corners), 0.0)
    h = np.arctan2(*np.diff(corners, axis=0)[:, ::-1].T)
    pose = (0.64 - 0.12 * math.cos(h[0]) + offset, -0.62 - 0.12 * math.sin(h[0]), float(h[0]))
    yaws, t, out = [pose[2]], 0.0, "driving"
    while t < 30 and out != "arrived":
        (v, w), out = ctl.step(pose, 0.04, cm)
        x, y, th = pose
        pose = (
            x + v * 0.04 * math.cos(th + w * 0.02),
            y + v * 0.04 * math.sin(th + w * 0.02),
            th + w * 0.04,
        )
        yaws.append(pose[2])
        t += 0.04
    assert out == "arrived" and math.dist(pose[:2], corners[-1]) < 0.04
    needed = float(np.abs(np.diff(h)).sum() + abs(h[-1]))  # the path's turns, the goal's
    assert min(yaws) > h[0] - 0.15, "it turned away from the next segment"
    assert float(np.abs(np.diff(yaws)).sum()) < needed + 0.3


def test_creeping_off_after_a_turn_is_not_read_as_blocked() -> None:
    """Right after a turn on the spot beside a wall the twist is a creep with the turn's
    wz still ramping down: the arc check looks max_allowed_time_to_collision ahead, not
    the seconds that the braking distance's 5 cm take at a creep (which swept the
    outline round by most of a radian into the wall: blocked, a replan, a turn again)."""
    from backends.navstack.controller import Controller
    from backends.navstack.map_store import FREE

    cells = np.full((60, 80), FREE, np.int8)
    cells[40:, :] = OCCUPIED  # a wall from y = 2.0
    cm = Costmap(GridMap(cells, 0.05))
    y = 2.0 - 0.58  # the wall 0.58 m to the left of the base's centre
    at = np.array([[1.0, y, a] for a in (0.0, 0.3, 0.75)])
    assert cm.footprint_clear(at, 0.01).tolist() == [True, True, False]
    ctl = Controller()
    ctl.set_path(GlobalPlanner().densify(np.array([(1.0, y), (3.0, y)])), 0.0)
    ctl._align = False  # the turn onto the segment is done
    ctl.cmd = (0.0, 0.24)  # its wz, ramping down
    _, out = ctl.step((1.0, y, 0.0), 0.04, cm)
    assert out == "driving"
