"""The robot's configuration space by heading, and the cheapest path through it.

The robot is not round: its outline (the base's box and the arms' at home,
:func:`~.costmap.footprint`) is 0.80 m wide but reaches 0.54 m ahead of its centre and
sweeps a circle of 0.71 m when it turns on the spot. A plan for its centre alone (a
disc of its half width) fits through the 1 m doorway only on a line straight through
it, and turning in front of the frame puts a hand into it. So, as Nav2's Smac planners
do (the footprint checked at each of a set of headings), the search runs on
**(heading, row, col)**:

* ``K = 8`` headings ``theta_k = k pi / 4``; at heading ``k`` the robot may move one
  cell in that direction (the base drives facing along its path: a swerve base could
  crab, but its lidars look ahead and behind), or turn on the spot to ``k +- 1``;
* a move is allowed where the outline at ``theta_k`` is clear at both cells, a turn
  where the outline is clear at every heading in ``[theta_k, theta_{k+1}]`` (the sweep);
* clear means no occupied cell (static or obstacle layer) under the outline grown by
  ``padding`` and half a cell (the cells are squares): the occupied cells convolved
  with the outline's mask (an FFT convolution, ``scipy.fft``). The convolution is
  linear, so the static layer's is made once per costmap and kept by the next version's
  lattice, and only the obstacle layer's cells are convolved anew, in a window around
  them (a costmap change is the obstacle layer's: a few cells, not the map).

Step costs are ``length (1 + cost_weight * cost)`` as in the 2D search, a turn costs
``turn_cost`` m per 45 degrees. The search is **A*** with the 2D search's cost-to-go
as its heuristic (what Smac's Hybrid-A* calls the obstacle heuristic: the cheapest way
to the goal for the disc, on the same step costs, so never more than the lattice's,
which only removes moves and adds turns: admissible and consistent). A* is run as
Dijkstra's algorithm (scipy's ``csgraph.dijkstra``, compiled) on the graph reweighted
by the heuristic, ``w'(u, v) = w(u, v) + h(v) - h(u) >= 0``, whose shortest paths are
the graph's and whose distances are A*'s ``f - h(start)``: bounded by a ``limit``
that grows until the goal is reached, it settles only the nodes A* would expand (f
below the bound), a few thousand where plain Dijkstra settled the whole lattice within
twice the disc's cost. The planner then shortens the result with the exact outline
check (:meth:`~.costmap.Costmap.footprint_clear`).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Final

import numpy as np
from numpy.typing import NDArray
from scipy import fft as sfft
from scipy import sparse
from scipy.sparse.csgraph import dijkstra

from .costmap import ARMS_BOX, BASE_HALF, Costmap

K: Final = 8
#: the heuristic of a cell from which the disc cannot reach the goal: neither can the
#: lattice (finite, so that the reweighted edges stay numbers, and beyond any bound)
UNREACHABLE: Final = 1e6
#: A*'s first bound on ``f - h(start)`` (m of path: the excess over the disc's way),
#: and its growth while the goal is beyond it (a search costs what it settles: small
#: steps waste little on a near goal, and a far one takes a few more)
FIRST_BOUND: Final = 0.5
BOUND_GROWTH: Final = 1.6
#: the grid move of each heading, (d_row, d_col): row is y, col is x
MOVES: Final = tuple(
    (round(math.sin(k * math.pi / 4)), round(math.cos(k * math.pi / 4))) for k in range(K)
)


@lru_cache(maxsize=8)
def _masks(resolution: float, padding: float) -> tuple[NDArray[np.float64], ...]:
    """Convolution kernels (reflected outline masks): ``K`` for the headings, then
    ``K`` for the sweeps from ``theta_k`` to ``theta_{k+1}``."""
    grow = padding + 0.5 * resolution * math.sqrt(2)
    reach = math.hypot(ARMS_BOX[1], ARMS_BOX[2]) + grow
    m = math.ceil(reach / resolution) + 1
    d = np.arange(-m, m + 1) * resolution
    dx, dy = np.meshgrid(d, d)  # [row, col]: dy along rows

    def inside(th: float) -> NDArray[np.bool_]:
        c, s = math.cos(th), math.sin(th)
        u, v = c * dx + s * dy, -s * dx + c * dy  # offsets in the robot's frame
        base = (np.abs(u) <= BASE_HALF[0] + grow) & (np.abs(v) <= BASE_HALF[1] + grow)
        arms = (
            (u >= ARMS_BOX[0] - grow)
            & (u <= ARMS_BOX[1] + grow)
            & (np.abs(v) <= ARMS_BOX[2] + grow)
        )
        return np.asarray(base | arms, np.bool_)

    out = []
    for k in range(K):
        out.append(inside(k * math.pi / 4))
    for k in range(K):
        swept = np.zeros_like(out[0])
        for th in np.linspace(k * math.pi / 4, (k + 1) * math.pi / 4, 24):
            swept |= inside(float(th))
        out.append(swept)
    # an occupied cell o collides with the robot at c when o - c is in the outline:
    # the convolution's kernel is the outline reflected
    return tuple(a[::-1, ::-1].astype(np.float64) for a in out)


@lru_cache(maxsize=16)
def _spectra(
    shape: tuple[int, int], resolution: float, padding: float
) -> tuple[tuple[int, int], int, NDArray[np.complex128]]:
    """The kernels' spectra for maps of ``shape``: the FFT size, the kernels' half
    size and the spectra (2K, ...), computed once."""
    kernels = np.stack(_masks(resolution, padding))
    m = kernels.shape[1] // 2
    size = (sfft.next_fast_len(shape[0] + 2 * m), sfft.next_fast_len(shape[1] + 2 * m))
    return size, m, sfft.rfft2(kernels, size)


@lru_cache(maxsize=4)
def _structure(h: int, w: int) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """The graph's fixed CSR structure: three edges out of every node (heading, row,
    col), the move along its heading (to itself off the map) and the turns to
    ``k + 1`` and ``k - 1``; which of them exist is in the weights (inf: none)."""
    n = h * w
    r, c = np.divmod(np.arange(n), w)
    out = np.empty((K, n, 3), np.int64)
    cell = np.arange(n)
    for k, (dr, dc) in enumerate(MOVES):
        r2, c2 = r + dr, c + dc
        inside = (r2 >= 0) & (r2 < h) & (c2 >= 0) & (c2 < w)
        out[k, :, 0] = k * n + np.where(inside, r2 * w + c2, cell)
        out[k, :, 1] = ((k + 1) % K) * n + cell
        out[k, :, 2] = ((k - 1) % K) * n + cell
    indptr = np.arange(0, 3 * K * n + 1, 3, dtype=np.int32)
    return out.ravel().astype(np.int32), indptr


@lru_cache(maxsize=4)
def _sources(h: int, w: int) -> NDArray[np.intp]:
    """The source node of each edge of :func:`_structure`'s layout."""
    return np.repeat(np.arange(K * h * w, dtype=np.intp), 3)


