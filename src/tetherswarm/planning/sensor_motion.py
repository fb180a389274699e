"""Sensor-motion planning (eq. 5, IV.A.3): each sensor's PTP path through the plan.

The waypoints come from the allocation (a sensor's node on each tether, or the swarm
centroid while it rides); a leg between consecutive waypoints is the shortest obstacle-free
path on the clearance-inflated known map, so no leg crosses a known obstacle.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tetherswarm.geometry.shortest_path import VisibilityGraph

FloatArray = NDArray[np.float64]


def sensor_legs(waypoints: ArrayLike, graph: VisibilityGraph) -> tuple[tuple[FloatArray, ...], ...]:
    """Obstacle-free polylines between consecutive waypoints of every sensor.

    Parameters
    ----------
    waypoints : (n_S, n_T + 1, 2) array_like
        Eq. (5) for every sensor [mm].
    graph : VisibilityGraph
        Shortest paths on the known map.

    Returns
    -------
    tuple of tuple of (k, 2) ndarray
        ``legs[s][t]`` from waypoint ``t`` to ``t + 1``; a sensor that does not move has the
        two-point leg ``[p, p]``.

    Raises
    ------
    ValueError
        A leg has no obstacle-free path (the allocation would not have chosen it).
    """
    W = np.asarray(waypoints, dtype=float)
    out: list[tuple[FloatArray, ...]] = []
    for s in range(W.shape[0]):
        legs: list[FloatArray] = []
        for t in range(W.shape[1] - 1):
            a, b = W[s, t], W[s, t + 1]
            if np.array_equal(a, b):
                legs.append(np.vstack([a, b]))
                continue
            path, length = graph.path(a, b)
            if not np.isfinite(length):
                raise ValueError(
                    f"S{s + 1}: no obstacle-free path from {a.tolist()} to {b.tolist()}"
                )
            legs.append(path)
        out.append(tuple(legs))
    return tuple(out)
