"""The simulator: the only holder of the truth. Implements :class:`SwarmIO`.

``SimulatedSwarm`` keeps the true poses of the home-base static sensor, the swarm robots and
the mobile sensors; executes turn-then-straight commands with the noise of
:class:`~tetherswarm.models.motion.MotionModel`, sampled in time (guards, obstacle contact and
the tether's chain condition are checked along the motion); and generates the measurements
that exist. Only the experiment layer may call the ``truth_*`` accessors, to score a run.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from tetherswarm.control.interfaces import HOME, Commands, Executed, Measurements, Roster
from tetherswarm.geometry.regions import Region
from tetherswarm.models.motion import TURN_FRACTION, MotionModel
from tetherswarm.models.sensing import SensingModel
from tetherswarm.world import HOME_BASE_ID, World

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ConnectivitySample:
    """Whether the tether's chain condition held at one instant of a move."""

    stage: str
    configuration: int
    connectivity_point: str
    connected: bool


@dataclass
class SimulationLog:
    """What the simulator recorded; read by the experiment layer only."""

    connectivity: list[ConnectivitySample] = field(default_factory=list)
    frames: list[tuple[str, int, FloatArray]] = field(default_factory=list)

    def connectivity_fraction(self, configuration: int) -> float | None:
        """Fraction of samples of a configuration whose chain held (None: none recorded)."""
        flags = [s.connected for s in self.connectivity if s.configuration == configuration]
        return float(np.mean(flags)) if flags else None


