"""The team's belief: dead-reckoned poses with covariances, updated from its own reports.

A belief is what the members think of themselves (paper DESIGN: "Belief of a member"):
open loop, each member believes it executed its command exactly; after a localization its
belief is the estimate. The covariance grows with every executed command through the
first-order motion-noise model, and is the prior the estimators weigh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tetherswarm.control.interfaces import HOME, Executed
from tetherswarm.models.motion import MotionModel

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Belief:
    """Believed poses ``X_GM (n, 3)`` and their covariances ``cov (n, 3, 3)``.

    ``moved (n,)`` is the odometer distance each member drove since the belief was last
    reset by a localization [mm] (the size of the "command" of Appendix B.A.1).
    """

    X_GM: FloatArray
    cov: FloatArray
    moved: FloatArray

    @staticmethod
    def exact(X_GM: ArrayLike) -> Belief:
        """Return a belief equal to known poses (t = 0: beliefs equal the truth)."""
        X = np.array(X_GM, dtype=float)
        n = len(X)
        return Belief(X, np.zeros((n, 3, 3)), np.zeros(n))

    @property
    def p_GM(self) -> FloatArray:
        """Believed positions ``(n, 2)``."""
        return self.X_GM[:, :2]

    def replace(
        self, members: ArrayLike, X_GM: ArrayLike, cov: ArrayLike | None = None
    ) -> Belief:
        """Return the belief with some members set to new poses (and covariances).

        Their odometers (:attr:`moved`) are reset to zero.
        """
        m = np.asarray(members, dtype=np.int64)
        X = self.X_GM.copy()
        P = self.cov.copy()
        moved = self.moved.copy()
        X[m] = np.asarray(X_GM, dtype=float)
        if cov is not None:
            P[m] = np.asarray(cov, dtype=float)
        moved[m] = 0.0
        return Belief(X, P, moved)


def propagate(belief: Belief, executed: Executed, motion: MotionModel) -> Belief:
    """Dead-reckon ``executed`` commands and grow the covariance to first order.

    ``X' = [x + d cos(theta + t), y + d sin(theta + t), theta + t]``; the covariance becomes
    ``F P F^T + R Q R^T`` with ``Q`` the command's noise in the along/cross/heading frame.
    Failed members did not move and keep their belief.
    """
    m = executed.members
    if len(m) == 0:
        return belief
    ok = ~executed.failed if len(executed.failed) else np.ones(len(m), dtype=bool)
    m = m[ok]
    turn = executed.turn[ok]
    dist = executed.distance[ok]
    if np.any(m == HOME):
        raise ValueError("propagate: the home base never moves")
    X0 = belief.X_GM[m]
    X1 = motion.nominal(X0, turn, dist)
    heading = X0[:, 2] + turn
    c, s = np.cos(heading), np.sin(heading)
    F = np.tile(np.eye(3), (len(m), 1, 1))
    F[:, 0, 2] = -dist * s
    F[:, 1, 2] = dist * c
    R = np.zeros((len(m), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    Q = motion.covariance(turn, dist)
    P1 = F @ belief.cov[m] @ F.transpose(0, 2, 1) + R @ Q @ R.transpose(0, 2, 1)
    X = belief.X_GM.copy()
    P = belief.cov.copy()
    moved = belief.moved.copy()
    X[m], P[m] = X1, P1
    moved[m] += dist
    return Belief(X, P, moved)
