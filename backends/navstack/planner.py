"""The global planner: the cheapest path on the costmap, then shortened and densified.

Like Nav2's NavFn and Smac 2D, it searches the 8-connected grid for the path of least
``sum length * (1 + cost_weight * cost)`` (scikit-image's
:class:`skimage.graph.MCP_Geometric`, Dijkstra's algorithm with diagonal steps weighted
by sqrt 2), lethal cells being impassable, so the path keeps to the middle of free space
as the inflation asks. The grid path is then **shortened** (a string pull: from each
kept point, the farthest later point reachable by a straight segment whose worst cost is
no worse than the worst cost of the path it replaces, so the shortcut never passes
closer to an obstacle than the plan did) and **densified** to ``spacing`` metres.

A goal outside the map, on a lethal cell (inside or too close to an obstacle) or in a
region the start cannot reach fails with :class:`PlanError`, whose message says which.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from skimage.graph import MCP_Geometric

from .costmap import Costmap
from .distance_field import F64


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

    def plan(self, cm: Costmap, start: tuple[float, float], goal: tuple[float, float]) -> F64:
        """The path (N, 2) in ``map`` from ``start`` to ``goal``, both included."""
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
        cum, _ = mcp.find_costs([s_free], [g])
        if not np.isfinite(cum[g]):
            raise PlanError(
                f"no collision-free path to {_where(*goal)}: it is enclosed by obstacles"
            )
        cells = np.asarray(mcp.traceback(g), np.intp)
        pts = cm.centre(cells)
        pts[0] = start if s_free == s else pts[0]
        pts[-1] = goal
        if s_free != s:
            pts = np.vstack([np.asarray(start, np.float64)[None], pts])
        return self.densify(self.shorten(cm, pts))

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

    def shorten(self, cm: Costmap, pts: F64) -> F64:
        """The string pull described in the module docstring."""
        if len(pts) <= 2:
            return pts
        cost_at = np.minimum(self._cost(cm, pts), 1.0)  # a lethal start caps at 1
        out = [0]
        i = 0
        n = len(pts)
        while i < n - 1:
            best = i + 1
            # the farthest j whose segment is no worse than the path i..j (worst cost)
            worst = np.maximum.accumulate(cost_at[i:])
            for j in range(n - 1, i + 1, -1):
                if self._segment_cost(cm, pts[i], pts[j]) <= worst[j - i] + 1e-6:
                    best = j
                    break
            out.append(best)
            i = best
        return pts[out]

    def _segment_cost(self, cm: Costmap, a: F64, b: F64) -> float:
        n = max(2, math.ceil(float(np.hypot(*(b - a))) / (0.5 * cm.resolution)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        c = self._cost(cm, a[None] + t * (b - a)[None])
        return float(c.max())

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


def path_length(pts: F64) -> float:
    return float(np.hypot(*np.diff(pts, axis=0).T).sum()) if len(pts) > 1 else 0.0
