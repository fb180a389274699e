"""The world: bounds, home base, landmarks and obstacles (known or unknown to the planner).

The home base ``L0`` is the origin of the global frame G; a static sensor with known pose
``[0, 0, 0]`` stands there. Landmarks ``L1..Ln`` are passive, uniquely identifiable objects
sensed with their own (outer) noise variances.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from tetherswarm.errors import TetherswarmError
from tetherswarm.geometry.regions import Region

HOME_BASE_ID = "L0"


class WorldError(TetherswarmError, ValueError):
    """A world that violates its invariants; the message names the offending item."""


@dataclass(frozen=True, eq=False)
class Landmark:
    """A known landmark.

    Parameters
    ----------
    id : str
        ``"L1"``, ``"L2"``, ...
    p_GL : (2,) ndarray
        Position in G [mm].
    variance_scale : float
        Outer-sensing variance as a multiple of the inter-robot variance (Appendix A: 1, 2, 3).
    """

    id: str
    p_GL: NDArray[np.float64]
    variance_scale: float = 1.0


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A simple polygon; ``known=False`` hides it from the planner until it is revealed."""

    vertices: NDArray[np.float64]
    known: bool = True
    name: str = ""


@dataclass(frozen=True, eq=False)
class World:
    """Bounds ``(xmin, ymin, xmax, ymax)`` [mm], landmarks and obstacles.

    Construct through :meth:`World.create`, which validates.
    """

    bounds: tuple[float, float, float, float]
    landmarks: tuple[Landmark, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()
    _cache: dict[str, Region] = field(default_factory=dict, repr=False, compare=False)

    @staticmethod
    def create(
        bounds: tuple[float, float, float, float],
        landmarks: tuple[Landmark, ...] = (),
        obstacles: tuple[Obstacle, ...] = (),
    ) -> World:
        """Build and validate a world.

        Raises
        ------
        WorldError
            Bounds empty, a polygon not simple, the home base or a landmark inside an
            obstacle or outside the bounds, or duplicate landmark ids.

        >>> World.create((-10, -10, 10, 10)).home_base.tolist()
        [0.0, 0.0]
        """
        world = World(
            bounds=tuple(float(b) for b in bounds),  # type: ignore[arg-type]
            landmarks=tuple(landmarks),
            obstacles=tuple(obstacles),
        )
        world.validate()
        return world

    def validate(self) -> None:
        """Check the invariants; raise :class:`WorldError` naming what is wrong."""
        xmin, ymin, xmax, ymax = self.bounds
        if not (xmin < xmax and ymin < ymax):
            raise WorldError(f"bounds: must satisfy xmin < xmax and ymin < ymax, got {self.bounds}")
        if not (xmin <= 0.0 <= xmax and ymin <= 0.0 <= ymax):
            raise WorldError("bounds: the home base (0, 0) must lie inside the bounds")
        box = shapely.box(xmin, ymin, xmax, ymax)
        for k, obs in enumerate(self.obstacles):
            label = obs.name or f"obstacles[{k}]"
            v = np.asarray(obs.vertices, dtype=float)
            if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
                raise WorldError(f"{label}: needs at least 3 vertices of (x, y)")
            poly = Polygon(v)
            if not poly.is_valid or poly.area <= 0.0:
                raise WorldError(
                    f"{label}: polygon is not simple ({shapely.is_valid_reason(poly)})"
                )
            if not box.covers(poly):
                raise WorldError(f"{label}: polygon extends outside the bounds {self.bounds}")
        seen = {HOME_BASE_ID}
        region = self.region(known_only=False)
        if region.contains_interior(np.zeros((1, 2)))[0]:
            raise WorldError("home base L0 at (0, 0) lies inside an obstacle")
        for lm in self.landmarks:
            if lm.id in seen:
                raise WorldError(f"landmark {lm.id}: duplicate id")
            seen.add(lm.id)
            p = np.asarray(lm.p_GL, dtype=float)
            if p.shape != (2,) or not np.all(np.isfinite(p)):
                raise WorldError(f"landmark {lm.id}: position must be two finite numbers")
            if not (xmin <= p[0] <= xmax and ymin <= p[1] <= ymax):
                raise WorldError(f"landmark {lm.id}: position {p.tolist()} is outside the bounds")
            if region.contains_interior(p[None])[0]:
                raise WorldError(f"landmark {lm.id}: position {p.tolist()} lies inside an obstacle")
            if not lm.variance_scale > 0.0:
                raise WorldError(f"landmark {lm.id}: variance_scale must be > 0")

    @property
    def home_base(self) -> NDArray[np.float64]:
        """Position of the home base L0 in G [mm]: the origin."""
        return np.zeros(2)

    @cached_property
    def connectivity_points(self) -> dict[str, NDArray[np.float64]]:
        """Positions of all candidate connectivity points ``{"L0": ..., "L1": ...}``."""
        points = {HOME_BASE_ID: self.home_base}
        points.update({lm.id: np.asarray(lm.p_GL, dtype=float) for lm in self.landmarks})
        return points

    @property
    def p_GL(self) -> NDArray[np.float64]:
        """Landmark positions ``(n_L, 2)`` [mm] in the order of :attr:`landmarks`."""
        if not self.landmarks:
            return np.zeros((0, 2))
        return np.array([lm.p_GL for lm in self.landmarks], dtype=float)

    def landmark_index(self, landmark_id: str) -> int:
        """Index of a landmark in :attr:`landmarks`."""
        for k, lm in enumerate(self.landmarks):
            if lm.id == landmark_id:
                return k
        raise KeyError(landmark_id)

    def region(self, *, known_only: bool) -> Region:
        """Return the obstacle region: all obstacles (the truth) or the known ones (the map)."""
        key = "known" if known_only else "all"
        if key not in self._cache:
            polys = [o.vertices for o in self.obstacles if o.known or not known_only]
            self._cache[key] = Region(polys)
        return self._cache[key]

    def known(self) -> World:
        """Return the world as the planner sees it: unknown obstacles removed."""
        return World(
            bounds=self.bounds,
            landmarks=self.landmarks,
            obstacles=tuple(o for o in self.obstacles if o.known),
        )

    def with_revealed(self, obstacle_indices: list[int]) -> World:
        """Mark the given obstacles as known (re-planning after a discovery)."""
        obstacles = tuple(
            Obstacle(o.vertices, True, o.name) if k in obstacle_indices else o
            for k, o in enumerate(self.obstacles)
        )
        return World(bounds=self.bounds, landmarks=self.landmarks, obstacles=obstacles)

    def with_obstacles(self, extra: tuple[Obstacle, ...]) -> World:
        """Return the same world with further (known) obstacles added."""
        return World(
            bounds=self.bounds, landmarks=self.landmarks, obstacles=self.obstacles + extra
        )
