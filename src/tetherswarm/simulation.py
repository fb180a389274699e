"""The simulator: the only holder of the truth. Implements :class:`SwarmIO`.

``SimulatedSwarm`` keeps the true poses of the home-base static sensor, the swarm robots and
the mobile sensors; executes turn-then-straight commands with the noise of
:class:`~tetherswarm.models.motion.MotionModel`, sampled in time (guards, obstacle contact and
the tether's chain condition are checked along the motion); and generates the measurements
that exist. Only the experiment layer may call the ``truth_*`` accessors, to score a run.

What the controller says about its commands (stage, configuration, the chain it keeps) never
reaches the simulator through them: the experiment layer labels the log (:meth:`TeamTruth.label`)
and samples the chain condition itself at the instants the simulator offers
(:meth:`TeamTruth.watch`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from tetherswarm.geometry.regions import Region
from tetherswarm.interface.swarm_io import HOME, Commands, Executed, Measurements, Roster
from tetherswarm.models.motion import TURN_FRACTION, MotionModel
from tetherswarm.models.sensing import SensingModel
from tetherswarm.world import HOME_BASE_ID, World

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ContactRecord:
    """A member stopped at an obstacle: which, during which move, and the obstacles touched.

    ``stage`` and ``configuration`` are the log's label at the time (:meth:`TeamTruth.label`;
    ``""`` and ``-1`` if nobody labelled it). ``obstacles`` index ``world.obstacles`` of the
    true world (known or not in the scenario).
    """

    stage: str
    configuration: int
    member: int
    obstacles: tuple[int, ...]


@dataclass
class SimulationLog:
    """What the simulator recorded; read by the experiment layer only.

    ``frames`` are ``(stage, configuration, X_GM)`` with the label of the time
    (:meth:`TeamTruth.label`).
    """

    frames: list[tuple[str, int, FloatArray]] = field(default_factory=list)
    contacts: list[ContactRecord] = field(default_factory=list)


class TeamTruth:
    """The truth-keeping core every backend holds: true poses, liveness, sensing, the log.

    A backend (:class:`SimulatedSwarm`, the IR-SIM adapter) owns one and moves the members
    itself, writing the true poses into :attr:`X`; this core generates the measurements
    that exist, evaluates the chain condition, fires guards, records the log and decides
    which obstacles become perceived, all from those poses.

    Parameters
    ----------
    world : World
        The true world, unknown obstacles included.
    roster : Roster
    X_GM : (n_members, 3) array_like
        True initial poses; row 0 (the home base) must be ``[0, 0, 0]``.
    sensing : SensingModel
    rng : numpy.random.Generator
        Spawns three independent streams: :attr:`motion_rng` (for the backend's motion),
        sensing and guard readings.
    samples_per_command, guard_step, record_frames
        As in :class:`SimulatedSwarm`.
    """

    def __init__(
        self,
        world: World,
        roster: Roster,
        X_GM: FloatArray,
        *,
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
        self.world = world
        self.roster = roster
        self.X = X
        self.alive = np.ones(roster.n_members, dtype=bool)
        self.sensing = sensing
        self.motion_rng, self._sense_rng, self._guard_rng = rng.spawn(3)
        self.region: Region = world.region(known_only=False)
        self.obstacle_regions = [Region([o.vertices]) for o in world.obstacles]
        self.revealed: set[int] = {k for k, o in enumerate(world.obstacles) if o.known}
        self.samples = int(samples_per_command)
        self.guard_step = float(guard_step)
        self.record_frames = record_frames
        self.log = SimulationLog()
        self._stage, self._configuration = "", -1
        self._watchers: list[Callable[[], None]] = []
        if record_frames:
            self.log.frames.append(("start", 0, X.copy()))

    def reveal(self, obstacles: set[int]) -> tuple[FloatArray, ...]:
        """Mark ``obstacles`` perceived; return the vertices of those not perceived before."""
        new = sorted(obstacles - self.revealed)
        self.revealed |= set(new)
        return tuple(np.asarray(self.world.obstacles[j].vertices, float) for j in new)

    def sense(self) -> Measurements:
        """Every reading that exists now (in range, in sight, not dropped); see :class:`SwarmIO`."""
        s = self.sensing
        alive = np.flatnonzero(self.alive)
        P = self.X[alive, :2]
        tree = cKDTree(P)
        pairs = tree.query_pairs(s.sensing_range, output_type="ndarray")
        if len(pairs):
            vis = self.region.line_of_sight(P[pairs[:, 0]], P[pairs[:, 1]])
            pairs = pairs[vis]
        obs = alive[np.concatenate([pairs[:, 0], pairs[:, 1]])] if len(pairs) else np.zeros(0, int)
        tgt = alive[np.concatenate([pairs[:, 1], pairs[:, 0]])] if len(pairs) else np.zeros(0, int)
        if s.dropout > 0.0 and len(obs):
            keep = self._sense_rng.random(len(obs)) >= s.dropout
            obs, tgt = obs[keep], tgt[keep]
        d, b = s.sample(self.X[obs], self.X[tgt, :2], rng=self._sense_rng)
        lo, li = [], []
        for j, lm in enumerate(self.world.landmarks):
            near = np.asarray(tree.query_ball_point(lm.p_GL, s.sensing_range), dtype=int)
            if len(near):
                vis = self.region.line_of_sight(P[near], np.broadcast_to(lm.p_GL, (len(near), 2)))
                near = near[vis]
            lo.append(alive[near])
            li.append(np.full(len(near), j))
        lm_obs = np.concatenate(lo) if lo else np.zeros(0, int)
        lm_idx = np.concatenate(li) if li else np.zeros(0, int)
        if s.dropout > 0.0 and len(lm_obs):
            keep = self._sense_rng.random(len(lm_obs)) >= s.dropout
            lm_obs, lm_idx = lm_obs[keep], lm_idx[keep]
        scale = (
            np.array([lm.variance_scale for lm in self.world.landmarks])[lm_idx]
            if len(lm_idx)
            else np.ones(0)
        )
        p_L = self.world.p_GL[lm_idx] if len(lm_idx) else np.zeros((0, 2))
        ld, lb = s.sample(self.X[lm_obs], p_L, rng=self._sense_rng, variance_scale=scale)
        return Measurements.from_arrays(obs, tgt, d, b, lm_obs, lm_idx, ld, lb)

    # --- faults ----------------------------------------------------------------------------
    def fail_member(self, member: int) -> None:
        """Make a member stop responding: it neither moves, senses, nor is sensed."""
        if member == HOME:
            raise ValueError("the home-base sensor cannot fail")
        self.alive[member] = False

    def displace_member(self, member: int, delta: NDArray[np.float64]) -> None:
        """Move a member's true position by ``delta (2,)`` [mm] without it knowing.

        Fault injection for the experiment layer (a wheel slip, a push: see
        :class:`tetherswarm.experiments.injectors.SwitchFailure`); its odometry reports nothing.

        Raises
        ------
        ValueError
            For the home base, or if the new position lies inside an obstacle.
        """
        if member == HOME:
            raise ValueError("the home-base sensor cannot be displaced")
        p = self.X[member, :2] + np.asarray(delta, dtype=float).reshape(2)
        if self.region.contains_interior(p[None])[0]:
            raise ValueError(f"displace_member: {p.tolist()} lies inside an obstacle")
        self.X[member, :2] = p

    # --- truth (experiment layer only) ------------------------------------------------------
    def truth_X_GM(self) -> FloatArray:
        """Return the true poses of all members ``(n_members, 3)``: for scoring, not control."""
        return self.X.copy()

    def truth_alive(self) -> NDArray[np.bool_]:
        """Which members still respond."""
        return self.alive.copy()

    def chain_holds(
        self, chain: tuple[int, ...], connectivity_point: str, X_GM: FloatArray | None = None
    ) -> bool:
        """Check the chain condition of IV.A.1.ii at the current (or given) true poses.

        The first node is in range and sight of the connectivity point; every other node is in
        range and sight of the connectivity point or of a node before it; every robot is in
        range and sight of a node or of a robot so connected.
        """
        X = self.X if X_GM is None else X_GM
        if not chain:
            return False
        r = self.sensing.sensing_range
        if connectivity_point == HOME_BASE_ID:
            p_L = X[HOME, :2]
        else:
            p_L = self.world.p_GL[self.world.landmark_index(connectivity_point)]
        nodes = np.array([c for c in chain if self.alive[c]], dtype=int)
        if len(nodes) != len(chain):
            return False
        P = X[nodes, :2]
        # Links to the connectivity point: in range, then in sight.
        ok = np.hypot(*(P - p_L).T) <= r
        if ok.any() and not self.region.is_empty:
            idx = np.flatnonzero(ok)
            ok[idx] = self.region.line_of_sight(np.broadcast_to(p_L, (len(idx), 2)), P[idx])
        if not ok[0]:
            return False
        if not ok.all():
            # Every other node needs a link to an earlier node. Checked in node order, the
            # first node that has none ends the check, so all earlier nodes are linked: a
            # node passes iff it has a link to any earlier node.
            delta = P[:, None, :] - P[None, :, :]
            near = np.hypot(delta[..., 0], delta[..., 1]) <= r  # near[i, j]: P[i] - P[j]
            i, j = np.nonzero(np.triu(near, 1) & ~ok[None, :])  # i < j, j not linked yet
            if len(i) and not self.region.is_empty:
                vis = self.region.line_of_sight(P[i], P[j])
                i, j = i[vis], j[vis]
            ok[j] = True
            if not ok.all():
                return False
        robots = self.roster.robots[self.alive[self.roster.robots]]
        return self._reachable(P, X[robots, :2])

    # --- internals ------------------------------------------------------------------------
    def _reachable(self, P_src: FloatArray, P_dst: FloatArray) -> bool:
        """Whether every point of ``P_dst`` is linked to ``P_src`` through ``P_dst``.

        Breadth-first from the sources. Each round links the points not reached yet to the
        points reached in the previous round, testing sight first only to their few nearest
        such points and to the others only if all of those are blocked, so a dense swarm
        costs a few sight tests per robot rather than one per pair. Exact.
        """
        if len(P_dst) == 0:
            return True
        r = self.sensing.sensing_range
        if len(P_src) + len(P_dst) <= self._DENSE_REACH:
            return self._reachable_dense(np.asarray(P_src, dtype=float), P_dst, r)
        few = 4
        reached = np.zeros(len(P_dst), dtype=bool)
        frontier = np.asarray(P_src, dtype=float)
        while len(frontier) and not reached.all():
            open_idx = np.flatnonzero(~reached)
            tree = cKDTree(frontier)
            k = min(few, len(frontier))
            dist, near = tree.query(P_dst[open_idx], k=[*range(1, k + 1)], distance_upper_bound=r)
            cand = np.isfinite(dist)
            rows, cols = np.nonzero(cand)
            vis = np.zeros(cand.shape, dtype=bool)
            vis[rows, cols] = self.region.line_of_sight(
                frontier[near[rows, cols]], P_dst[open_idx[rows]]
            )
            new = np.asarray(vis.any(axis=1), dtype=bool)
            # Points whose few nearest candidates are all blocked but may have more in range.
            more = ~new & cand[:, -1] & (len(frontier) > k)
            if more.any():
                rest = open_idx[more]
                pairs = tree.sparse_distance_matrix(cKDTree(P_dst[rest]), r, output_type="ndarray")
                if len(pairs):
                    ok = self.region.line_of_sight(frontier[pairs["i"]], P_dst[rest[pairs["j"]]])
                    new[np.flatnonzero(more)[np.unique(pairs["j"][ok])]] = True
            if not new.any():
                break
            reached[open_idx[new]] = True
            frontier = P_dst[open_idx[new]]
        return bool(reached.all())

    #: Teams up to this size (nodes + robots) are searched over all pairs in one go.
    _DENSE_REACH = 64

    def _reachable_dense(self, P_src: FloatArray, P_dst: FloatArray, r: float) -> bool:
        """:meth:`_reachable` for small teams: the pairs in range at once, sight per round."""
        d_sd = P_src[:, None, :] - P_dst[None, :, :]
        d_dd = P_dst[:, None, :] - P_dst[None, :, :]
        near_sd = np.hypot(d_sd[..., 0], d_sd[..., 1]) <= r
        near_dd = np.hypot(d_dd[..., 0], d_dd[..., 1]) <= r
        sight = not self.region.is_empty
        reached = np.zeros(len(P_dst), dtype=bool)
        frontier, near = P_src, near_sd
        while True:
            f, u = np.nonzero(near & ~reached[None, :])
            if sight and len(f):
                vis = self.region.line_of_sight(frontier[f], P_dst[u])
                u = u[vis]
            new = np.unique(u)
            if len(new) == 0:
                break
            reached[new] = True
            if reached.all():
                break
            frontier, near = P_dst[new], near_dd[new]
        return bool(reached.all())

    def guards_fired(self, commands: Commands, active: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """Which of the ``active`` commanded members' guards fire at the current poses."""
        fired = np.zeros(len(active), dtype=bool)
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            return fired
        who = commands.members[idx]
        ref = commands.guard_member[idx]  # type: ignore[index]
        thr = commands.guard_distance[idx]  # type: ignore[index]
        p_who, p_ref = self.X[who, :2], self.X[ref, :2]
        delta = p_who - p_ref
        d_true = np.hypot(delta[:, 0], delta[:, 1])
        # The same draws (and values) as sensing.sample(X[who], X[ref]) would give.
        d_meas = self.sensing.sample_distance(d_true, rng=self._guard_rng)
        seen = (d_true <= self.sensing.sensing_range) & self.alive[ref]
        if not self.region.is_empty:
            seen &= self.region.line_of_sight(p_who, p_ref)
        fired[idx] = (d_meas >= thr) | ~seen
        return fired

    # --- the log's labels and sample instants (experiment layer) ---------------------------
    def label(self, stage: str, configuration: int) -> None:
        """Label the contacts and frames recorded from now on; changes nothing else."""
        self._stage, self._configuration = str(stage), int(configuration)

    def watch(self, callback: Callable[[], None]) -> None:
        """Call ``callback()`` at every motion sample (see :meth:`sample`)."""
        self._watchers.append(callback)

    @property
    def sampling(self) -> bool:
        """Whether anybody needs the motion samples (frames recorded, or a watcher)."""
        return self.record_frames or bool(self._watchers)

    def sample(self) -> None:
        """One instant of a move: record the frame (if recording) and call the watchers."""
        if self.record_frames:
            self.log.frames.append((self._stage, self._configuration, self.X.copy()))
        for callback in self._watchers:
            callback()

    def record_contact(self, member: int, obstacles: set[int]) -> None:
        """Log that ``member`` stopped at ``obstacles`` (indices into ``world.obstacles``)."""
        self.log.contacts.append(
            ContactRecord(self._stage, self._configuration, int(member), tuple(sorted(obstacles)))
        )

    def obstacles_hit(self, a: FloatArray, b: FloatArray) -> set[int]:
        """Return the obstacles that block the segment from ``a`` to ``b``."""
        return {
            j
            for j, reg in enumerate(self.obstacle_regions)
            if not reg.line_of_sight(a[None], b[None])[0]
        }

    def links_cut(self) -> set[int]:
        """Unknown obstacles that cut a tether link in range; they become perceived.

        Decided from the true state alone, not from the chain a controller declares: a link
        is any pair of a responding mobile sensor and another responding sensor, the home
        base or a landmark within sensing range; an unknown obstacle that blocks its line of
        sight is perceived.
        """
        unknown = [j for j, o in enumerate(self.world.obstacles) if j not in self.revealed]
        if not unknown:
            return set()
        sensors = self.roster.sensors[self.alive[self.roster.sensors]]
        if len(sensors) == 0:
            return set()
        P_S = self.X[sensors, :2]
        P_O = np.vstack([self.X[HOME, :2][None], self.world.p_GL.reshape(-1, 2)])
        r = self.sensing.sensing_range
        tree = cKDTree(P_S)
        pairs = tree.query_pairs(r, output_type="ndarray")
        a, b = P_S[pairs[:, 0]], P_S[pairs[:, 1]]
        near = tree.sparse_distance_matrix(cKDTree(P_O), r, output_type="ndarray")
        a = np.vstack([a, P_S[near["i"]]])
        b = np.vstack([b, P_O[near["j"]]])
        if len(a) == 0:
            return set()
        return {j for j in unknown if not self.obstacle_regions[j].line_of_sight(a, b).all()}


class HoldsTeamTruth:
    """The part of a backend that only hands on to its :class:`TeamTruth` (composition).

    Every backend that holds a ``TeamTruth`` (:class:`SimulatedSwarm`, the IR-SIM adapter)
    moves the members its own way and gets the rest here, written once: the roster and
    :meth:`sense` of :class:`~tetherswarm.interface.swarm_io.SwarmIO`, and the truth side
    of :class:`~tetherswarm.interface.ground_truth.GroundTruth` (true poses, liveness, the
    chain condition, fault hooks, the log, its labels and sample instants). A backend calls
    :meth:`_hold_truth` in its constructor.
    """

    _truth: TeamTruth
    motion: MotionModel
    sensing: SensingModel
    log: SimulationLog

    def _hold_truth(
        self,
        world: World,
        roster: Roster,
        X_GM: FloatArray,
        *,
        motion: MotionModel,
        sensing: SensingModel,
        rng: np.random.Generator,
        samples_per_command: int,
        guard_step: float,
        record_frames: bool,
    ) -> None:
        self._truth = TeamTruth(
            world,
            roster,
            X_GM,
            sensing=sensing,
            rng=rng,
            samples_per_command=samples_per_command,
            guard_step=guard_step,
            record_frames=record_frames,
        )
        self.motion = motion
        self.sensing = sensing
        self.log = self._truth.log
        self._X = self._truth.X  # the core's arrays, moved in place by the backend
        self._alive = self._truth.alive

    # --- SwarmIO -------------------------------------------------------------------------
    @property
    def roster(self) -> Roster:
        """Member numbering."""
        return self._truth.roster

    def sense(self) -> Measurements:
        """Every reading that exists now (in range, in sight, not dropped); see :class:`SwarmIO`."""
        return self._truth.sense()

    # --- faults and truth (experiment layer only): see :class:`TeamTruth` ---------------------
    def fail_member(self, member: int) -> None:
        """Make a member stop responding: it neither moves, senses, nor is sensed."""
        self._truth.fail_member(member)

    def displace_member(self, member: int, delta: NDArray[np.float64]) -> None:
        """Move a member's true position by ``delta (2,)`` [mm] without it knowing."""
        self._truth.displace_member(member, delta)

    def truth_X_GM(self) -> FloatArray:
        """Return the true poses of all members ``(n_members, 3)``: for scoring, not control."""
        return self._truth.truth_X_GM()

    def truth_alive(self) -> NDArray[np.bool_]:
        """Which members still respond."""
        return self._truth.truth_alive()

    def chain_holds(
        self, chain: tuple[int, ...], connectivity_point: str, X_GM: FloatArray | None = None
    ) -> bool:
        """Check the chain condition of IV.A.1.ii at the current (or given) true poses."""
        return self._truth.chain_holds(chain, connectivity_point, X_GM)

    def label(self, stage: str, configuration: int) -> None:
        """Label the contacts and frames recorded from now on (:meth:`TeamTruth.label`)."""
        self._truth.label(stage, configuration)

    def watch(self, callback: Callable[[], None]) -> None:
        """Call ``callback()`` at every motion sample (:meth:`TeamTruth.watch`)."""
        self._truth.watch(callback)


class SimulatedSwarm(HoldsTeamTruth):
    """A simulated swarm-sensor team in a world.

    Moves the members with :class:`~tetherswarm.models.motion.MotionModel`; the truth
    (poses, sensing, chain condition, log, faults) is a :class:`TeamTruth` it holds
    (:class:`HoldsTeamTruth`).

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
        Instants per move at which the motion is sampled (frames, the watchers of
        :meth:`TeamTruth.watch`).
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
        self._hold_truth(world, roster, X_GM, motion=motion, sensing=sensing, rng=rng,
                         samples_per_command=samples_per_command, guard_step=guard_step,
                         record_frames=record_frames)  # fmt: skip

    def execute(self, commands: Commands) -> Executed:
        """Execute ``commands`` simultaneously with motion noise; see :class:`SwarmIO`."""
        m = commands.members
        if np.any(m == HOME):
            raise ValueError("Commands: the home-base sensor (member 0) cannot move")
        k = len(m)
        failed = ~self._alive[m]
        turn = np.where(failed, 0.0, commands.turn)
        target = np.where(failed, 0.0, commands.distance)
        z = self.motion.draw(k, rng=self._truth.motion_rng)
        # A failed member does not move at all (not even by the turn noise of a zero turn).
        z[failed] = 0.0
        X0 = self._X[m].copy()

        # Obstacle contact: how far each member can drive before its true path (an arc)
        # enters an obstacle, and which obstacle it would touch there.
        limit, contact, touched = self._contact_limits(X0, turn, target, z)

        guarded = commands.guard_member >= 0  # type: ignore[operator]
        guarded &= ~failed
        max_d = float(target.max(initial=0.0))
        n_steps = self._truth.samples
        if guarded.any() and max_d > 0.0:
            n_steps = max(
                n_steps, int(np.ceil(max_d / self._truth.guard_step / (1 - TURN_FRACTION)))
            )
        sample_every = max(1, n_steps // self._truth.samples)
        odometer = np.zeros(k)
        stopped = np.zeros(k, dtype=bool)
        fired = np.zeros(k, dtype=bool)
        at = self.motion.trajectory(X0, turn, z)
        any_guard = bool(guarded.any())
        record = self._truth.sampling
        for step in range(1, n_steps + 1):
            tau = step / n_steps
            turn_progress = min(tau / TURN_FRACTION, 1.0)
            lin = max(0.0, (tau - TURN_FRACTION) / (1.0 - TURN_FRACTION))
            want = np.minimum(lin * target, limit)
            odometer = np.where(stopped, odometer, want)
            self._X[m] = at(odometer, turn_progress)
            if any_guard:
                active = guarded & ~stopped
                if active.any():
                    newly = self._truth.guards_fired(commands, active)
                    fired |= newly
                    stopped |= newly
            if record and (step % sample_every == 0 or step == n_steps):
                self._truth.sample()
        executed_distance = np.where(stopped, odometer, np.minimum(target, limit))
        # Contact only if the member reached the obstacle; a guard that fired while it stood
        # there did not stop it. Only obstacles actually touched are perceived.
        contact &= executed_distance >= limit
        fired &= ~contact
        revealed_idx: set[int] = set()
        for j in np.flatnonzero(contact):
            revealed_idx |= touched[j]
            self._truth.record_contact(int(m[j]), touched[j])
        revealed_idx |= self._truth.links_cut()
        revealed = self._truth.reveal(revealed_idx)
        return Executed(
            members=m.copy(),
            turn=turn,
            distance=executed_distance,
            guarded=fired,
            contact=contact,
            revealed=revealed,
            failed=failed,
        )

    # --- internals ------------------------------------------------------------------------
    #: Pieces of the polyline that stands in for a member's arc in the contact test.
    _ARC_PIECES = 16

    def _contact_limits(
        self, X0: FloatArray, turn: FloatArray, target: FloatArray, z: FloatArray
    ) -> tuple[FloatArray, NDArray[np.bool_], list[set[int]]]:
        """Odometer limit of each member before its true path enters an obstacle.

        The straight leg is an arc (heading drift); it is followed as a polyline of
        :attr:`_ARC_PIECES` chords, whose distance from the arc is negligible. Returns the
        limits (the commanded distance if the path is clear, else 1 mm of odometer before
        first contact), whether contact occurs, and the obstacles touched.
        """
        k = len(X0)
        limit = target.astype(float).copy()
        contact = np.zeros(k, dtype=bool)
        touched: list[set[int]] = [set() for _ in range(k)]
        if self._truth.region.is_empty or k == 0:
            return limit, contact, touched
        u = np.linspace(0.0, 1.0, self._ARC_PIECES + 1)
        path = np.stack([self.motion.realise(X0, turn, f * target, z)[:, :2] for f in u])
        a = path[:-1].reshape(-1, 2)
        b = path[1:].reshape(-1, 2)
        frac = self._truth.region.segment_blocked_fraction(a, b).reshape(self._ARC_PIECES, k)
        blocked = frac < 1.0
        contact = np.asarray(blocked.any(axis=0), dtype=bool)
        for j in np.flatnonzero(contact):
            piece = int(np.argmax(blocked[:, j]))
            f_hit = frac[piece, j]
            s_hit = (u[piece] + f_hit * (u[piece + 1] - u[piece])) * target[j]
            lim = max(s_hit - 1.0, 0.0)
            # Guard against a sliver of the arc beyond the chord (grazing contact).
            for _ in range(20):
                p = self.motion.realise(X0[j : j + 1], turn[j : j + 1], [lim], z[j : j + 1])
                if lim == 0.0 or not self._truth.region.contains_interior(p[:, :2])[0]:
                    break
                lim = max(lim - 1.0, 0.0)
            limit[j] = lim
            pa, pb = path[piece, j], path[piece + 1, j]
            probe = pa + min(f_hit + 1e-6, 1.0) * (pb - pa)
            hit = {
                i
                for i, reg in enumerate(self._truth.obstacle_regions)
                if reg.contains_interior(probe[None])[0]
            }
            touched[j] = hit or self._truth.obstacles_hit(pa, pb)
        return limit, contact, touched