class SimulatedSwarm:
    """A simulated swarm-sensor team in a world.

    Parameters
    ----------
    world : World
        The true world, unknown obstacles included.
    roster : Roster
        Member numbering.
    X_GM : (n_members, 3) array_like
        True initial poses; row 0 (the home base) must be ``[0, 0, 0]``.
    motion, sensing : MotionModel, SensingModel
    rng : numpy.random.Generator
        Source of all the simulator's noise; motion, sensing and guard readings get
        independent child streams, so a strategy that senses more does not shift the
        motion noise of another.
    samples_per_command : int
        Instants per move at which the chain condition is checked.
    guard_step : float
        Odometer resolution of guarded moves [mm].
    record_frames : bool
        Keep the true poses at every sample (for animations).
    """

    def __init__(
        self,
        world: World,
        roster: Roster,
        X_GM: FloatArray,
        *,
        motion: MotionModel,
        sensing: SensingModel,
        rng: np.random.Generator,
        samples_per_command: int = 10,
        guard_step: float = 2.0,
        record_frames: bool = False,
    ) -> None:
        X = np.array(X_GM, dtype=float)
        if X.shape != (roster.n_members, 3):
            raise ValueError(f"X_GM: expected shape {(roster.n_members, 3)}, got {X.shape}")
        if not np.allclose(X[HOME], 0.0):
            raise ValueError("X_GM[0]: the home-base sensor must be at the origin of G")
        self._world = world
        self._roster = roster
        self._X = X
        self._alive = np.ones(roster.n_members, dtype=bool)
        self.motion = motion
        self.sensing = sensing
        self._motion_rng, self._sense_rng, self._guard_rng = rng.spawn(3)
        self._region: Region = world.region(known_only=False)
        self._revealed: set[int] = {k for k, o in enumerate(world.obstacles) if o.known}
        self._samples = int(samples_per_command)
        self._guard_step = float(guard_step)
        self._record = record_frames
        self.log = SimulationLog()
        if record_frames:
            self.log.frames.append(("start", 0, X.copy()))

    # --- SwarmIO -------------------------------------------------------------------------
    @property
    def roster(self) -> Roster:
        """Member numbering."""
        return self._roster

    def execute(self, commands: Commands) -> Executed:
        """Execute ``commands`` simultaneously with motion noise; see :class:`SwarmIO`."""
        m = commands.members
        if np.any(m == HOME):
            raise ValueError("Commands: the home-base sensor (member 0) cannot move")
        k = len(m)
        failed = ~self._alive[m]
        turn = np.where(failed, 0.0, commands.turn)
        target = np.where(failed, 0.0, commands.distance)
        z = self.motion.draw(k, rng=self._motion_rng)
        X0 = self._X[m].copy()

        # Obstacle contact: how far each member can drive before entering an obstacle.
        heading_end = self.motion.realise(X0, turn, np.zeros(k), z)
        full = self.motion.realise(X0, turn, target, z)
        frac = self._region.segment_blocked_fraction(heading_end[:, :2], full[:, :2])
        contact = frac < 1.0
        limit = np.where(contact, np.maximum(frac * target - 1.0, 0.0), target)
        revealed_idx: set[int] = set()
        if contact.any():
            for j in np.flatnonzero(contact):
                revealed_idx |= self._obstacles_hit(heading_end[j, :2], full[j, :2])

        guarded = commands.guard_member >= 0  # type: ignore[operator]
        guarded &= ~failed
        max_d = float(target.max(initial=0.0))
        n_steps = self._samples
        if guarded.any() and max_d > 0.0:
            n_steps = max(n_steps, int(np.ceil(max_d / self._guard_step / (1 - TURN_FRACTION))))
        sample_every = max(1, n_steps // self._samples)
        odometer = np.zeros(k)
        stopped = np.zeros(k, dtype=bool)
        fired = np.zeros(k, dtype=bool)
        for step in range(1, n_steps + 1):
            tau = step / n_steps
            turn_progress = min(tau / TURN_FRACTION, 1.0)
            lin = max(0.0, (tau - TURN_FRACTION) / (1.0 - TURN_FRACTION))
            want = np.minimum(lin * target, limit)
            odometer = np.where(stopped, odometer, want)
            self._X[m] = self.motion.realise(X0, turn, odometer, z, turn_progress)
            if guarded.any():
                newly = self._guards_fired(commands, guarded & ~stopped)
                fired |= newly
                stopped |= newly
            if step % sample_every == 0 or step == n_steps:
                self._record_sample(commands)
        executed_distance = np.where(stopped, odometer, np.minimum(target, limit))
        contact &= ~fired
        revealed_idx |= self._links_cut(commands)
        new = sorted(revealed_idx - self._revealed)
        self._revealed |= set(new)
        revealed = tuple(np.asarray(self._world.obstacles[j].vertices, float) for j in new)
        return Executed(
            members=m.copy(),
            turn=turn,
            distance=executed_distance,
            guarded=fired,
            contact=contact,
            revealed=revealed,
            failed=failed,
        )

    def sense(self) -> Measurements:
        """Every reading that exists now (in range, in sight, not dropped); see :class:`SwarmIO`."""
        s = self.sensing
        alive = np.flatnonzero(self._alive)
        P = self._X[alive, :2]
        tree = cKDTree(P)
        pairs = tree.query_pairs(s.sensing_range, output_type="ndarray")
        if len(pairs):
            vis = self._region.line_of_sight(P[pairs[:, 0]], P[pairs[:, 1]])
            pairs = pairs[vis]
        obs = alive[np.concatenate([pairs[:, 0], pairs[:, 1]])] if len(pairs) else np.zeros(0, int)
        tgt = alive[np.concatenate([pairs[:, 1], pairs[:, 0]])] if len(pairs) else np.zeros(0, int)
        if s.dropout > 0.0 and len(obs):
            keep = self._sense_rng.random(len(obs)) >= s.dropout
            obs, tgt = obs[keep], tgt[keep]
        d, b = s.sample(self._X[obs], self._X[tgt, :2], rng=self._sense_rng)
        lo, li = [], []
        for j, lm in enumerate(self._world.landmarks):
            near = np.asarray(tree.query_ball_point(lm.p_GL, s.sensing_range), dtype=int)
            if len(near):
                vis = self._region.line_of_sight(P[near], np.broadcast_to(lm.p_GL, (len(near), 2)))
                near = near[vis]
            lo.append(alive[near])
            li.append(np.full(len(near), j))
        lm_obs = np.concatenate(lo) if lo else np.zeros(0, int)
        lm_idx = np.concatenate(li) if li else np.zeros(0, int)
        if s.dropout > 0.0 and len(lm_obs):
            keep = self._sense_rng.random(len(lm_obs)) >= s.dropout
            lm_obs, lm_idx = lm_obs[keep], lm_idx[keep]
        scale = np.array([lm.variance_scale for lm in self._world.landmarks])[lm_idx] if len(
            lm_idx
        ) else np.ones(0)
        p_L = self._world.p_GL[lm_idx] if len(lm_idx) else np.zeros((0, 2))
        ld, lb = s.sample(self._X[lm_obs], p_L, rng=self._sense_rng, variance_scale=scale)
        return Measurements.from_arrays(obs, tgt, d, b, lm_obs, lm_idx, ld, lb)

    # --- faults ----------------------------------------------------------------------------
    def fail_member(self, member: int) -> None:
        """A member stops responding: it neither moves, senses, nor is sensed."""
        if member == HOME:
            raise ValueError("the home-base sensor cannot fail")
        self._alive[member] = False

    # --- truth (experiment layer only) ------------------------------------------------------
    def truth_X_GM(self) -> FloatArray:
        """True poses of all members ``(n_members, 3)``: for scoring, never for control."""
        return self._X.copy()

    def truth_alive(self) -> NDArray[np.bool_]:
        """Which members still respond."""
        return self._alive.copy()

    def chain_holds(
        self, chain: tuple[int, ...], connectivity_point: str, X_GM: FloatArray | None = None
    ) -> bool:
        """The chain condition of IV.A.1.ii at the current (or given) true poses.

        The first node is in range and sight of the connectivity point; every other node is in
        range and sight of the connectivity point or of a node before it; every robot is in
        range and sight of a node or of a robot so connected.
        """
        X = self._X if X_GM is None else X_GM
        if not chain:
            return False
        r = self.sensing.sensing_range
        if connectivity_point == HOME_BASE_ID:
            p_L = X[HOME, :2]
        else:
            p_L = self._world.p_GL[self._world.landmark_index(connectivity_point)]
        nodes = np.array([c for c in chain if self._alive[c]], dtype=int)
        if len(nodes) != len(chain):
            return False
        P = X[nodes, :2]
        ok = np.zeros(len(nodes), dtype=bool)
        d0 = np.hypot(*(P - p_L).T) <= r
        vis0 = self._region.line_of_sight(np.broadcast_to(p_L, P.shape), P)
        ok |= d0 & vis0
        if not ok[0]:
            return False
        for j in range(1, len(nodes)):
            if ok[j]:
                continue
            prev = np.flatnonzero(ok[:j])
            if len(prev) == 0:
                return False
            near = np.hypot(*(P[prev] - P[j]).T) <= r
            if near.any():
                cand = prev[near]
                vis = self._region.line_of_sight(P[cand], np.broadcast_to(P[j], (len(cand), 2)))
                ok[j] = bool(vis.any())
            if not ok[j]:
                return False
        robots = self._roster.robots[self._alive[self._roster.robots]]
        return self._reachable(P, X[robots, :2])

    # --- internals ------------------------------------------------------------------------
    def _reachable(self, P_src: FloatArray, P_dst: FloatArray) -> bool:
        """Whether every point of ``P_dst`` is linked to ``P_src`` through ``P_dst``."""
        if len(P_dst) == 0:
            return True
        r = self.sensing.sensing_range
        allp = np.vstack([P_src, P_dst])
        n_src = len(P_src)
        tree = cKDTree(allp)
        pairs = tree.query_pairs(r, output_type="ndarray")
        if len(pairs) == 0:
            return False
        vis = self._region.line_of_sight(allp[pairs[:, 0]], allp[pairs[:, 1]])
        pairs = pairs[vis]
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        n = len(allp)
        g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        # Merge all sources into one component by linking them to source 0.
        src = np.arange(1, n_src)
        g = g + coo_matrix((np.ones(len(src)), (np.zeros(len(src), int), src)), shape=(n, n))
        _, labels = connected_components(g, directed=False)
        return bool(np.all(labels[n_src:] == labels[0]))

    def _guards_fired(self, commands: Commands, active: NDArray[np.bool_]) -> NDArray[np.bool_]:
        fired = np.zeros(len(active), dtype=bool)
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            return fired
        who = commands.members[idx]
        ref = commands.guard_member[idx]  # type: ignore[index]
        thr = commands.guard_distance[idx]  # type: ignore[index]
        d_true = np.hypot(*(self._X[who, :2] - self._X[ref, :2]).T)
        d_meas, _ = self.sensing.sample(self._X[who], self._X[ref, :2], rng=self._guard_rng)
        seen = (d_true <= self.sensing.sensing_range) & self._alive[ref]
        seen &= self._region.line_of_sight(self._X[who, :2], self._X[ref, :2])
        fired[idx] = (d_meas >= thr) | ~seen
        return fired

    def _record_sample(self, commands: Commands) -> None:
        if commands.connectivity_point is not None and commands.chain:
            ok = self.chain_holds(commands.chain, commands.connectivity_point)
            self.log.connectivity.append(
                ConnectivitySample(
                    commands.stage, commands.configuration, commands.connectivity_point, ok
                )
            )
        if self._record:
            self.log.frames.append((commands.stage, commands.configuration, self._X.copy()))

    def _obstacles_hit(self, a: FloatArray, b: FloatArray) -> set[int]:
        hit = set()
        for j, o in enumerate(self._world.obstacles):
            if not Region([o.vertices]).line_of_sight(a[None], b[None])[0]:
                hit.add(j)
        return hit

    def _links_cut(self, commands: Commands) -> set[int]:
        """Unknown obstacles that cut a tether link within range (they become perceived)."""
        if not commands.chain or commands.connectivity_point is None:
            return set()
        unknown = [j for j, o in enumerate(self._world.obstacles) if j not in self._revealed]
        if not unknown:
            return set()
        cp = commands.connectivity_point
        p_L = (
            self._X[HOME, :2]
            if cp == HOME_BASE_ID
            else self._world.p_GL[self._world.landmark_index(cp)]
        )
        pts = [p_L] + [self._X[c, :2] for c in commands.chain]
        cut: set[int] = set()
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            if np.hypot(*(b - a)) > 1.5 * self.sensing.sensing_range:
                continue
            for j in unknown:
                if not Region([self._world.obstacles[j].vertices]).line_of_sight(a[None], b[None])[0]:
                    cut.add(j)
        return cut
