"""Exact shortest obstacle-free paths on a visibility graph (shapely + scipy csgraph).

Obstacles are inflated by a clearance (shapely ``buffer`` with mitred joins, so a convex
polygon keeps its vertex count); the shortest path between two points avoiding the interior
of the inflated region is a polyline through inflated vertices, found exactly by Dijkstra on
the visibility graph (nodes: start, goal and the inflated vertices; an edge wherever the
straight segment avoids the inflated interior).

Two rules make the graph usable near obstacles:

- **Endpoints inside the inflation.** A start or goal that lies inside the inflated region
  but outside the real obstacles (a landmark next to a wall, a node placed on an inflated
  corner's chord) still has a path: the edges *incident to that endpoint* are checked against
  the real, uninflated obstacles instead of the inflated ones. Every other edge keeps the full
  clearance. An endpoint strictly inside a real obstacle has no path (length ``inf``).
- **Bounds.** When ``bounds`` ``(xmin, ymin, xmax, ymax)`` are given, the outside of that box
  is an obstacle too (inflated inwards by the clearance), so paths stay inside it.

The obstacles are a :class:`~tetherswarm.geometry.regions.Region`; a planner passes a world's
*known* obstacles and its bounds (``world.region(known_only=True)``, ``world.bounds``), so it
never sees the unknown ones.
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry.base import BaseGeometry

from tetherswarm.geometry.regions import Region

FloatArray = NDArray[np.float64]
Bounds = tuple[float, float, float, float]

#: Mitre limit of the inflation: joins sharper than this are bevelled (two vertices).
_MITRE_LIMIT = 2.0


def _region_of(geometry: BaseGeometry) -> Region:
    """Wrap an arbitrary (possibly holed) geometry in a :class:`Region`."""
    region = Region([])
    region.geometry = geometry
    region.is_empty = bool(geometry.is_empty)
    if not region.is_empty:
        shapely.prepare(geometry)
    return region


def _ring_vertices(geometry: BaseGeometry) -> FloatArray:
    """All ring vertices (exteriors and holes) of a polygonal geometry, without closures."""
    if geometry.is_empty:
        return np.zeros((0, 2))
    parts = shapely.get_parts(geometry)
    out: list[FloatArray] = []
    for poly in parts:
        rings = [poly.exterior, *poly.interiors]
        for ring in rings:
            xy = np.asarray(ring.coords, dtype=float)[:-1]
            out.append(xy)
    return np.vstack(out) if out else np.zeros((0, 2))


def _check_region(obstacles: object, where: str) -> Region:
    if not isinstance(obstacles, Region):
        raise TypeError(
            f"{where}: obstacles must be a Region, got {type(obstacles).__name__} (for a World "
            "pass world.region(known_only=True) and bounds=world.bounds)"
        )
    return obstacles


def inflate(
    obstacles: Region, clearance: float, bounds: Bounds | None = None
) -> tuple[Region, Region, Bounds | None]:
    """Real and clearance-inflated obstacle regions (see the module notes).

    Parameters
    ----------
    obstacles : Region
        The obstacles.
    clearance : float
        Inflation distance [mm], ``>= 0``.
    bounds : tuple, optional
        ``(xmin, ymin, xmax, ymax)`` [mm]: the outside of this box is an obstacle too.

    Returns
    -------
    real : Region
        The obstacles, plus the outside of the bounds.
    inflated : Region
        The same inflated by ``clearance`` (mitred joins); the bounds shrink by it.
    bounds : tuple or None
        The bounds, as floats.
    """
    obstacles_geometry = _check_region(obstacles, "inflate").geometry
    if bounds is not None:
        xmin, ymin, xmax, ymax = (float(b) for b in bounds)
        bounds = (xmin, ymin, xmax, ymax)
        margin = max(xmax - xmin, ymax - ymin) + 10.0 * (clearance + 1.0)
        outer = shapely.box(xmin - margin, ymin - margin, xmax + margin, ymax + margin)
        inner = shapely.box(xmin, ymin, xmax, ymax)
        frame = shapely.difference(outer, inner)
        inner_shrunk = inner.buffer(-clearance, join_style="mitre") if clearance else inner
        frame_inflated = shapely.difference(outer, inner_shrunk)
    else:
        frame = frame_inflated = None
    if obstacles_geometry.is_empty or clearance == 0.0:
        inflated_obstacles = obstacles_geometry
    else:
        inflated_obstacles = obstacles_geometry.buffer(
            clearance, join_style="mitre", mitre_limit=_MITRE_LIMIT
        )
    real = obstacles_geometry if frame is None else shapely.union(obstacles_geometry, frame)
    inflated = (
        inflated_obstacles
        if frame_inflated is None
        else shapely.union(inflated_obstacles, frame_inflated)
    )
    return _region_of(real), _region_of(inflated), bounds


class VisibilityGraph:
    """Visibility graph over clearance-inflated obstacles, built once, queried many times.

    Parameters
    ----------
    obstacles : Region
        The obstacles.
    clearance : float
        Inflation distance [mm], ``>= 0``.
    bounds : tuple, optional
        ``(xmin, ymin, xmax, ymax)`` [mm]: paths stay inside this box.

    Attributes
    ----------
    real : Region
        The real obstacles (plus the outside of the bounds).
    inflated : Region
        The inflated obstacles (the bounds shrunk by the clearance).
    p_V : (V, 2) ndarray
        Graph vertices: the inflated obstacles' vertices inside the bounds [mm].
    D : (V, V) ndarray
        All-pairs shortest distances between the vertices [mm].

    Notes
    -----
    Construction computes all-pairs shortest distances between the inflated vertices
    (``O(V^2)`` line-of-sight tests, one vectorised call, then Dijkstra); a query from ``a``
    to ``b`` then costs ``O(V)`` sight tests per endpoint and an ``O(V^2)`` minimum.

    >>> from tetherswarm.geometry.regions import Region
    >>> g = VisibilityGraph(Region([[(-1, -1), (1, -1), (1, 1), (-1, 1)]]), clearance=0.0)
    >>> path, length = g.path([-2, 0], [2, 0])
    >>> round(length, 6), path.tolist()
    (4.828427, [[-2.0, 0.0], [-1.0, -1.0], [1.0, -1.0], [2.0, 0.0]])
    """

    def __init__(
        self, obstacles: Region, *, clearance: float, bounds: Bounds | None = None
    ) -> None:
        if not clearance >= 0.0:
            raise ValueError(f"clearance: must be >= 0, got {clearance}")
        self.clearance = float(clearance)
        self.real, self.inflated, self.bounds = inflate(
            _check_region(obstacles, "VisibilityGraph"), clearance, bounds
        )
        inflated = self.inflated.geometry

        p_V = _ring_vertices(inflated)
        if self.bounds is not None and len(p_V):
            xmin, ymin, xmax, ymax = self.bounds
            tol = 1e-9 * max(1.0, xmax - xmin, ymax - ymin)
            inside = (
                (p_V[:, 0] >= xmin - tol)
                & (p_V[:, 0] <= xmax + tol)
                & (p_V[:, 1] >= ymin - tol)
                & (p_V[:, 1] <= ymax + tol)
            )
            p_V = p_V[inside]
        if len(p_V):
            p_V = np.unique(p_V, axis=0)
        #: Graph vertices ``(V, 2)`` [mm].
        self.p_V: FloatArray = p_V
        n = len(p_V)
        if n:
            i, j = np.triu_indices(n, k=1)
            vis = self.inflated.line_of_sight(p_V[i], p_V[j])
            i, j = i[vis], j[vis]
            w = np.hypot(*(p_V[j] - p_V[i]).T)
            graph = coo_matrix((w, (i, j)), shape=(n, n)).tocsr()
            dist, pred = dijkstra(graph, directed=False, return_predecessors=True)
        else:
            dist = np.zeros((0, 0))
            pred = np.zeros((0, 0), dtype=np.int32)
        #: All-pairs shortest distances between graph vertices ``(V, V)`` [mm].
        self.D: FloatArray = dist
        self._pred = pred

    # --- queries ---------------------------------------------------------------------------
    def _endpoint_links(self, p: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Lengths ``(n, V)`` of the visible links from each point to every vertex (inf if none).

        Also returns, per point, whether it is strictly inside a real obstacle.
        """
        n, V = len(p), len(self.p_V)
        blocked_real = self.real.contains_interior(p) if n else np.zeros(0, dtype=bool)
        links = np.full((n, V), np.inf)
        if n == 0 or V == 0:
            return links, blocked_real
        in_inflation = self.inflated.contains_interior(p)
        a = np.repeat(p, V, axis=0)
        b = np.tile(self.p_V, (n, 1))
        vis = self.inflated.line_of_sight(a, b).reshape(n, V)
        if in_inflation.any():
            rows = np.flatnonzero(in_inflation)
            a_in = np.repeat(p[rows], V, axis=0)
            b_in = np.tile(self.p_V, (len(rows), 1))
            vis[rows] = self.real.line_of_sight(a_in, b_in).reshape(len(rows), V)
        d = np.hypot(a[:, 0] - b[:, 0], a[:, 1] - b[:, 1]).reshape(n, V)
        links[vis] = d[vis]
        links[blocked_real] = np.inf
        return links, blocked_real

    def _direct(self, p_A: FloatArray, p_B: FloatArray, pairwise: bool) -> FloatArray:
        """Lengths of the direct segments (inf where blocked), all pairs or row-wise."""
        if pairwise:
            a = np.repeat(p_A, len(p_B), axis=0)
            b = np.tile(p_B, (len(p_A), 1))
        else:
            a, b = p_A, p_B
        if len(a) == 0:
            return np.zeros((len(p_A), len(p_B)) if pairwise else 0)
        vis = self.inflated.line_of_sight(a, b)
        relax = self.inflated.contains_interior(a) | self.inflated.contains_interior(b)
        if relax.any():
            vis[relax] = self.real.line_of_sight(a[relax], b[relax])
        d = np.where(vis, np.hypot(*(b - a).T), np.inf)
        return d.reshape(len(p_A), len(p_B)) if pairwise else d

    def distances(self, p_A: ArrayLike, p_B: ArrayLike) -> FloatArray:
        """Shortest obstacle-free path lengths between every pair ``(a, b)``.

        Parameters
        ----------
        p_A : (n_A, 2) array_like
        p_B : (n_B, 2) array_like

        Returns
        -------
        (n_A, n_B) ndarray
            Lengths [mm]; ``inf`` where no path exists.
        """
        A = np.atleast_2d(np.asarray(p_A, dtype=float)).reshape(-1, 2)
        B = np.atleast_2d(np.asarray(p_B, dtype=float)).reshape(-1, 2)
        out = self._direct(A, B, pairwise=True)
        if len(self.p_V) and len(A) and len(B):
            la, _ = self._endpoint_links(A)
            lb, _ = self._endpoint_links(B)
            V = len(self.p_V)
            chunk = max(1, 4_000_000 // (V * V))
            for k in range(0, len(A), chunk):
                # U[a, j] = min_i la[a, i] + D[i, j]: from a to vertex j through the graph.
                U = np.min(la[k : k + chunk, :, None] + self.D[None, :, :], axis=1)
                via = np.min(U[:, None, :] + lb[None, :, :], axis=2)
                out[k : k + chunk] = np.minimum(out[k : k + chunk], via)
        blocked_a = self.real.contains_interior(A)
        blocked_b = self.real.contains_interior(B)
        out[blocked_a, :] = np.inf
        out[:, blocked_b] = np.inf
        return out

    def path(self, p_start: ArrayLike, p_goal: ArrayLike) -> tuple[FloatArray, float]:
        """Shortest obstacle-free path from ``p_start`` to ``p_goal``.

        Returns
        -------
        path : (k, 2) ndarray
            Polyline from start to goal (``(0, 2)`` when none exists).
        length : float
            Its length [mm] (``inf`` when none exists).
        """
        s = np.asarray(p_start, dtype=float).reshape(1, 2)
        g = np.asarray(p_goal, dtype=float).reshape(1, 2)
        if self.real.contains_interior(s)[0] or self.real.contains_interior(g)[0]:
            return np.zeros((0, 2)), float("inf")
        direct = float(self._direct(s, g, pairwise=False)[0])
        best, route = direct, None
        if len(self.p_V):
            la, _ = self._endpoint_links(s)
            lb, _ = self._endpoint_links(g)
            total = la[0][:, None] + self.D + lb[0][None, :]
            k = int(np.argmin(total))
            i, j = divmod(k, len(self.p_V))
            if total[i, j] < best:
                best, route = float(total[i, j]), (i, j)
        if not np.isfinite(best):
            return np.zeros((0, 2)), float("inf")
        if route is None:
            return np.vstack([s, g]), best
        i, j = route
        chain = [j]
        while chain[-1] != i:
            chain.append(int(self._pred[i, chain[-1]]))
        chain.reverse()
        return np.vstack([s, self.p_V[chain], g]), best


def shortest_path(
    p_start: ArrayLike,
    p_goal: ArrayLike,
    obstacles: Region,
    *,
    clearance: float,
    bounds: Bounds | None = None,
) -> tuple[FloatArray, float]:
    """Shortest obstacle-free path between two points (exact visibility graph).

    Builds a :class:`VisibilityGraph` for one query; planners that ask many build one
    themselves.

    Parameters
    ----------
    p_start, p_goal : (2,) array_like
        End points [mm].
    obstacles : Region
        The obstacles.
    clearance : float
        Obstacles are inflated by this much [mm] (see the module notes for endpoints inside
        the inflation).
    bounds : tuple, optional
        ``(xmin, ymin, xmax, ymax)`` [mm]: the path stays inside this box.

    Returns
    -------
    path : (k, 2) ndarray
        Polyline from start to goal, ``(0, 2)`` if none exists.
    length : float
        Length [mm], ``inf`` if none exists.

    >>> from tetherswarm.geometry.regions import Region
    >>> round(shortest_path([0, 0], [3, 4], Region([]), clearance=5.0)[1], 9)
    5.0
    """
    return VisibilityGraph(obstacles, clearance=clearance, bounds=bounds).path(p_start, p_goal)


def polyline_length(path: ArrayLike) -> float:
    """Length of a polyline ``(k, 2)`` [mm]."""
    p = np.asarray(path, dtype=float)
    if len(p) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(p, axis=0).T)))


def points_at_arc_length(path: ArrayLike, s: ArrayLike) -> FloatArray:
    """Points at arc lengths ``s`` along a polyline (clipped to ``[0, length]``).

    >>> points_at_arc_length([[0, 0], [10, 0], [10, 10]], [5, 15]).tolist()
    [[5.0, 0.0], [10.0, 5.0]]
    """
    p = np.asarray(path, dtype=float)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    if len(p) == 1:
        return np.repeat(p, len(s), axis=0)
    seg = np.hypot(*np.diff(p, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.clip(s, 0.0, cum[-1])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(seg[k] > 0, (s - cum[k]) / seg[k], 0.0)
    return p[k] + t[:, None] * (p[k + 1] - p[k])
