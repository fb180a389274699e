"""Swarm configurations (eq. 16) and generators of random topologies and PTP paths."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tetherswarm.geometry.se2 import transform_points

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SwarmConfiguration:
    """A desired swarm configuration ``C = (x_GC, theta_GC, T)``, eq. (16).

    Parameters
    ----------
    X_GC : (3,) ndarray
        Pose of the configuration frame C (at the swarm centroid) in G [mm, rad].
    p_CR : (n_R, 2) ndarray
        Topology: robot positions in C [mm]; their mean is the origin of C.
    """

    X_GC: FloatArray
    p_CR: FloatArray

    @staticmethod
    def from_global(p_GR: ArrayLike, theta_GC: float = 0.0) -> SwarmConfiguration:
        """Build the configuration whose frame sits at the centroid of ``p_GR``, heading theta."""
        p = np.asarray(p_GR, dtype=float)
        c = p.mean(axis=0)
        X_GC = np.array([c[0], c[1], theta_GC])
        R = np.array([[np.cos(theta_GC), np.sin(theta_GC)], [-np.sin(theta_GC), np.cos(theta_GC)]])
        return SwarmConfiguration(X_GC, (p - c) @ R.T)

    @property
    def n_robots(self) -> int:
        """Number of robots ``n_R``."""
        return len(self.p_CR)

    @property
    def centroid(self) -> FloatArray:
        """``x_GC`` [mm]."""
        return np.asarray(self.X_GC[:2], dtype=float)

    @property
    def p_GR(self) -> FloatArray:
        """Desired robot positions in G ``(n_R, 2)`` [mm]."""
        return transform_points(self.X_GC, self.p_CR)


def random_topology(
    n_robots: int,
    *,
    rng: np.random.Generator,
    radius: float = 75.0,
    min_spacing: float = 25.0,
    max_tries: int = 10_000,
) -> FloatArray:
    """Random topology: ``n_robots`` points in a disc with a minimum spacing, centred.

    Points are rejection-sampled; when the disc is too crowded for the spacing, the spacing
    shrinks until they fit. Within a disc of radius 75 mm every pair is within 200 mm, so the
    team is connected at z_max = 200 mm.
    """
    spacing = min_spacing
    pts = np.empty((n_robots, 2))
    while True:
        count = 0
        tries = 0
        while count < n_robots and tries < max_tries:
            tries += 1
            r = radius * np.sqrt(rng.random())
            a = 2 * np.pi * rng.random()
            q = np.array([r * np.cos(a), r * np.sin(a)])
            # Vectorised spacing test (a Python loop over the accepted points is quadratic).
            if np.all(np.hypot(q[0] - pts[:count, 0], q[1] - pts[:count, 1]) >= spacing):
                pts[count] = q
                count += 1
        if count == n_robots:
            return pts - pts.mean(axis=0)
        spacing *= 0.8


def random_ptp_path(
    n_configurations: int,
    n_robots: int,
    *,
    rng: np.random.Generator,
    step_min: float = 200.0,
    step_max: float = 300.0,
    bound_radius: float = 600.0,
    start: ArrayLike = (0.0, 0.0),
    topology_radius: float = 75.0,
    min_spacing: float = 25.0,
) -> list[SwarmConfiguration]:
    """Random PTP path ``C_0..C_{n_c}``: steps of ``step_min..step_max`` mm within a radius.

    ``C_0`` is centred at ``start`` with its own random topology; each later centroid is the
    previous one plus a step in a uniformly random direction, rejection-sampled until it lies
    within ``bound_radius`` of the origin. Each configuration has a new random topology and
    heading (paper VI: "randomly changed topology").
    """
    configs = []
    c = np.asarray(start, dtype=float)
    for i in range(n_configurations + 1):
        if i > 0:
            for _ in range(10_000):
                step = rng.uniform(step_min, step_max)
                a = rng.uniform(-np.pi, np.pi)
                q = c + step * np.array([np.cos(a), np.sin(a)])
                if np.hypot(*q) <= bound_radius:
                    c = q
                    break
            else:  # pragma: no cover - needs a bound smaller than a step
                raise ValueError("random_ptp_path: bound_radius too small for the step size")
        theta = rng.uniform(-np.pi, np.pi)
        topo = random_topology(n_robots, rng=rng, radius=topology_radius, min_spacing=min_spacing)
        configs.append(SwarmConfiguration(np.array([c[0], c[1], theta]), topo))
    return configs
