"""Shortest tether paths by RRT* (the paper's inner-loop planner, [83]) through OMPL.

Optional: needs the ``ompl`` extra, imported lazily here only. OMPL's default motion check
samples a segment at a resolution and can cut obstacle corners; this planner installs an
exact validator instead: a motion is valid iff the whole segment avoids the interior of the
clearance-inflated obstacles (shapely), with the same endpoint rule as the visibility graph
(a start or goal inside the inflation but outside the real obstacles is joined by segments
checked against the real obstacles). A state is valid iff it lies outside the inflation (or is
the start or goal).

Runs are reproducible: planning stops after a fixed number of iterations (not a time limit)
and OMPL's generator is seeded from ``seed`` and the query count. OMPL's log output is
silenced during a query and its level restored afterwards.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tetherswarm.geometry.regions import Region
from tetherswarm.geometry.shortest_path import inflate
from tetherswarm.world import World

FloatArray = NDArray[np.float64]


class RRTStarPlanner:
    """RRT* shortest paths on the clearance-inflated known map.

    Parameters
    ----------
    region_or_world : Region or World
        Obstacles (a World contributes its known obstacles and its bounds).
    clearance : float
        Inflation [mm].
    seed : int
        Seed of OMPL's sampler; query ``q`` uses ``seed + q``.
    iterations : int
        RRT* iterations per query.
    bounds : tuple, optional
        Sampling box ``(xmin, ymin, xmax, ymax)`` for a Region (a World uses its bounds;
        default for a Region: the obstacles' box grown by 50 % and enclosing the endpoints).
    """

    def __init__(
        self,
        region_or_world: Region | World,
        *,
        clearance: float,
        seed: int = 0,
        iterations: int = 4000,
        bounds: tuple[float, float, float, float] | None = None,
    ) -> None:
        if isinstance(region_or_world, World):
            obstacles = region_or_world.region(known_only=True)
            world_bounds: tuple[float, float, float, float] | None = region_or_world.bounds
        else:
            obstacles, world_bounds = region_or_world, None
        self.real, self.inflated, world_bounds = inflate(obstacles, clearance, world_bounds)
        self.bounds = bounds or world_bounds
        self.seed = int(seed)
        self.iterations = int(iterations)
        self._queries = 0

    def _box(self, a: FloatArray, b: FloatArray) -> tuple[float, float, float, float]:
        if self.bounds is not None:
            return self.bounds
        pts = np.vstack([a, b])
        if not self.real.is_empty:
            x0, y0, x1, y1 = self.real.geometry.bounds
            pts = np.vstack([pts, [[x0, y0], [x1, y1]]])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        pad = 0.5 * (hi - lo) + 1.0
        return (lo[0] - pad[0], lo[1] - pad[1], hi[0] + pad[0], hi[1] + pad[1])

    def path(self, p_start: ArrayLike, p_goal: ArrayLike) -> tuple[FloatArray, float]:
        """RRT* path from ``p_start`` to ``p_goal``; ``((0, 2), inf)`` if none was found."""
        from ompl import base as ob  # lazy: the ``ompl`` extra
        from ompl import geometric as og
        from ompl import util as ou

        a = np.asarray(p_start, dtype=float).reshape(2)
        b = np.asarray(p_goal, dtype=float).reshape(2)
        if self.real.contains_interior(np.vstack([a, b])).any():
            return np.zeros((0, 2)), float("inf")
        ends = np.vstack([a, b])
        relaxed = self.inflated.contains_interior(ends)
        if self.real.line_of_sight(a[None], b[None])[0] and (
            relaxed.any() or self.inflated.line_of_sight(a[None], b[None])[0]
        ):
            return ends, float(np.hypot(*(b - a)))

        inflated, real = self.inflated, self.real

        def is_end(p: FloatArray) -> bool:
            return bool(
                (relaxed[0] and np.array_equal(p, a)) or (relaxed[1] and np.array_equal(p, b))
            )

        def state_valid(s: Any) -> bool:
            p = np.array([s[0], s[1]])
            return is_end(p) or not bool(inflated.contains_interior(p[None])[0])

        class ExactMotionValidator(ob.MotionValidator):
            def checkMotion(self, s1: Any, s2: Any, *args: Any) -> bool:
                p1 = np.array([[s1[0], s1[1]]])
                p2 = np.array([[s2[0], s2[1]]])
                if not state_valid(s2):
                    return False
                region = real if (is_end(p1[0]) or is_end(p2[0])) else inflated
                return bool(region.line_of_sight(p1, p2)[0])

        level = ou.getLogLevel()
        ou.setLogLevel(ou.LOG_NONE)
        try:
            ou.RNG.setSeed(self.seed + self._queries)
            self._queries += 1
            space = ob.RealVectorStateSpace(2)
            xmin, ymin, xmax, ymax = self._box(a, b)
            box = ob.RealVectorBounds(2)
            box.setLow(0, xmin)
            box.setLow(1, ymin)
            box.setHigh(0, xmax)
            box.setHigh(1, ymax)
            space.setBounds(box)
            si = ob.SpaceInformation(space)
            si.setStateValidityChecker(state_valid)
            validator = ExactMotionValidator(si)
            si.setMotionValidator(validator)
            si.setup()
            start = space.allocState()
            goal = space.allocState()
            start[0], start[1] = float(a[0]), float(a[1])
            goal[0], goal[1] = float(b[0]), float(b[1])
            pdef = ob.ProblemDefinition(si)
            pdef.setStartAndGoalStates(start, goal)
            pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
            planner = og.RRTstar(si)
            planner.setProblemDefinition(pdef)
            planner.setup()
            count = [0]

            def stop() -> bool:
                count[0] += 1
                return count[0] > self.iterations

            planner.solve(ob.PlannerTerminationCondition(stop))
            if not pdef.hasExactSolution():
                return np.zeros((0, 2)), float("inf")
            sol = pdef.getSolutionPath()
            pts = np.array(
                [[sol.getState(k)[0], sol.getState(k)[1]] for k in range(sol.getStateCount())]
            )
        finally:
            ou.setLogLevel(level)
        pts[0], pts[-1] = a, b
        return pts, float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
