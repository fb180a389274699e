"""Obstacle regions: vectorised line of sight and point-in-obstacle tests (shapely 2).

A segment is *visible* unless it passes through the interior of an obstacle: grazing a
vertex or running along an edge does not block it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry


class Region:
    """The union of a set of polygons, prepared for repeated queries.

    Parameters
    ----------
    polygons : sequence of (k, 2) array_like
        Polygon vertices [mm], each a simple ring (closing vertex optional).
    """

    def __init__(self, polygons: Sequence[ArrayLike]) -> None:
        polys = [Polygon(np.asarray(v, dtype=float)) for v in polygons]
        self.is_empty = len(polys) == 0
        self.geometry: BaseGeometry = shapely.union_all(polys) if polys else Polygon()
        shapely.prepare(self.geometry)

    def line_of_sight(self, p_a: ArrayLike, p_b: ArrayLike) -> NDArray[np.bool_]:
        """Whether each segment ``p_a[k] -> p_b[k]`` avoids the region's interior.

        Parameters
        ----------
        p_a, p_b : (n, 2) array_like
            Segment end points [mm].

        Returns
        -------
        (n,) bool ndarray

        >>> r = Region([[(0, 0), (1, 0), (1, 1), (0, 1)]])
        >>> r.line_of_sight([[-1, 0.5], [-1, -1]], [[2, 0.5], [2, -1]]).tolist()
        [False, True]
        """
        a = np.atleast_2d(np.asarray(p_a, dtype=float))
        b = np.atleast_2d(np.asarray(p_b, dtype=float))
        n = len(a)
        visible = np.ones(n, dtype=bool)
        if self.is_empty or n == 0:
            return visible
        degenerate = np.all(a == b, axis=1)
        coords = np.stack([a, b], axis=1)
        lines = shapely.linestrings(coords[~degenerate])
        hit = shapely.intersects(self.geometry, lines)
        if hit.any():
            # Only boundary contact (a grazed vertex, a run along an edge) keeps sight.
            idx = np.flatnonzero(hit)
            hit[idx] = ~shapely.touches(self.geometry, lines[idx])
        visible[~degenerate] = ~hit
        if degenerate.any():
            visible[degenerate] = ~self.contains_interior(a[degenerate])
        return visible

    def contains_interior(self, p: ArrayLike) -> NDArray[np.bool_]:
        """Whether each point lies strictly inside the region (not on its boundary).

        >>> square = Region([[(0, 0), (1, 0), (1, 1), (0, 1)]])
        >>> square.contains_interior([[0.5, 0.5], [1, 0.5]]).tolist()
        [True, False]
        """
        pts = np.atleast_2d(np.asarray(p, dtype=float))
        if self.is_empty or len(pts) == 0:
            return np.zeros(len(pts), dtype=bool)
        return np.asarray(shapely.contains_xy(self.geometry, pts[:, 0], pts[:, 1]), dtype=bool)

    def segment_blocked_fraction(self, p_a: ArrayLike, p_b: ArrayLike) -> NDArray[np.float64]:
        """Fraction of each segment's length ``[0, 1]`` at which it first enters the interior.

        Returns 1.0 for segments that never enter it. Used by the simulator to stop a member
        at first contact with an obstacle.
        """
        a = np.atleast_2d(np.asarray(p_a, dtype=float))
        b = np.atleast_2d(np.asarray(p_b, dtype=float))
        out = np.ones(len(a))
        blocked = ~self.line_of_sight(a, b)
        for k in np.flatnonzero(blocked):
            line = shapely.linestrings([a[k], b[k]])
            length = float(np.hypot(*(b[k] - a[k])))
            inter = shapely.intersection(line, self.geometry.boundary)
            pts = shapely.get_coordinates(inter)
            if length == 0.0 or len(pts) == 0:
                out[k] = 0.0
                continue
            s = np.hypot(pts[:, 0] - a[k, 0], pts[:, 1] - a[k, 1]) / length
            # Entering: the first boundary point after which the segment is inside.
            s = np.sort(s)
            for sk in s:
                probe = a[k] + min(sk + 1e-6, 1.0) * (b[k] - a[k])
                if self.contains_interior(probe[None])[0]:
                    out[k] = max(0.0, sk)
                    break
            else:
                out[k] = 0.0
        return out