#: an obstacle window's sides are rounded up to this many cells (few FFT sizes, cached)
WINDOW_STEP: Final = 16


def _hits(occ: NDArray[np.bool_], resolution: float, padding: float) -> NDArray[np.float64]:
    """(2K, rows, cols): how many occupied cells of ``occ`` lie under the outline at
    each heading (then each sweep) placed at each cell; > 0.5 is a collision."""
    h, w = occ.shape
    size, m, spectra = _spectra((h, w), resolution, padding)
    out: NDArray[np.float64] = sfft.irfft2(
        sfft.rfft2(occ.astype(np.float64), size)[None] * spectra, size
    )[:, m : m + h, m : m + w]
    return out


class HeadingLattice:
    """The graph of one costmap version; :meth:`search` finds paths on it. ``previous``,
    the lattice of an earlier version of the same costmap, lends its static layer's
    convolution."""

    def __init__(
        self,
        cm: Costmap,
        padding: float,
        cost_weight: float,
        turn_cost: float,
        previous: HeadingLattice | None = None,
    ) -> None:
        self.cm = cm
        self.version = cm.version
        h, w = cm.shape
        self.h, self.w = h, w
        self.padding = padding
        self.static_hits: NDArray[np.float64] = (
            previous.static_hits
            if previous is not None and previous.cm is cm and previous.padding == padding
            else _hits(cm.static, cm.resolution, padding)
        )
        hits = self.static_hits
        rr, cc = np.nonzero(cm.obstacles & ~cm.static)
        if len(rr):
            m = _masks(cm.resolution, padding)[0].shape[0] // 2
            r0, c0 = max(int(rr.min()) - m, 0), max(int(cc.min()) - m, 0)
            r1, c1 = min(int(rr.max()) + m + 1, h), min(int(cc.max()) + m + 1, w)
            wh, ww = (-(-(r1 - r0) // WINDOW_STEP) * WINDOW_STEP,
                      -(-(c1 - c0) // WINDOW_STEP) * WINDOW_STEP)  # fmt: skip
            win = np.zeros((wh, ww), np.bool_)
            win[: r1 - r0, : c1 - c0] = cm.obstacles[r0:r1, c0:c1]
            hits = hits.copy()
            hits[:, r0:r1, c0:c1] += _hits(win, cm.resolution, padding)[:, : r1 - r0, : c1 - c0]
        clear = hits < 0.5
        self.free = clear[:K] & ~cm.lethal[None]
        sweep = clear[K:]
        step = 1.0 + cost_weight * cm.cost
        n = h * w
        res = cm.resolution
        weights = np.full((K, n, 3), np.inf)
        free = self.free.reshape(K, n)
        indices, indptr = _structure(h, w)
        dst = indices.reshape(K, n, 3)[:, :, 0] % n
        flat_step = step.ravel()
        for k, (dr, dc) in enumerate(MOVES):
            both = free[k] & free[k][dst[k]] & (dst[k] != np.arange(n))
            length = res * math.hypot(dr, dc)
            weights[k, :, 0] = np.where(
                both, length * 0.5 * (flat_step + flat_step[dst[k]]), np.inf
            )
            k1, k0 = (k + 1) % K, (k - 1) % K
            up = free[k] & free[k1] & sweep[k].ravel()
            down = free[k] & free[k0] & sweep[k0].ravel()
            weights[k, :, 1] = np.where(up, turn_cost, np.inf)
            weights[k, :, 2] = np.where(down, turn_cost, np.inf)
        self.graph = sparse.csr_matrix((weights.ravel(), indices, indptr), shape=(K * n, K * n))

    @staticmethod
    def heading_of(yaw: float) -> int:
        return round(yaw / (math.pi / 4)) % K

    def search(
        self,
        start: tuple[int, int, int],
        goal: tuple[int, int],
        limit: float = np.inf,
        heuristic: NDArray[np.float64] | None = None,
    ) -> list[tuple[int, int, int]] | None:
        """The cheapest node path (heading, row, col) from ``start`` to ``goal``'s cell
        at any heading, None when there is none costing less than ``limit``.

        ``heuristic`` (rows x cols, m; inf where the goal cannot be reached) is a
        consistent lower bound of each cell's cost to the goal: with it the search is
        A* (see the module), without it Dijkstra's over everything below ``limit``."""
        n = self.h * self.w
        s = start[0] * n + start[1] * self.w + start[2]
        g = goal[0] * self.w + goal[1]
        graph, bounds = self.graph, [limit]
        if heuristic is not None:
            hv = np.where(np.isfinite(heuristic), heuristic, UNREACHABLE).ravel()
            if hv[start[1] * self.w + start[2]] >= UNREACHABLE:
                return None
            node_h = np.tile(hv, K)
            data = self.graph.data + node_h[self.graph.indices] - node_h[_sources(self.h, self.w)]
            np.maximum(data, 0.0, out=data)  # rounding: the heuristic is consistent
            graph = sparse.csr_matrix((data, self.graph.indices, self.graph.indptr),
                                      shape=self.graph.shape)  # fmt: skip
            budget = limit - float(node_h[s])
            bounds = []
            b = FIRST_BOUND
            while b < budget:
                bounds.append(b)
                b *= BOUND_GROWTH
            bounds.append(budget)
        for bound in bounds:
            if bound < 0:
                return None
            dist, pred = dijkstra(
                graph, directed=True, indices=s, return_predecessors=True, limit=bound
            )
            ends = dist[g::n]
            best = int(np.argmin(ends))
            if np.isfinite(ends[best]):
                break
        else:
            return None
        node = best * n + g
        out = []
        while node != s and node >= 0:
            out.append(node)
            node = int(pred[node])
        out.append(s)
        out.reverse()
        return [(v // n, (v % n) // self.w, v % self.w) for v in out]
