"""Inner loop of tether formation (IV.A.1.iii): the shortest tether to one connectivity point.

A tether from connectivity point ``L`` to the centroid of configuration ``C_i`` follows the
shortest obstacle-free path from ``L`` to the centroid; its nodes sit at arc length
``j * z_max / sf`` along the path for ``j = 1 .. n_N - 1`` (eq. 11 on a straight path) and the
last one at the centroid (eq. 14), with ``n_N = ceil(l / (z_max / sf))`` (eq. 13). Its cost is
the approximate localization error ``e_l ~ delta(L) * l`` of eq. (10).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from tetherswarm.geometry.regions import Region
from tetherswarm.geometry.shortest_path import points_at_arc_length
from tetherswarm.planning.types import PlannerParams
from tetherswarm.world import HOME_BASE_ID, World

FloatArray = NDArray[np.float64]

#: A shortest-path oracle: ``(p_start, p_goal) -> (path (k, 2), length)``.
PathFunction = Callable[[FloatArray, FloatArray], tuple[FloatArray, float]]

#: Lengths within this of a multiple of the spacing count as that multiple [mm] (eq. 13).
LENGTH_TOLERANCE = 1e-6

#: Home-base anchor variance in units of sigma_int^2: sensed both ways, two measurements.
HOME_BASE_ANCHOR_VARIANCE = 0.5


def n_tether_nodes(
    length: float, sensing_range: float, safety_factor: float, *, tol: float = LENGTH_TOLERANCE
) -> int:
    """Count the nodes of a tether, eq. (13): at least one (the node at the centroid).

    A length within ``tol`` [mm] above a multiple of the spacing counts as that multiple, so
    floating-point noise from path lengths does not add a node.

    >>> n_tether_nodes(length=500.0, sensing_range=200.0, safety_factor=2.0)
    5
    >>> n_tether_nodes(length=500.0000001, sensing_range=200.0, safety_factor=2.0)
    5
    >>> n_tether_nodes(length=500.01, sensing_range=200.0, safety_factor=2.0)
    6
    """
    spacing = sensing_range / safety_factor
    return max(1, math.ceil((length - tol) / spacing))


def place_nodes(path: ArrayLike, spacing: float, n_nodes: int) -> FloatArray:
    """Node positions along a path, eqs. (11) and (14).

    Parameters
    ----------
    path : (k, 2) array_like
        From the connectivity point to the centroid [mm].
    spacing : float
        ``z_max / sf`` [mm].
    n_nodes : int
        ``n_N``.

    Returns
    -------
    (n_nodes, 2) ndarray
        Nodes at arc length ``j * spacing``, ``j = 1 .. n_N - 1``, then the path's end.

    >>> place_nodes([[0, 0], [250, 0]], 100.0, 3).tolist()
    [[100.0, 0.0], [200.0, 0.0], [250.0, 0.0]]
    """
    p = np.asarray(path, dtype=float)
    j = np.arange(1, n_nodes, dtype=float)
    inner = points_at_arc_length(p, j * spacing) if n_nodes > 1 else np.zeros((0, 2))
    return np.vstack([inner, p[-1:]])


def links_clear(
    p_a: ArrayLike,
    p_b: ArrayLike,
    region: Region,
    clearance: float,
    *,
    relaxed: ArrayLike | None = None,
) -> NDArray[np.bool_]:
    """Whether each link ``p_a[k] -> p_b[k]`` keeps ``clearance`` [mm] from the obstacles.

    A ``relaxed`` link (one to a connectivity point or a configuration centroid that itself
    stands closer than ``clearance`` to an obstacle) needs only to stay out of the obstacles'
    interior, as the shortest paths' links to such points do
    (:mod:`~tetherswarm.geometry.shortest_path`). With ``clearance`` 0 this is line of sight.

    >>> r = Region([[(0, 0), (10, 0), (10, 10), (0, 10)]])
    >>> links_clear([[-20, 12], [-20, 15]], [[30, 12], [30, 15]], r, 5.0).tolist()
    [False, True]
    """
    a = np.atleast_2d(np.asarray(p_a, dtype=float))
    b = np.atleast_2d(np.asarray(p_b, dtype=float))
    sight = region.line_of_sight(a, b)
    if clearance <= 0.0 or region.is_empty or len(a) == 0:
        return sight
    segments = shapely.linestrings(np.stack([a, b], axis=1))
    degenerate = np.all(a == b, axis=1)
    if degenerate.any():
        segments[degenerate] = shapely.points(a[degenerate])
    far = shapely.distance(region.geometry, segments) >= clearance - _clearance_tolerance(clearance)
    if relaxed is None:
        return sight & far
    return np.where(np.asarray(relaxed, dtype=bool), sight, sight & far)


def _clearance_tolerance(clearance: float) -> float:
    """Return the rounding allowance [mm] on a clearance (links on inflated edges sit on it)."""
    return 1e-9 * clearance + 1e-7


def within_clearance(p: ArrayLike, region: Region, clearance: float) -> NDArray[np.bool_]:
    """Whether each point stands closer than ``clearance`` [mm] to an obstacle."""
    pts = np.atleast_2d(np.asarray(p, dtype=float))
    if clearance <= 0.0 or region.is_empty or len(pts) == 0:
        return np.zeros(len(pts), dtype=bool)
    d = shapely.distance(region.geometry, shapely.points(pts))
    return np.asarray(d < clearance - _clearance_tolerance(clearance), dtype=bool)


def place_nodes_around_corners(
    path: ArrayLike, spacing: float, region: Region, *, clearance: float = 0.0
) -> FloatArray:
    """Nodes along a bent path that keep every link in sight: eq. (11) plus corner nodes.

    Walking from the connectivity point, the next node goes ``spacing`` further along the
    path if the link to it keeps ``clearance`` from the obstacles (:func:`links_clear`);
    otherwise on the farthest path vertex before that point whose link does (a vertex of a
    visibility-graph path lies on the clearance-inflated obstacles, and the path's own
    segments keep the clearance, so the next vertex always does). Every bend the link would
    cut is honoured, however many fall within one spacing. The last node is the path's end.
    On a straight path this is exactly :func:`place_nodes`, eq. (13)'s count, the fewest any
    chain can have; each corner it has to honour costs at most one node more.

    >>> place_nodes_around_corners([[0, 0], [250, 0]], 100.0, Region([])).tolist()
    [[100.0, 0.0], [200.0, 0.0], [250.0, 0.0]]
    """
    p = np.asarray(path, dtype=float)
    if len(p) < 2:
        return p[-1:].copy()
    seg = np.hypot(*np.diff(p, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(cum[-1])
    start_close, end_close = within_clearance(p[[0, -1]], region, clearance)
    nodes: list[FloatArray] = []
    s = 0.0
    here = p[0]
    while total - s > LENGTH_TOLERANCE:
        t = min(s + spacing, total)
        last = t >= total - LENGTH_TOLERANCE
        q = p[-1] if last else points_at_arc_length(p, [t])[0]
        relax = (start_close and s == 0.0) or (end_close and last)
        if not links_clear(here[None], q[None], region, clearance, relaxed=[relax])[0]:
            between = np.flatnonzero((cum > s + LENGTH_TOLERANCE) & (cum < t - LENGTH_TOLERANCE))
            if len(between):
                first = np.full(len(between), start_close and s == 0.0)
                ok = links_clear(np.repeat(here[None], len(between), axis=0), p[between],
                                 region, clearance, relaxed=first)  # fmt: skip
                k = int(between[np.flatnonzero(ok)[-1]]) if ok.any() else int(between[0])
                t, q = float(cum[k]), p[k]
        nodes.append(q)
        here, s = q, t
    if not nodes:
        nodes.append(p[-1])
    return np.asarray(nodes)


def default_delta(variance_scale: float, *, home_base: bool) -> float:
    """Default error-accumulation rate ``delta(L)`` of eq. (10), relative to the home base.

    The tip error of a tether grows with its length (Appendix A.A) at a rate set by how well
    its anchor is measured (A.B). The anchor term, in units of ``sigma_int^2``, is ``1/2`` for
    the home base (its static sensor senses the first node *and* the node senses it: two
    independent measurements) and ``variance_scale`` for a landmark (sensed one way only, with
    variance ``variance_scale * sigma_int^2``). Adding the per-hop inter-robot term (1) and
    taking the standard deviation gives

    ``delta(L) = sqrt((1 + v(L)) / (1 + 1/2))``,

    so ``delta(L0) = 1`` and landmarks of scale 1, 2, 3 get 1.155, 1.414, 1.633. Only ratios
    matter to the outer loop; :attr:`PlannerParams.delta_overrides` replaces these with fitted
    values (give them on the same scale, e.g. also override ``L0``).

    >>> default_delta(1.0, home_base=True)
    1.0
    >>> round(default_delta(2.0, home_base=False), 3)
    1.414
    """
    v = HOME_BASE_ANCHOR_VARIANCE if home_base else float(variance_scale)
    return math.sqrt((1.0 + v) / (1.0 + HOME_BASE_ANCHOR_VARIANCE))


def delta_table(world: World, params: PlannerParams) -> dict[str, float]:
    """``delta(L)`` for every connectivity point: defaults, then the overrides.

    Raises
    ------
    ValueError
        An override names an unknown connectivity point or is not positive.
    """
    table = {HOME_BASE_ID: default_delta(1.0, home_base=True)}
    for lm in world.landmarks:
        table[lm.id] = default_delta(lm.variance_scale, home_base=False)
    for key, value in params.delta_overrides:
        if key not in table:
            raise ValueError(f"delta_overrides: unknown connectivity point {key!r}")
        if not value > 0.0:
            raise ValueError(f"delta_overrides: {key} must be > 0, got {value}")
        table[key] = float(value)
    return table


@dataclass(frozen=True, eq=False)
class TetherCandidate:
    """The best tether from one connectivity point to one configuration centroid.

    Parameters
    ----------
    connectivity_point : str
    p_GL : (2,) ndarray
        Connectivity point [mm].
    p_GC : (2,) ndarray
        Configuration centroid [mm].
    path : (k, 2) ndarray
        Shortest obstacle-free path from ``p_GL`` to ``p_GC`` (``(0, 2)`` if none).
    p_GN : (n_N, 2) ndarray
        Nodes (``(0, 2)`` if there is no path).
    length : float
        ``l`` [mm], ``inf`` if there is no path.
    cost : float
        Eq. (10), ``delta(L) * l``.
    problem : str
        Why the geometry is infeasible (empty when it is feasible).
    """

    connectivity_point: str
    p_GL: FloatArray
    p_GC: FloatArray
    path: FloatArray
    p_GN: FloatArray
    length: float
    cost: float
    problem: str = ""

    @property
    def n_nodes(self) -> int:
        """``n_N``: sensors this tether needs."""
        return len(self.p_GN)

    @property
    def geometric_ok(self) -> bool:
        """A path exists and every node satisfies the chain condition."""
        return not self.problem

    def fits(self, n_available: int) -> bool:
        """Feasible with ``n_available`` sensors."""
        return self.geometric_ok and self.n_nodes <= n_available


def check_chain(
    p_GL: ArrayLike,
    p_GN: ArrayLike,
    region: Region,
    sensing_range: float,
    *,
    clearance: float = 0.0,
) -> str:
    """Check the chain condition of IV.A.1.ii on planned nodes; return the problem or ``""``.

    Every node must lie outside the obstacles and be in range and sight of its predecessor,
    the first of the connectivity point, with every link keeping ``clearance`` [mm] from the
    obstacles (:func:`links_clear`; the links to a connectivity point or to the last node,
    the centroid, that stands within the clearance itself need only be in sight). The
    problem names the link: ``"link 3 (node 2 -> node 3) passes within the 10 mm clearance
    of an obstacle"``.
    """
    nodes = np.asarray(p_GN, dtype=float).reshape(-1, 2)
    prev = np.vstack([np.asarray(p_GL, dtype=float).reshape(1, 2), nodes[:-1]])
    inside = region.contains_interior(nodes)
    if inside.any():
        return f"node {int(np.argmax(inside)) + 1} lies inside an obstacle"
    far = np.hypot(*(nodes - prev).T) > sensing_range * (1.0 + 1e-9)
    if far.any():
        return f"node {int(np.argmax(far)) + 1} is out of range of its predecessor"
    blind = ~region.line_of_sight(prev, nodes)
    if blind.any():
        return f"node {int(np.argmax(blind)) + 1} is out of sight of its predecessor"
    if clearance > 0.0:
        # Links to a connectivity point or centroid that stands within the clearance itself
        # need only be in sight (as the shortest path's links to it).
        relaxed = np.zeros(len(nodes), dtype=bool)
        relaxed[0] |= bool(within_clearance(prev[:1], region, clearance)[0])
        relaxed[-1] |= bool(within_clearance(nodes[-1:], region, clearance)[0])
        close = ~links_clear(prev, nodes, region, clearance, relaxed=relaxed)
        if close.any():
            k = int(np.argmax(close)) + 1
            start = "the connectivity point" if k == 1 else f"node {k - 1}"
            return (
                f"link {k} ({start} -> node {k}) passes within the {clearance:g} mm "
                f"clearance of an obstacle"
            )
    return ""


def form_tether(
    connectivity_point: str,
    p_GL: ArrayLike,
    p_GC: ArrayLike,
    *,
    path_function: PathFunction,
    region: Region,
    params: PlannerParams,
    delta: float,
) -> TetherCandidate:
    """Form the shortest tether from a connectivity point to a centroid (inner loop).

    Parameters
    ----------
    connectivity_point : str
        Its id.
    p_GL, p_GC : (2,) array_like
        Connectivity point and configuration centroid [mm].
    path_function : callable
        Shortest obstacle-free path oracle (visibility graph or RRT*).
    region : Region
        The known obstacles, against which the chain condition is checked, every link
        keeping ``params.clearance`` from them.
    params : PlannerParams
    delta : float
        ``delta(L)`` of eq. (10).
    """
    a = np.asarray(p_GL, dtype=float).reshape(2)
    b = np.asarray(p_GC, dtype=float).reshape(2)
    path, length = path_function(a, b)
    if not np.isfinite(length):
        return TetherCandidate(
            connectivity_point,
            a,
            b,
            np.zeros((0, 2)),
            np.zeros((0, 2)),
            np.inf,
            np.inf,
            "no obstacle-free path",
        )
    n = n_tether_nodes(length, params.sensing_range, params.safety_factor)
    p_GN = place_nodes(path, params.spacing, n)
    clearance = params.clearance
    problem = check_chain(a, p_GN, region, params.sensing_range, clearance=clearance)
    if problem and len(path) > 2:
        # A bent path: eq. (11)'s nodes cut the corners; honour them with a node each.
        p_GN = place_nodes_around_corners(path, params.spacing, region, clearance=clearance)
        problem = check_chain(a, p_GN, region, params.sensing_range, clearance=clearance)
    return TetherCandidate(
        connectivity_point,
        a,
        b,
        np.asarray(path, dtype=float),
        p_GN,
        float(length),
        float(delta * length),
        problem,
    )
