"""The pose graph of mapping: keyframe poses, odometry and loop-closure constraints.

Nodes are the keyframes' poses ``x_i`` in ``map``; each constraint is a measured relative
pose ``z_ij = x_i^-1 x_j`` with an information matrix. gtsam (Georgia Tech Smoothing and
Mapping) solves ``argmin_x sum_ij |log(z_ij^-1 x_i^-1 x_j)|^2_Sigma_ij`` with
Levenberg-Marquardt on ``Pose2`` factors; loop closures get a Cauchy robust kernel, so a
wrong closure is down-weighted instead of bending the whole map. The first node is
fixed by a tight prior (the map frame is where mapping started).
"""

from __future__ import annotations

import gtsam
import numpy as np

from .se2 import Pose2


def _pose(p: Pose2) -> gtsam.Pose2:
    return gtsam.Pose2(p[0], p[1], p[2])


class PoseGraph:
    def __init__(self) -> None:
        self.graph = gtsam.NonlinearFactorGraph()
        self.values = gtsam.Values()
        self.size = 0
        self.loops = 0

    def add_node(
        self,
        pose: Pose2,
        odometry: Pose2 | None = None,
        sigmas: tuple[float, float, float] = (0.02, 0.02, 0.01),
    ) -> int:
        """Add a keyframe at ``pose`` (the current estimate) and, after the first, the
        measured motion ``odometry`` from the previous keyframe; returns its index."""
        i = self.size
        self.values.insert(i, _pose(pose))
        if i == 0:
            noise = gtsam.noiseModel.Diagonal.Sigmas(np.array([1e-4, 1e-4, 1e-5]))
            self.graph.add(gtsam.PriorFactorPose2(0, _pose(pose), noise))
        else:
            if odometry is None:
                raise ValueError("every node after the first needs its odometry")
            noise = gtsam.noiseModel.Diagonal.Sigmas(np.array(sigmas))
            self.graph.add(gtsam.BetweenFactorPose2(i - 1, i, _pose(odometry), noise))
        self.size += 1
        return i

    def add_loop(
        self,
        i: int,
        j: int,
        relative: Pose2,
        sigmas: tuple[float, float, float] = (0.03, 0.03, 0.015),
    ) -> None:
        """A loop closure: node ``j`` seen from node ``i`` is ``relative``."""
        if not (0 <= i < self.size and 0 <= j < self.size and i != j):
            raise ValueError(f"loop between {i} and {j}: nodes must exist and differ")
        base = gtsam.noiseModel.Diagonal.Sigmas(np.array(sigmas))
        robust = gtsam.noiseModel.Robust.Create(
            gtsam.noiseModel.mEstimator.Cauchy.Create(1.0), base
        )
        self.graph.add(gtsam.BetweenFactorPose2(i, j, _pose(relative), robust))
        self.loops += 1

    def optimize(self) -> list[Pose2]:
        """Levenberg-Marquardt; the estimates become the new initial values."""
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(50)
        result = gtsam.LevenbergMarquardtOptimizer(self.graph, self.values, params).optimize()
        self.values = result
        return self.poses()

    def poses(self) -> list[Pose2]:
        out = []
        for i in range(self.size):
            p = self.values.atPose2(i)
            out.append((float(p.x()), float(p.y()), float(p.theta())))
        return out
