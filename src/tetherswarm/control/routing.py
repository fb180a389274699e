"""Routed motion: every command goes along the shortest path through the known obstacles.

A member's command goes from its *believed* position to its goal. When the straight leg keeps
the member's clearance from the obstacles the team knows (the map's known obstacles and those
the robots revealed), the command is the straight turn-then-straight leg it always was. When
it does not, the member drives to the first waypoint of the shortest path to its goal on the
visibility graph of those obstacles inflated by its clearance
(:class:`~tetherswarm.geometry.shortest_path.VisibilityGraph`), and is routed again from its
belief there, leg after leg, until it reaches its goal or stops.

A member's clearance is its body radius plus :data:`UNCERTAINTY_SIGMAS` standard deviations
of where it will be along the leg: its believed position (the largest eigenvalue of its
position covariance) and the lateral error of the leg (its heading uncertainty, the error of
the turn toward the leg, the drift), rounded up to :data:`CLEARANCE_STEP` (one graph per
rounded clearance) and capped at :data:`MAX_CLEARANCE`. A leg that would need more than the
cap and passes closer than it needs is cut to the longest piece that fits; the member is
re-localized at its end (a waypoint) and goes on from there.
A leg owes the clearance everywhere but near an end point that stands closer (a desired
position next to a wall, a member against one): there it owes the end point's distance plus
:data:`APPROACH_SLOPE` times the distance along the leg from it, so it leaves or approaches
such a point roughly head-on, never along the wall. A member standing closer than its
clearance to an obstacle (one that stopped against it) whose leg would not take it away first
backs off, straight out of the inflated obstacles, and is routed from there: it never drives
the same blocked leg again. A goal closer than the clearance is approached the same way: the
route goes to the point straight out from it, out of the inflation, and the last leg from
there to the goal is short and head-on. A member keeps the side of an obstacle it chose while
that route stays nearly as short (:data:`SWITCH_MARGIN`), and waypoints within :data:`NEAR`
count as reached.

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

#: Standard deviations of the position along a leg added to the body radius [-] (3: a leg
#: at exactly its clearance meets the obstacle about once in 700 tries).
UNCERTAINTY_SIGMAS = 3.0
#: Clearances are rounded up to a multiple of this [mm] (one visibility graph per value).
CLEARANCE_STEP = 5.0
#: Largest clearance a route keeps [mm]: beyond it a dead-reckoned member would find no room.
MAX_CLEARANCE = 50.0
#: Legs of one routed move before the member is left where it is.
MAX_LEGS = 20
#: Shortest piece a leg is cut to when its clearance would exceed the cap [mm].
MIN_CUT_LEG = 20.0
#: A waypoint or back-off this close to the member [mm] counts as reached: the member goes on
#: from where it stands (its next leg may lose this much of the clearance), instead of
#: turning round for a step of a millimetre or two after each re-localization.
NEAR = 5.0
#: A member backing off from an obstacle goes this far beyond its clearance [mm].
BACK_OFF_MARGIN = 1.0
#: Near an end point closer than the clearance, the distance a leg owes grows by this much per
#: mm along the leg (cos 45 deg: the leg meets the end point within 45 deg of head-on) [-].
APPROACH_SLOPE = float(np.cos(np.pi / 4))
#: A member keeps its waypoint while its route through it is at most this fraction longer
#: than the shortest route [-].
SWITCH_MARGIN = 0.1
#: Spacing of the points at which a leg near a close end point is checked [mm].
LEG_SAMPLE = 1.0


@dataclass
class Router:
    """Shortest-path routing of members' moves through the obstacles a team knows.

    Parameters
    ----------
    body_radius : float
        Radius of a member's body [mm] (0: points, the default model).
    sigma_turn0, k_drift, k_turn : float
        The motion noise the team knows (:class:`~tetherswarm.models.motion.MotionNoise`):
        the heading error of a (re-aim) turn [rad], the heading drift per mm driven
        [rad/mm] and the turn error per radian turned [-], whose lateral errors over a leg
        add to the clearance it keeps.
    """

    body_radius: float = 0.0
    sigma_turn0: float = 0.0
    k_drift: float = 0.0
    k_turn: float = 0.0
    _graphs: dict[tuple[int, int, float], VisibilityGraph] = field(default_factory=dict)
    _regions: dict[tuple[int, int], Region] = field(default_factory=dict)
    #: Per member: the goal and the waypoint it was last sent toward (route hysteresis).
    _heading_for: dict[int, tuple[FloatArray, FloatArray]] = field(default_factory=dict)

    def region(self, world: World | None, revealed: list[FloatArray]) -> Region:
        """Return the known obstacles of ``world`` and the ``revealed`` ones, as one region."""
        key = (id(world), len(revealed))
        if key not in self._regions:
            polys = [o.vertices for o in world.obstacles if o.known] if world is not None else []
            self._regions = {key: Region([*polys, *revealed])}
            self._graphs = {}
            self._heading_for = {}
        return self._regions[key]

    def clearance(
        self, cov: FloatArray, distance: FloatArray | None = None, turn: FloatArray | None = None
    ) -> FloatArray:
        """Clearance of each member [mm] from its covariances ``(k, 3, 3)`` and leg lengths.

        ``body_radius + UNCERTAINTY_SIGMAS * sqrt(sigma_p^2 + sigma_lat^2)``: ``sigma_p`` the
        largest standard deviation of the believed position, ``sigma_lat`` the lateral error a
        straight leg of ``distance`` [mm] adds (heading uncertainty of the belief and of the
        re-aim turn times the distance, plus the drift's ``k_drift d^2 / sqrt(3)``).
        """
        raw = self.needed(cov, distance, turn)
        level = np.ceil(raw / CLEARANCE_STEP - 1e-9) * CLEARANCE_STEP
        return np.minimum(level, self.cap)

    @property
    def cap(self) -> float:
        """The largest clearance a route keeps [mm] (:data:`MAX_CLEARANCE`, or the body)."""
        return max(MAX_CLEARANCE, self.body_radius)

    def needed(
        self, cov: FloatArray, distance: FloatArray | None = None, turn: FloatArray | None = None
    ) -> FloatArray:
        """The clearance each leg needs [mm], neither rounded nor capped (see :meth:`clearance`).

        ``turn`` [rad]: the turn the command makes before the leg; its error
        ``k_turn |turn|`` adds to the re-aim turn's ``sigma_turn0``.
        """
        c = np.asarray(cov, dtype=float)
        sigma2 = np.maximum(np.linalg.eigvalsh(c[:, :2, :2])[:, -1], 0.0)
        if distance is not None:
            d = np.asarray(distance, dtype=float)
            turn_sigma = self.sigma_turn0 + (
                self.k_turn * np.abs(np.asarray(turn, dtype=float)) if turn is not None else 0.0
            )
            heading = np.sqrt(np.maximum(c[:, 2, 2], 0.0) + turn_sigma**2)
            lateral = d * heading + self.k_drift * d**2 / np.sqrt(3.0)
            sigma2 = sigma2 + lateral**2
        return self.body_radius + UNCERTAINTY_SIGMAS * np.sqrt(sigma2)

    def longest_leg(self, cov: FloatArray, turn: float) -> float:
        """Longest leg [mm] whose :meth:`needed` clearance stays within :attr:`cap`.

        At least :data:`MIN_CUT_LEG`: a member that cannot move safely by its belief still
        moves a little, and is re-localized after it.
        """
        c = np.asarray(cov, dtype=float).reshape(3, 3)
        allowed = ((self.cap - self.body_radius) / UNCERTAINTY_SIGMAS) ** 2 - max(
            float(np.linalg.eigvalsh(c[:2, :2])[-1]), 0.0
        )
        if allowed <= 0.0:
            return MIN_CUT_LEG
        a = np.sqrt(allowed)  # the lateral error allowed [mm]
        h = float(np.sqrt(max(c[2, 2], 0.0) + (self.sigma_turn0 + self.k_turn * abs(turn)) ** 2))
        q = self.k_drift / np.sqrt(3.0)
        if q > 0.0:
            length = (-h + np.sqrt(h * h + 4.0 * q * a)) / (2.0 * q)
        else:
            length = a / h if h > 0.0 else np.inf
        return max(float(length), MIN_CUT_LEG)

    def next_waypoints(
        self,
        world: World | None,
        revealed: list[FloatArray],
        p_start: FloatArray,
        p_goal: FloatArray,
        cov: FloatArray,
        members: NDArray[np.int64] | None = None,
        heading: FloatArray | None = None,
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
        members : (k,) int ndarray, optional
            Who they are. With it a member keeps the waypoint it was last sent toward (for
            the same goal) while that is still clear and its route through it at most
            :data:`SWITCH_MARGIN` longer than the shortest: a member between two routes
            of nearly equal length (around either side of a box) does not swap sides when
            a re-localization moves its belief by a few millimetres.
        heading : (k,) ndarray, optional
            Believed headings [rad]. With them a leg whose clearance, counting the error of
            the turn toward it, would exceed :attr:`cap` and that passes closer than it needs
            is cut to :meth:`longest_leg` (a waypoint: the member is re-localized there).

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
        delta = p_goal - p_start
        turn = None
        if heading is not None:
            turn = np.angle(np.exp(1j * (np.arctan2(delta[:, 1], delta[:, 0]) - heading)))
        clearance = self.clearance(cov, np.hypot(delta[:, 0], delta[:, 1]), turn)
        geometry = region.geometry
        d_start = shapely.distance(geometry, shapely.points(p_start))
        d_goal = shapely.distance(geometry, shapely.points(p_goal))
        clear = self._clear(region, p_start, p_goal, clearance, d_start, d_goal)
        for j in np.flatnonzero(~clear):
            c = float(clearance[j])
            graph = self._graph(world, revealed, region, c)
            origin = p_start[j]
            if d_start[j] < c - 1e-7 or graph.inflated.contains_interior(p_start[j : j + 1])[0]:
                # Back off first, out of the inflated obstacles (the graph's mitred corners
                # reach beyond the clearance), straight away from the nearest one; a back-off
                # shorter than NEAR is not driven: the route starts where it would end.
                out = _out_of(region, graph.inflated, p_start[j], c)
                if out is not None:
                    if float(np.hypot(*(out - p_start[j]))) > NEAR:
                        p_next[j] = out
                        routed[j] = True
                        continue
                    origin = out
            target, via_proxy = p_goal[j], False
            if d_goal[j] < c - 1e-7 or graph.inflated.contains_interior(p_goal[j : j + 1])[0]:
                # A goal next to an obstacle: route to the point straight out from it, out of
                # the inflated obstacles, whence the last leg is short and head-on.
                proxy = _out_of(region, graph.inflated, p_goal[j], c)
                if proxy is not None and not bool(region.contains_interior(p_goal[j : j + 1])[0]):
                    d_proxy = float(shapely.distance(geometry, shapely.Point(proxy)))
                    last = self._clear(region, proxy[None], p_goal[j : j + 1], clearance[j : j + 1],
                                       np.array([d_proxy]), d_goal[j : j + 1])  # fmt: skip
                    if d_proxy >= c - 1e-7 and last[0]:
                        target, via_proxy = proxy, True
            path, length = graph.path(origin, target)
            if not np.isfinite(length):
                continue
            if len(path) <= 2:
                if via_proxy:
                    p_next[j] = target
                    routed[j] = True
                continue
            # The first waypoint farther than NEAR (the member may stand on a corner).
            ahead = np.hypot(*(path[1:] - p_start[j]).T) > NEAR
            if ahead.any():
                k = 1 + int(np.argmax(ahead))
                if k < len(path) - 1 or via_proxy:
                    p_next[j] = path[k]
                    routed[j] = True
            if routed[j] and members is not None:
                m = int(members[j])
                p_next[j] = self._keep(m, graph, region, p_start[j], p_goal[j], target,
                                       p_next[j], length, clearance[j])  # fmt: skip
                self._heading_for[m] = (p_goal[j].copy(), p_next[j].copy())
        if heading is not None:
            self._cut(region, p_start, p_next, routed, cov, np.asarray(heading, dtype=float))
        return p_next, routed

    def _cut(
        self,
        region: Region,
        p_start: FloatArray,
        p_next: FloatArray,
        routed: NDArray[np.bool_],
        cov: FloatArray,
        heading: FloatArray,
    ) -> None:
        """Cut, in place, legs that need more clearance than the cap and do not have it."""
        delta = p_next - p_start
        d = np.hypot(delta[:, 0], delta[:, 1])
        turn = np.angle(np.exp(1j * (np.arctan2(delta[:, 1], delta[:, 0]) - heading)))
        need = self.needed(cov, d, turn)
        for j in np.flatnonzero((need > self.cap) & (d > MIN_CUT_LEG)):
            segment = shapely.LineString([p_start[j], p_next[j]])
            if float(shapely.distance(region.geometry, segment)) >= need[j]:
                continue  # far enough from everything all the same
            length = self.longest_leg(cov[j], float(turn[j]))
            if length < d[j]:
                p_next[j] = p_start[j] + (length / d[j]) * delta[j]
                routed[j] = True

    def _keep(
        self,
        member: int,
        graph: VisibilityGraph,
        region: Region,
        p: FloatArray,
        p_goal: FloatArray,
        target: FloatArray,
        w_new: FloatArray,
        length: float,
        clearance: float,
    ) -> FloatArray:
        """The waypoint the member was last sent toward, if it still does; else ``w_new``."""
        last = self._heading_for.get(member)
        if last is None or not np.allclose(last[0], p_goal) or np.allclose(last[1], w_new):
            return w_new
        w = last[1]
        leg = float(np.hypot(*(w - p)))
        if leg <= NEAR:
            return w_new
        rest = float(graph.distances(w[None], target[None])[0, 0])
        if not leg + rest <= (1.0 + SWITCH_MARGIN) * length:
            return w_new
        geometry = region.geometry
        d = shapely.distance(geometry, shapely.points(np.array([p, w])))
        ok = self._clear(region, p[None], w[None], np.array([clearance]), d[:1], d[1:])
        return w if ok[0] else w_new

    @staticmethod
    def _clear(
        region: Region,
        p_start: FloatArray,
        p_goal: FloatArray,
        clearance: FloatArray,
        d_start: FloatArray,
        d_goal: FloatArray,
    ) -> NDArray[np.bool_]:
        """Whether each straight leg keeps the distance it owes (see the module notes)."""
        geometry = region.geometry
        sight = region.line_of_sight(p_start, p_goal)
        segments = shapely.linestrings(np.stack([p_start, p_goal], axis=1))
        flat = np.all(p_start == p_goal, axis=1)
        if flat.any():
            segments[flat] = shapely.points(p_start[flat])
        d_leg = shapely.distance(geometry, segments)
        tol = 1e-9 * clearance + 1e-7
        clear = sight & (d_leg >= clearance - tol)
        # Legs with an end point closer than the clearance: the owed distance, point by point.
        for j in np.flatnonzero(sight & ~clear & (np.minimum(d_start, d_goal) < clearance)):
            length = float(np.hypot(*(p_goal[j] - p_start[j])))
            s = np.linspace(0.0, length, max(2, int(np.ceil(length / LEG_SAMPLE)) + 1))
            f = s / length if length > 0.0 else np.zeros_like(s)
            p = p_start[j] + f[:, None] * (p_goal[j] - p_start[j])
            owed = np.minimum.reduce([
                np.full_like(s, clearance[j]),
                d_start[j] + APPROACH_SLOPE * s,
                d_goal[j] + APPROACH_SLOPE * (length - s),
            ])  # fmt: skip
            clear[j] = bool(np.all(shapely.distance(geometry, shapely.points(p)) >= owed - tol[j]))
        return clear

    def _graph(
        self, world: World | None, revealed: list[FloatArray], region: Region, clearance: float
    ) -> VisibilityGraph:
        key = (id(world), len(revealed), clearance)
        if key not in self._graphs:
            bounds = world.bounds if world is not None else None
            self._graphs[key] = VisibilityGraph(region, clearance=clearance, bounds=bounds)
        return self._graphs[key]


def _away(region: Region, p: FloatArray) -> tuple[FloatArray | None, FloatArray]:
    """Nearest boundary point of ``region`` to ``p (2,)`` and the unit direction away from it.

    Inside an obstacle the direction points out of it. ``(None, ...)`` when ``p`` is on the
    boundary itself (no direction).
    """
    geometry = region.geometry
    inside = bool(region.contains_interior(p[None])[0])
    edge = geometry.boundary if inside else geometry
    b = np.asarray(shapely.get_coordinates(shapely.shortest_line(edge, shapely.Point(p)))[0])
    away = (b - p) if inside else (p - b)
    n = float(np.hypot(*away))
    if n == 0.0:
        return None, away
    return b, away / n


def _out_of(region: Region, inflated: Region, p: FloatArray, clearance: float) -> FloatArray | None:
    """Nearest point out of the ``inflated`` obstacles from ``p (2,)``, a margin beyond.

    From inside a real obstacle (a belief that drifted into it): straight out of it through
    its nearest boundary, then the clearance beyond. None when no direction exists or the
    point found is still in the inflation (crowded obstacles).
    """
    if bool(region.contains_interior(p[None])[0]):
        b, away = _away(region, p)
        return None if b is None else b + (clearance + BACK_OFF_MARGIN) * away
    if not bool(inflated.contains_interior(p[None])[0]):
        b, away = _away(region, p)
        return None if b is None else b + (clearance + BACK_OFF_MARGIN) * away
    edge = inflated.geometry.boundary
    q = np.asarray(shapely.get_coordinates(shapely.shortest_line(edge, shapely.Point(p)))[0])
    away = q - p
    n = float(np.hypot(*away))
    if n == 0.0:
        return None
    out = q + BACK_OFF_MARGIN * away / n
    return None if bool(inflated.contains_interior(out[None])[0]) else out
