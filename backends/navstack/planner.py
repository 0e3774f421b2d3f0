"""The global planner: the cheapest path on the costmap that the robot's outline fits.

Like Nav2's NavFn and Smac 2D, it first searches the 8-connected grid for the path of
least ``sum length * (1 + cost_weight * cost)`` (scikit-image's
:class:`skimage.graph.MCP_Geometric`, Dijkstra's algorithm with diagonal steps weighted
by sqrt 2), lethal cells (a disc of the robot's half width around the centre) being
impassable, so the path keeps to the middle of free space as the inflation asks. The
grid path is then **shortened** (a string pull: from each kept point, the farthest
later point reachable by a straight segment whose worst cost is no worse than the worst
cost of the path it replaces, so the shortcut never passes closer to an obstacle than
the plan did) with the robot's **outline** checked: the base drives facing along each
segment and turns on the spot at its corners (:mod:`.controller`), so a segment is kept
only if the outline at the segment's heading is clear all along it, and the turns at
both of its ends (every heading between, in ``turn_step`` rad steps) are clear too.

A disc is not the robot: a path that enters a narrow passage (the 1 m doorway, the
robot being 0.80 m wide and 0.84 m long) at an angle, or turns just in front of it,
fits the disc but not the outline, and no shortening mends that. When the grid path
cannot be shortened into segments and turns that all fit, the planner searches again
on the :class:`~.heading_lattice.HeadingLattice` (heading, row, col), whose moves and
turns fit the outline by construction (as Nav2's Smac planners check the footprint at
each heading), and shortens that path the same way.

The result is densified to ``spacing`` metres (the corners kept). A goal outside the
map, on a lethal cell (inside or too close to an obstacle) or in a region the start
cannot reach fails with :class:`PlanError`, whose message says which.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from skimage.graph import MCP_Geometric

from .costmap import Costmap
from .distance_field import F64
from .heading_lattice import HeadingLattice
from .se2 import wrap


class PlanError(Exception):
    """No plan: the message says why (outside the map, in an obstacle, unreachable)."""


@dataclass(frozen=True)
class PlannerParams:
    #: how much the inflation cost lengthens a step (NavFn's cost_factor)
    cost_weight: float = 2.0
    #: the path's point spacing (m)
    spacing: float = 0.05
    #: a start on a lethal cell (the base near an obstacle) plans from the nearest free
    #: cell within this distance (m)
    start_escape: float = 0.4
    #: the outline's margin for the segments and turns the plan keeps (m)
    padding: float = 0.03
    #: the heading step of a turn's check (rad)
    turn_step: float = 0.05
    #: what a turn on the spot of 45 degrees costs on the heading lattice (m of path)
    turn_cost: float = 0.1
    #: where the goal's turn does not fit: how far behind the goal (m, along its
    #: heading) the last stretch may begin, the nearest tried first
    approach_dists: tuple[float, ...] = (0.25, 0.4, 0.6, 0.8)
    #: the headings the last stretch may arrive with: the goal's +- multiples of this
    #: (rad), and how many extra plans the search may cost at most
    approach_heading_step: float = 0.15
    approach_plans: int = 6

    def __post_init__(self) -> None:
        if not self.cost_weight >= 0:
            raise ValueError(f"cost_weight must be >= 0, got {self.cost_weight}")
        if not 0.01 <= self.spacing <= 0.5:
            raise ValueError(f"spacing must be in [0.01, 0.5] m, got {self.spacing}")


def _where(x: float, y: float) -> str:
    return f"({x:.2f}, {y:.2f})"


class GlobalPlanner:
    def __init__(self, params: PlannerParams | None = None) -> None:
        self.params = params or PlannerParams()
        self._lattice: HeadingLattice | None = None
        #: how the last plan was found: "grid" or "lattice" (tests, benchmarks)
        self.last_search = ""

    def plan(
        self,
        cm: Costmap,
        start: tuple[float, float],
        goal: tuple[float, float],
        start_yaw: float | None = None,
        goal_yaw: float | None = None,
    ) -> F64:
        """The path (N, 2) in ``map`` from ``start`` to ``goal``, both included;
        ``start_yaw``, the robot's heading, makes the first turn checked too.

        With ``goal_yaw``, where the outline cannot turn at the goal from the heading the
        path arrives with to ``goal_yaw`` (a goal facing a wall close ahead: the turn's
        sweep hits it), the path's last stretch is straight, at the heading nearest the
        plain path's whose turn to ``goal_yaw`` fits at the goal (``goal_yaw`` itself
        where that is all that fits): it goes to a point 0.25-0.8 m behind the goal on
        that heading, the nearest whose turn fits, and from there straight on, so the
        base turns before the last stretch, where there is room (issue 24). When none
        fits the plain path stands, and the goal fails saying how far from it the base
        stopped."""
        path = self._plan(cm, start, goal, start_yaw)
        if goal_yaw is None or len(path) < 2:
            return path
        natural = _heading(path[-2], path[-1])
        g = np.asarray(goal, np.float64)
        if self._turn_clear(cm, g, natural, goal_yaw):
            return path
        # the headings the last stretch may arrive with, nearest the plain path's first,
        # each whose turn to the goal's heading fits at the goal
        step = self.params.approach_heading_step
        cands = [wrap(goal_yaw + k * step) for k in range(-10, 11)]
        cands.sort(key=lambda h: abs(wrap(h - natural)))
        plans = 0
        for h in cands:
            if not self._turn_clear(cm, g, h, goal_yaw):
                continue
            u = np.array([math.cos(h), math.sin(h)])
            for back in self.params.approach_dists:
                pre = g - back * u
                if not self._segment_clear(cm, pre, g, h):
                    break  # a longer stretch crosses the same obstacle
                if plans >= self.params.approach_plans:
                    return path
                plans += 1
                try:
                    head = self._plan(cm, start, (float(pre[0]), float(pre[1])), start_yaw)
                except PlanError:
                    continue
                arrive = _heading(head[-2], head[-1]) if len(head) > 1 else start_yaw
                if arrive is None or self._turn_clear(cm, pre, arrive, h):
                    self.last_search += " + approach"
                    return np.vstack([head, self.densify(np.stack([pre, g]))[1:]])
        return path

    def _plan(
        self,
        cm: Costmap,
        start: tuple[float, float],
        goal: tuple[float, float],
        start_yaw: float | None = None,
    ) -> F64:
        g = cm.cell(*goal)
        if g is None:
            raise PlanError(f"the goal {_where(*goal)} is outside the map")
        if cm.static[g]:
            raise PlanError(f"the goal {_where(*goal)} is inside an obstacle or unmapped space")
        if cm.lethal[g]:
            raise PlanError(
                f"the goal {_where(*goal)} is within {cm.params.robot_radius:.2f} m of an "
                "obstacle: the base does not fit there"
            )
        s = cm.cell(*start)
        if s is None:
            raise PlanError(f"the robot {_where(*start)} is outside the map")
        s_free = self._escape(cm, s)
        if s_free is None:
            raise PlanError(
                f"the robot {_where(*start)} is boxed in: no free cell within "
                f"{self.params.start_escape:.2f} m"
            )
        costs = 1.0 + self.params.cost_weight * cm.cost
        costs[cm.lethal] = np.inf
        mcp = MCP_Geometric(costs, fully_connected=True)
        # from the goal, over the whole map: every cell's cost to go, the lattice's
        # heuristic (the start's way is traced back from the same search)
        to_goal, _ = mcp.find_costs([g])
        if not np.isfinite(to_goal[s_free]):
            raise PlanError(
                f"no collision-free path to {_where(*goal)}: it is enclosed by obstacles"
            )
        cells = np.asarray(mcp.traceback(s_free), np.intp)[::-1]
        pts = cm.centre(cells)
        pts[0] = start if s_free == s else pts[0]
        pts[-1] = goal
        if s_free != s:
            pts = np.vstack([np.asarray(start, np.float64)[None], pts])
        path, fits = self.shorten(cm, pts, None, start_yaw, give_up=True)
        self.last_search = "grid"
        if not fits:
            # the outline's path is longer than the disc's, but not by twice
            heuristic = to_goal * cm.resolution
            limit = 2.0 * float(heuristic[s_free]) + 1.0
            found = self._on_lattice(cm, start, s_free, g, goal, start_yaw, limit, heuristic)
            if found is not None:
                path = found
                self.last_search = "lattice"
            else:
                path, _ = self.shorten(cm, pts, None, start_yaw)
        return self.densify(path)

    def _on_lattice(
        self,
        cm: Costmap,
        start: tuple[float, float],
        s_free: tuple[int, int],
        g: tuple[int, int],
        goal: tuple[float, float],
        start_yaw: float | None,
        limit: float,
        heuristic: F64 | None = None,
    ) -> F64 | None:
        """The path found on the heading lattice and shortened, None when the lattice
        has none (the grid's path then stands: the controller's checks stop the base
        before its outline touches anything)."""
        pr = self.params
        lat = self._lattice
        if lat is None or lat.cm is not cm or lat.version != cm.version:
            lat = self._lattice = HeadingLattice(
                cm, pr.padding, pr.cost_weight, pr.turn_cost, previous=lat
            )
        yaw = start_yaw if start_yaw is not None else 0.0
        k0 = lat.heading_of(yaw)
        order = sorted(range(len(lat.free)), key=lambda k: abs(wrap((k - k0) * math.pi / 4)))
        first = [k for k in order if lat.free[k][s_free]]
        if not first:
            return None
        nodes = lat.search((first[0], *s_free), g, limit, heuristic)
        if nodes is None:
            return None
        cells: list[tuple[int, int]] = []
        heads: list[float] = []
        for k, r, c in nodes:  # turns on the spot repeat a cell: its last heading leaves
            if cells and cells[-1] == (r, c):
                heads[-1] = k * math.pi / 4
            else:
                cells.append((r, c))
                heads.append(k * math.pi / 4)
        pts = cm.centre(np.asarray(cells, np.intp))
        if s_free == cm.cell(*start):
            pts[0] = start
        else:
            pts = np.vstack([np.asarray(start, np.float64)[None], pts])
            heads.insert(0, math.atan2(pts[1, 1] - pts[0, 1], pts[1, 0] - pts[0, 0]))
        pts[-1] = goal
        path, _ = self.shorten(cm, pts, np.asarray(heads), start_yaw)
        return path

    def _escape(self, cm: Costmap, s: tuple[int, int]) -> tuple[int, int] | None:
        if not cm.lethal[s]:
            return s
        k = math.ceil(self.params.start_escape / cm.resolution)
        r0, c0 = max(s[0] - k, 0), max(s[1] - k, 0)
        win = ~cm.lethal[r0 : s[0] + k + 1, c0 : s[1] + k + 1]
        if not win.any():
            return None
        rr, cc = np.nonzero(win)
        d = (rr + r0 - s[0]) ** 2 + (cc + c0 - s[1]) ** 2
        i = int(np.argmin(d))
        if d[i] * cm.resolution**2 > self.params.start_escape**2:
            return None
        return (int(rr[i] + r0), int(cc[i] + c0))

    def shorten(
        self,
        cm: Costmap,
        pts: F64,
        heads: F64 | None = None,
        yaw: float | None = None,
        give_up: bool = False,
    ) -> tuple[F64, bool]:
        """The string pull described in the module docstring, and whether every kept
        segment and turn fits the outline. ``heads[i]`` is the heading the path leaves
        point ``i`` with (the lattice's; the direction to the next point when None),
        ``yaw`` the robot's heading at the start (None: the first turn is not checked).
        Where no shortcut fits, the next point is kept as it is (with ``give_up``, the
        pull stops there and returns what it has, and False)."""
        if len(pts) <= 2:
            fits = yaw is None or self._turn_clear(cm, pts[0], yaw, _heading(pts[0], pts[-1]))
            return pts, fits
        lattice = heads is not None
        if heads is None:
            d = np.diff(pts, axis=0)
            heads = np.append(np.arctan2(d[:, 1], d[:, 0]), 0.0)
        cost_at = np.minimum(self._cost(cm, pts), 1.0)  # a lethal start caps at 1
        out = [0]
        i = 0
        n = len(pts)
        arrive = yaw
        fits = True
        while i < n - 1:
            best, phi = i + 1, float(heads[i])
            # the farthest j whose segment is no worse than the path i..j (worst cost)
            # and whose segment and turns the outline fits
            worst = np.maximum.accumulate(cost_at[i:])
            seg = self._segment_costs(cm, pts[i], pts[i + 1 :])
            seg[0] = 0.0  # the path's own next step is always a candidate
            fan = _TurnFan(cm, pts[i], arrive, self.params) if arrive is not None else None
            for j in np.flatnonzero(seg <= worst[1:] + 1e-6)[::-1] + i + 1:
                h = _heading(pts[i], pts[j])
                if fan is not None and not fan.clear_to(h):
                    continue
                # the lattice's heading at j has a way on that fits: the turn to it
                # must fit too (the grid's next step promises nothing: there the turn
                # is checked with the next segment's, as this one's at i)
                if lattice and j < n - 1 and not self._turn_clear(cm, pts[j], h, float(heads[j])):
                    continue
                if self._segment_clear(cm, pts[i], pts[j], h):
                    best, phi = j, h
                    break
            else:
                fits = False
                if give_up:
                    return pts[out], False
            out.append(int(best))
            arrive = phi
            i = best
        return pts[out], fits

    def _turn_clear(
        self, cm: Costmap, p: F64, h0: float, h1: float, padding: float | None = None
    ) -> bool:
        dh = wrap(h1 - h0)
        n = math.ceil(abs(dh) / self.params.turn_step)
        if n == 0:
            return True
        th = h0 + dh * np.linspace(0.0, 1.0, n + 1)
        poses = np.stack([np.full(n + 1, p[0]), np.full(n + 1, p[1]), th], 1)
        pad = self.params.padding if padding is None else padding
        return bool(cm.footprint_clear(poses, pad).all())

    def _segment_clear(self, cm: Costmap, a: F64, b: F64, h: float) -> bool:
        n = max(2, math.ceil(float(np.hypot(*(b - a))) / (0.5 * cm.resolution)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        xy = a[None] + t * (b - a)[None]
        poses = np.concatenate([xy, np.full((n, 1), h)], 1)
        return bool(cm.footprint_clear(poses, self.params.padding).all())

    def _segment_costs(self, cm: Costmap, a: F64, bs: F64) -> F64:
        """The worst cost along each segment from ``a`` to one of ``bs`` (M, 2),
        sampled every half cell (all at once: the pull tries them all)."""
        length = float(np.hypot(*(bs - a).T).max())
        n = max(2, math.ceil(length / (0.5 * cm.resolution)) + 1)
        t = np.linspace(0.0, 1.0, n)[None, :, None]
        xy = a[None, None] + t * (bs - a)[:, None, :]
        c = self._cost(cm, xy.reshape(-1, 2)).reshape(len(bs), n)
        return np.asarray(c.max(axis=1), np.float64)

    @staticmethod
    def _cost(cm: Costmap, pts: F64) -> F64:
        res = cm.resolution
        c = np.floor((pts[:, 0] - cm.origin[0]) / res).astype(np.intp)
        r = np.floor((pts[:, 1] - cm.origin[1]) / res).astype(np.intp)
        h, w = cm.shape
        inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        out = np.full(len(pts), np.inf)
        rr, cc = r[inside], c[inside]
        out[inside] = np.where(cm.lethal[rr, cc], np.inf, cm.cost[rr, cc])
        return out

    def densify(self, pts: F64) -> F64:
        """Points every ``spacing`` m along the polyline (its vertices kept)."""
        out = [pts[:1]]
        for a, b in itertools.pairwise(pts):
            n = max(1, math.ceil(float(np.hypot(*(b - a))) / self.params.spacing))
            t = np.arange(1, n + 1, dtype=np.float64)[:, None] / n
            out.append(a[None] + t * (b - a)[None])
        return np.vstack(out)


class _TurnFan:
    """The turns on the spot at ``p`` from heading ``h0``, checked as the string pull
    asks for them: the headings ``h0 +- m turn_step`` each way are checked once, a batch
    at a time, and remembered (the pull tries many turns from one point, all from the
    same heading), then the turn's own last heading; as :meth:`GlobalPlanner.
    _turn_clear`, no sampled heading more than ``turn_step`` from the next."""

    def __init__(self, cm: Costmap, p: F64, h0: float, params: PlannerParams) -> None:
        self.cm, self.p, self.h0 = cm, p, h0
        self.step, self.padding = params.turn_step, params.padding
        self.clear = [0, 0]  # each way (left, right): samples 1..clear[d] are clear
        self.blocked: list[int | None] = [None, None]  # the first blocked sample, if known
        self.start_ok: bool | None = None

    def _poses(self, th: F64) -> F64:
        n = len(th)
        return np.stack([np.full(n, self.p[0]), np.full(n, self.p[1]), th], 1)

    def clear_to(self, h1: float) -> bool:
        dh = wrap(h1 - self.h0)
        d = 0 if dh >= 0 else 1
        need = max(0, math.ceil(abs(dh) / self.step - 1e-9) - 1)  # samples before h1
        stop = self.blocked[d]
        if stop is not None and need >= stop:
            return False
        if self.start_ok is None or need > self.clear[d]:
            m = np.arange(self.clear[d] + 1, max(need, self.clear[d]) + 1, dtype=np.float64)
            th = self.h0 + (1.0 if d == 0 else -1.0) * self.step * m
            if self.start_ok is None:
                th = np.append(th, self.h0)
            ok = self.cm.footprint_clear(self._poses(th), self.padding)
            if self.start_ok is None:
                self.start_ok, ok = bool(ok[-1]), ok[:-1]
            if len(ok) and not ok.all():
                first = self.clear[d] + 1 + int(np.argmin(ok))
                self.blocked[d], self.clear[d] = first, first - 1
                return False
            self.clear[d] += len(ok)
        if not self.start_ok:
            return False
        return bool(self.cm.footprint_clear(self._poses(np.array([h1])), self.padding)[0])


def _heading(a: F64, b: F64) -> float:
    return math.atan2(float(b[1] - a[1]), float(b[0] - a[0]))


def path_length(pts: F64) -> float:
    return float(np.hypot(*np.diff(pts, axis=0).T).sum()) if len(pts) > 1 else 0.0
