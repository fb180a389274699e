"""Routed motion: every command goes along the shortest path through the known obstacles.

A member's command goes from its *believed* position to its goal. When the straight leg keeps
the member's clearance from the obstacles the team knows (the map's known obstacles and those
the robots revealed), the command is the straight turn-then-straight leg it always was. When
it does not, the member drives to the first waypoint of the shortest path to its goal on the
visibility graph of those obstacles inflated by its clearance
(:class:`~tetherswarm.geometry.shortest_path.VisibilityGraph`), and is routed again from its
belief there, leg after leg, until it reaches its goal or stops.

A member's clearance is its body radius plus :data:`UNCERTAINTY_SIGMAS` standard deviations
of its believed position (the largest eigenvalue of its position covariance), rounded up to
:data:`CLEARANCE_STEP` (one graph per rounded clearance) and capped at :data:`MAX_CLEARANCE`.
A leg owes the clearance, or what its end points have where they stand closer (a desired
position next to a wall). A member standing closer than its clearance to an obstacle (one
that stopped against it) whose leg would not take it away first backs off, straight away
from the nearest obstacle to the clearance, and is routed from there: it never drives the
same blocked leg again.

Nothing here reads the truth: positions and covariances are the team's belief.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import NDArray

from tetherswarm.geometry.regions import Region
from tetherswarm.geometry.shortest_path import VisibilityGraph
from tetherswarm.world import World

FloatArray = NDArray[np.float64]

#: Standard deviations of the believed position added to the body radius [-].
UNCERTAINTY_SIGMAS = 2.0
#: Clearances are rounded up to a multiple of this [mm] (one visibility graph per value).
CLEARANCE_STEP = 5.0
#: Largest clearance a route keeps [mm]: beyond it a dead-reckoned member would find no room.
MAX_CLEARANCE = 50.0
#: Legs of one routed move before the member is left where it is.
MAX_LEGS = 12
#: A waypoint this close to the member [mm] counts as reached.
WAYPOINT_REACHED = 1.0
#: A member backing off from an obstacle goes this far beyond its clearance [mm].
BACK_OFF_MARGIN = 1.0


@dataclass
class Router:
    """Shortest-path routing of members' moves through the obstacles a team knows.

    Parameters
    ----------
    body_radius : float
        Radius of a member's body [mm] (0: points, the default model).
    sigma_turn0, k_drift : float
        The motion noise the team knows (:class:`~tetherswarm.models.motion.MotionNoise`):
        the heading error of a (re-aim) turn [rad] and the heading drift per mm driven
        [rad/mm], whose lateral errors over a leg add to the clearance it keeps.
    """

    body_radius: float = 0.0
    sigma_turn0: float = 0.0
    k_drift: float = 0.0
    _graphs: dict[tuple[int, int, float], VisibilityGraph] = field(default_factory=dict)
    _regions: dict[tuple[int, int], Region] = field(default_factory=dict)

    def region(self, world: World | None, revealed: list[FloatArray]) -> Region:
        """Return the known obstacles of ``world`` and the ``revealed`` ones, as one region."""
        key = (id(world), len(revealed))
        if key not in self._regions:
            polys = [o.vertices for o in world.obstacles if o.known] if world is not None else []
            self._regions = {key: Region([*polys, *revealed])}
            self._graphs = {}
        return self._regions[key]

    def clearance(self, cov: FloatArray, distance: FloatArray | None = None) -> FloatArray:
        """Clearance of each member [mm] from its covariances ``(k, 3, 3)`` and leg lengths.

        ``body_radius + UNCERTAINTY_SIGMAS * sqrt(sigma_p^2 + sigma_lat^2)``: ``sigma_p`` the
        largest standard deviation of the believed position, ``sigma_lat`` the lateral error a
        straight leg of ``distance`` [mm] adds (heading uncertainty of the belief and of the
        re-aim turn times the distance, plus the drift's ``k_drift d^2 / sqrt(3)``).
        """
        c = np.asarray(cov, dtype=float)
        sigma2 = np.maximum(np.linalg.eigvalsh(c[:, :2, :2])[:, -1], 0.0)
        if distance is not None:
            d = np.asarray(distance, dtype=float)
            heading = np.sqrt(np.maximum(c[:, 2, 2], 0.0) + self.sigma_turn0**2)
            lateral = d * heading + self.k_drift * d**2 / np.sqrt(3.0)
            sigma2 = sigma2 + lateral**2
        raw = self.body_radius + UNCERTAINTY_SIGMAS * np.sqrt(sigma2)
        level = np.ceil(raw / CLEARANCE_STEP - 1e-9) * CLEARANCE_STEP
        return np.minimum(level, max(MAX_CLEARANCE, self.body_radius))

    def next_waypoints(
        self,
        world: World | None,
        revealed: list[FloatArray],
        p_start: FloatArray,
        p_goal: FloatArray,
        cov: FloatArray,
    ) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Where each member drives next, and whether that is a waypoint short of its goal.

        Parameters
        ----------
        world : World or None
            The team's map (its known obstacles and bounds).
        revealed : list of (m, 2) ndarray
            Obstacles the robots revealed.
        p_start, p_goal : (k, 2) ndarray
            Believed positions and goals [mm].
        cov : (k, 3, 3) ndarray
            Believed covariances.

        Returns
        -------
        p_next : (k, 2) ndarray
            The goal where the straight leg is clear (or no route exists), else the route's
            first waypoint.
        routed : (k,) bool ndarray
        """
        p_start = np.asarray(p_start, dtype=float).reshape(-1, 2)
        p_goal = np.asarray(p_goal, dtype=float).reshape(-1, 2)
        p_next = p_goal.copy()
        routed = np.zeros(len(p_goal), dtype=bool)
        region = self.region(world, revealed)
        if region.is_empty or len(p_goal) == 0:
            return p_next, routed
        clearance = self.clearance(cov, np.hypot(*(p_goal - p_start).T))
        geometry = region.geometry
        d_start = shapely.distance(geometry, shapely.points(p_start))
        d_goal = shapely.distance(geometry, shapely.points(p_goal))
        sight = region.line_of_sight(p_start, p_goal)
        segments = shapely.linestrings(np.stack([p_start, p_goal], axis=1))
        flat = np.all(p_start == p_goal, axis=1)
        if flat.any():
            segments[flat] = shapely.points(p_start[flat])
        d_leg = shapely.distance(geometry, segments)
        # A leg owes the clearance, or what its end points have if they stand closer: a
        # member against a wall may leave it, and reach a goal next to one.
        owed = np.minimum(clearance, np.minimum(d_start, d_goal))
        clear = sight & (d_leg >= owed - 1e-9 * clearance - 1e-7)
        for j in np.flatnonzero(~clear):
            c = float(clearance[j])
            if d_start[j] < c - 1e-7:
                # Back off first, straight away from the nearest obstacle, to the clearance
                # (out of it, if the member believes itself inside).
                inside = bool(region.contains_interior(p_start[j : j + 1])[0])
                edge = geometry.boundary if inside else geometry
                b = np.asarray(
                    shapely.get_coordinates(
                        shapely.shortest_line(edge, shapely.Point(p_start[j]))
                    )[0]
                )
                away = (b - p_start[j]) if inside else (p_start[j] - b)
                n = float(np.hypot(*away))
                if n > 0.0:
                    p_next[j] = b + (c + BACK_OFF_MARGIN) * away / n
                    routed[j] = True
                    continue
            graph = self._graph(world, revealed, region, c)
            path, length = graph.path(p_start[j], p_goal[j])
            if not np.isfinite(length) or len(path) <= 2:
                continue
            # The first waypoint not under the member (it may stand on a corner).
            ahead = np.hypot(*(path[1:-1] - p_start[j]).T) > WAYPOINT_REACHED
            if ahead.any():
                p_next[j] = path[1 + int(np.argmax(ahead))]
                routed[j] = True
        return p_next, routed

    def _graph(
        self, world: World | None, revealed: list[FloatArray], region: Region, clearance: float
    ) -> VisibilityGraph:
        key = (id(world), len(revealed), clearance)
        if key not in self._graphs:
            bounds = world.bounds if world is not None else None
            self._graphs[key] = VisibilityGraph(region, clearance=clearance, bounds=bounds)
        return self._graphs[key]
