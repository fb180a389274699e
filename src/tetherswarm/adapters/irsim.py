"""IR-SIM backend: the swarm-sensor team as IR-SIM differential-drive robots.

:class:`IrSimSwarm` is a :class:`~tetherswarm.interface.swarm_io.SwarmIO` with the constructor
and public surface of :class:`~tetherswarm.simulation.SimulatedSwarm`, but the truth lives in
an IR-SIM environment (PyPI ``ir-sim``, the ``irsim`` extra) built from our
:class:`~tetherswarm.world.World`:

- every team member (the home-base static sensor, the swarm robots, the mobile sensors) is an
  IR-SIM ``diff`` robot, a disc of radius :data:`ROBOT_RADIUS`; members do not collide with
  each other (they are ``unobstructed``), as in our model;
- every obstacle, known or not, is an IR-SIM polygon obstacle; landmarks are drawn as
  unobstructed markers;
- a command ``(turn, distance)`` becomes a velocity sequence: turn in place at
  :data:`ANGULAR_SPEED`, then drive straight at :data:`LINEAR_SPEED` (the last step of each
  leg is shortened to end on the commanded value). All commanded members are stepped together
  through ``env.step``; IR-SIM integrates its own kinematics and draws its own velocity noise
  (its ``diff`` noise option, calibrated by :func:`irsim_noise_alpha`);
- guarded moves are checked after every step with a noisy measured distance
  (:meth:`SensingModel.sample`) and the member is stopped; obstacle contact is IR-SIM's own
  collision flag (disc against polygon), after which the member is put back where it was
  before the step and stopped;
- measurements, the chain condition and the log are those of
  :class:`~tetherswarm.simulation.SimulatedSwarm` (both hold a
  :class:`~tetherswarm.simulation.TeamTruth` and hand on to it through
  :class:`~tetherswarm.simulation.HoldsTeamTruth`), evaluated on the poses read back from
  IR-SIM after every step: range and line of sight against the true obstacles through
  ``World.region(known_only=False)``, because IR-SIM's field-of-view check ignores occlusion.

IR-SIM works in metres, we in millimetres: values are converted where they cross into or out
of IR-SIM and nowhere else. ir-sim is imported lazily, on first construction, with its start-up
output swallowed and the matplotlib backend it switches restored (:func:`import_irsim`).
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tetherswarm.errors import TetherswarmError
from tetherswarm.interface.swarm_io import HOME, Commands, Executed, Roster
from tetherswarm.models.motion import MotionModel, MotionNoise
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import HoldsTeamTruth
from tetherswarm.world import World

FloatArray = NDArray[np.float64]

#: Millimetres per metre: the unit change at the IR-SIM boundary.
MM_PER_M = 1000.0
#: Forward speed of the straight leg [mm/s].
LINEAR_SPEED = 100.0
#: Turning rate of the turn in place [rad/s].
ANGULAR_SPEED = np.pi
#: Radius of a member's disc in IR-SIM [mm]; within the planner's default clearance (10 mm).
ROBOT_RADIUS = 5.0
#: Straight leg [mm] and turn [rad] at which IR-SIM's noise matches our motion model.
NOISE_REFERENCE_DISTANCE = 250.0
NOISE_REFERENCE_TURN = np.pi / 2


class IrSimUnavailable(TetherswarmError, ImportError):
    """The ``irsim`` backend was requested but ir-sim is not installed."""


def import_irsim() -> ModuleType:
    """Import ir-sim without its side effects on the caller.

    Importing ir-sim prints its backend probing to stdout and switches the matplotlib
    backend; the output is swallowed and the backend in use before is restored. (A backend
    switch closes open pyplot figures; import ir-sim before opening any.)

    Raises
    ------
    IrSimUnavailable
        ir-sim is not installed.
    """
    import matplotlib

    backend = matplotlib.get_backend()
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            import irsim
    except ImportError as exc:
        raise IrSimUnavailable(
            "backend 'irsim' needs the ir-sim package: pip install 'tetherswarm[irsim]'"
        ) from exc
    if matplotlib.get_backend() != backend:
        matplotlib.use(backend)
    return irsim


def irsim_noise_alpha(
    noise: MotionNoise,
    *,
    step_time: float,
    linear_speed: float = LINEAR_SPEED,
    angular_speed: float = ANGULAR_SPEED,
    reference_distance: float = NOISE_REFERENCE_DISTANCE,
    reference_turn: float = NOISE_REFERENCE_TURN,
) -> tuple[float, float, float, float]:
    """IR-SIM ``diff`` noise parameters ``alpha`` equivalent to ``noise`` at reference commands.

    IR-SIM perturbs the commanded ``(v [m/s], w [rad/s])`` of every step by independent
    normal errors with standard deviations ``sqrt(a0 v^2 + a1 w^2)`` and
    ``sqrt(a2 v^2 + a3 w^2)``. Over a straight leg of ``d`` [m] stepped every ``dt`` [s] the
    along-track variance is therefore ``a0 v dt d`` and the heading variance ``a2 v dt d``;
    over a turn of ``|theta|`` the heading variance is ``a3 w dt |theta|``. The errors grow like
    a random walk, not proportionally to the command as in :class:`MotionNoise`, so they are
    matched at one reference command: the variances equal ``(k_dist d_ref)^2``,
    ``(k_drift d_ref)^2`` and ``(k_turn |theta_ref| + sigma_turn0)^2``. ``a1 = 0``: a member
    turning in place does not translate, as in our model.

    Parameters
    ----------
    noise : MotionNoise
    step_time : float
        IR-SIM step time ``dt`` [s].
    linear_speed, angular_speed : float
        Speeds of the straight leg [mm/s] and of the turn [rad/s].
    reference_distance, reference_turn : float
        The reference command [mm], [rad].

    Returns
    -------
    tuple of 4 float
        ``(a0, a1, a2, a3)`` in IR-SIM's units.

    >>> irsim_noise_alpha(MotionNoise.noiseless(), step_time=0.02)
    (0.0, 0.0, 0.0, 0.0)
    >>> a = irsim_noise_alpha(MotionNoise(0, 0, 0.05, 0), step_time=0.02)
    >>> round(a[0] * 0.1 * 0.02 * 0.25, 8) == round((0.05 * 0.25) ** 2, 8)
    True
    """
    v = linear_speed / MM_PER_M
    d = reference_distance / MM_PER_M
    k_drift = noise.k_drift * MM_PER_M  # [rad/m]
    a0 = noise.k_dist**2 * d / (v * step_time)
    a2 = k_drift**2 * d / (v * step_time)
    sigma_turn = noise.k_turn * abs(reference_turn) + noise.sigma_turn0
    a3 = sigma_turn**2 / (angular_speed * step_time * abs(reference_turn))
    return (float(a0), 0.0, float(a2), float(a3))


class IrSimSwarm(HoldsTeamTruth):
    """A swarm-sensor team simulated by IR-SIM; the constructor and surface of ``SimulatedSwarm``.

    Parameters
    ----------
    world : World
        The true world, unknown obstacles included.
    roster : Roster
        Member numbering; member ``k`` is IR-SIM robot ``k``, named ``roster.name(k)``.
    X_GM : (n_members, 3) array_like
        True initial poses [mm, rad]; row 0 (the home base) must be ``[0, 0, 0]``.
    motion : MotionModel
        Sets IR-SIM's noise through :func:`irsim_noise_alpha`; a noiseless model turns IR-SIM's
        noise off. IR-SIM's kinematics, not this model, move the members.
    sensing : SensingModel
    rng : numpy.random.Generator
        Source of all randomness: IR-SIM's generator is seeded from the motion stream; sensing
        and guard readings get their own child streams.
    samples_per_command : int
        Instants per move at which the motion is sampled (frames, the watchers of
        :meth:`~tetherswarm.simulation.TeamTruth.watch`).
    guard_step : float
        Distance driven per IR-SIM step at :data:`LINEAR_SPEED` [mm]: the odometer
        resolution of guarded moves. It sets IR-SIM's step time ``guard_step / LINEAR_SPEED``.
    record_frames : bool
        Keep the true poses at every sample (for animations).

    Raises
    ------
    IrSimUnavailable
        ir-sim is not installed.
    """

    #: Called by the command line before any work: a missing ``irsim`` extra is reported
    #: at once (a backend may define ``preflight`` to check what it needs).
    preflight = staticmethod(import_irsim)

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
        # IR-SIM's poses are copied into the core's array (_read_states).
        self._guard_step = self._truth.guard_step
        if not self._guard_step > 0.0:
            raise ValueError(f"guard_step: must be > 0, got {guard_step}")
        self.step_time = self._guard_step / LINEAR_SPEED
        self.alpha = irsim_noise_alpha(motion.noise, step_time=self.step_time)
        seed = int(self._truth.motion_rng.integers(2**63))
        self.env: Any = _make_env(
            import_irsim(), world, roster, self._X, alpha=self.alpha, step_time=self.step_time,
            seed=seed,
        )  # fmt: skip
        self._robots = list(self.env.robot_list)
        for robot in self._robots:  # parked: only the members a command moves are stepped
            robot.stop_flag = True
        self._obstacle_index = {f"O{j}": j for j in range(len(world.obstacles))}
        self._read_states()

    # --- SwarmIO (roster and sense: HoldsTeamTruth) ------------------------------------------
    def execute(self, commands: Commands) -> Executed:
        """Step IR-SIM through ``commands`` (all members together); see :class:`SwarmIO`."""
        m = commands.members
        if np.any(m == HOME):
            raise ValueError("Commands: the home-base sensor (member 0) cannot move")
        k = len(m)
        failed = ~self._alive[m]
        turn = np.where(failed, 0.0, commands.turn)
        target = np.where(failed, 0.0, commands.distance)
        dt = self.step_time
        w_step = ANGULAR_SPEED * dt  # [rad] per full step
        v_step = LINEAR_SPEED * dt  # [mm] per full step
        n_turn = np.ceil(np.abs(turn) / w_step - 1e-9).astype(int)
        n_total = n_turn + np.ceil(target / v_step - 1e-9).astype(int)
        n_steps = int(n_total.max(initial=0))

        guarded = (commands.guard_member >= 0) & ~failed  # type: ignore[operator]
        start_contact = np.array([self._robots[j].collision for j in m], dtype=bool)
        turned = np.zeros(k)  # odometry of the turn [rad]
        odometer = np.zeros(k)  # odometry of the straight leg [mm]
        stopped = np.zeros(k, dtype=bool)
        fired = np.zeros(k, dtype=bool)
        contact = np.zeros(k, dtype=bool)
        revealed_idx: set[int] = set()
        sample_every = max(1, n_steps // self._truth.samples)
        ids = m.tolist()
        for step in range(n_steps):
            moving = ~stopped & (step < n_total)
            turning = moving & (step < n_turn)
            driving = moving & ~turning
            w = np.where(turning, np.clip(np.abs(turn) - turned, 0.0, w_step) / dt, 0.0)
            w *= np.sign(turn)
            v = np.where(driving, np.clip(target - odometer, 0.0, v_step) / dt, 0.0)
            before = self._X[m].copy()
            actions = np.stack([v / MM_PER_M, w], axis=1).reshape(k, 2, 1)
            for j, park in zip(ids, ~moving, strict=True):
                self._robots[j].stop_flag = bool(park)  # IR-SIM skips stopped robots' steps
            self.env.step(list(actions), action_id=ids)
            turned += np.abs(w) * dt
            odometer += v * dt
            self._read_states()

            hit = np.array([self._robots[j].collision for j in m], dtype=bool)
            hit &= driving & ~start_contact
            if hit.any():
                for i in np.flatnonzero(hit):
                    robot = self._robots[m[i]]
                    touched = {
                        self._obstacle_index[o.name]
                        for o in robot.collision_obj
                        if o.name in self._obstacle_index
                    }
                    revealed_idx |= touched
                    self._truth.record_contact(int(m[i]), touched)
                    robot.set_state(_to_irsim_state(before[i]))
                    odometer[i] -= v[i] * dt
                self.env.refresh()  # IR-SIM's collision flags for the restored poses
                self._read_states()
                contact |= hit
                stopped |= hit
            if guarded.any():
                newly = self._truth.guards_fired(commands, guarded & moving & ~stopped)
                fired |= newly
                stopped |= newly
            last = step + 1 == n_steps or not (~stopped & (step + 1 < n_total)).any()
            if (step + 1) % sample_every == 0 or last:
                self._truth.sample()
            if last:
                break
        if n_steps == 0:
            self._truth.sample()
        for j in ids:
            self._robots[j].stop_flag = True
        for robot in self._robots:  # IR-SIM keeps every state; only the last one is needed
            del robot.trajectory[:-1]

        revealed_idx |= self._truth.links_cut()
        revealed = self._truth.reveal(revealed_idx)
        return Executed(
            members=m.copy(),
            turn=np.sign(turn) * turned,
            distance=odometer,
            guarded=fired,
            contact=contact,
            revealed=revealed,
            failed=failed,
        )

    # --- faults and truth (experiment layer only): HoldsTeamTruth, and ---------------------
    def displace_member(self, member: int, delta: NDArray[np.float64]) -> None:
        """Move a member's true position by ``delta (2,)`` [mm] in IR-SIM without it knowing.

        As :meth:`TeamTruth.displace_member` (same checks), applied to IR-SIM's state.
        """
        super().displace_member(member, delta)
        self._robots[member].set_state(_to_irsim_state(self._X[member]))
        self.env.refresh()  # IR-SIM's collision flags for the new pose
        self._read_states()

    # --- internals ------------------------------------------------------------------------
    def _read_states(self) -> None:
        """Copy IR-SIM's robot states into the core's poses (what sensing and the log read)."""
        S = np.hstack([r.state[:3] for r in self._robots]).T
        self._X[:, :2] = S[:, :2] * MM_PER_M
        self._X[:, 2] = S[:, 2]


def _to_irsim_state(X: FloatArray) -> list[float]:
    """Convert a pose ``[x mm, y mm, theta rad]`` to an IR-SIM state ``[x m, y m, theta rad]``."""
    return [float(X[0]) / MM_PER_M, float(X[1]) / MM_PER_M, float(X[2])]


def irsim_world_config(
    world: World,
    roster: Roster,
    X_GM: FloatArray,
    *,
    alpha: tuple[float, float, float, float],
    step_time: float,
) -> dict[str, Any]:
    """Build the IR-SIM YAML configuration (a dict, in metres) of a world and a team.

    Parameters
    ----------
    world : World
    roster : Roster
    X_GM : (n_members, 3) ndarray
        Initial poses [mm, rad].
    alpha : tuple of 4 float
        IR-SIM ``diff`` noise parameters; all zero turns the noise off.
    step_time : float
        [s].
    """
    xmin, ymin, xmax, ymax = (b / MM_PER_M for b in world.bounds)
    noisy = any(a > 0.0 for a in alpha)
    v_max = 2.0 * LINEAR_SPEED / MM_PER_M  # headroom: IR-SIM clips commands, not its noise
    w_max = 2.0 * ANGULAR_SPEED
    robots = [
        {
            "name": roster.name(j),
            "kinematics": {"name": "diff", "noise": noisy, "alpha": list(alpha)},
            "shape": {"name": "circle", "radius": ROBOT_RADIUS / MM_PER_M},
            "state": _to_irsim_state(np.asarray(X_GM[j], dtype=float)),
            "vel_min": [-v_max, -w_max],
            "vel_max": [v_max, w_max],
            "unobstructed": True,
        }
        for j in range(roster.n_members)
    ]
    obstacles: list[dict[str, Any]] = [
        {
            "name": f"O{j}",
            "shape": {
                "name": "polygon",
                "vertices": (np.asarray(o.vertices, dtype=float) / MM_PER_M).tolist(),
            },
            "state": [0.0, 0.0, 0.0],
        }
        for j, o in enumerate(world.obstacles)
    ]
    obstacles += [
        {
            "name": lm.id,
            "shape": {"name": "circle", "radius": ROBOT_RADIUS / MM_PER_M},
            "state": _to_irsim_state(np.array([*lm.p_GL, 0.0], dtype=float)),
            "unobstructed": True,
        }
        for lm in world.landmarks
    ]
    return {
        "world": {
            "width": xmax - xmin,
            "height": ymax - ymin,
            "offset": [xmin, ymin],
            "step_time": float(step_time),
            "collision_mode": "unobstructed",  # we stop members at contact ourselves
            "control_mode": "auto",
        },
        "robot": robots,
        "obstacle": obstacles or None,
    }


def _make_env(
    irsim: ModuleType,
    world: World,
    roster: Roster,
    X_GM: FloatArray,
    *,
    alpha: tuple[float, float, float, float],
    step_time: float,
    seed: int,
) -> Any:
    """Create a headless IR-SIM environment from a generated, temporary world file."""
    import yaml

    config = irsim_world_config(world, roster, X_GM, alpha=alpha, step_time=step_time)
    with tempfile.TemporaryDirectory(prefix="tetherswarm-irsim-") as tmp:
        path = os.path.join(tmp, "world.yaml")
        with open(path, "w", encoding="utf-8") as f:
            yaml.safe_dump(config, f)
        env = irsim.make(path, headless=True, seed=seed, log_level="ERROR")
    names = [r.name for r in env.robot_list]
    if names != [roster.name(j) for j in range(roster.n_members)] or any(
        r.id != j for j, r in enumerate(env.robot_list)
    ):
        raise RuntimeError(f"IR-SIM numbered the members unexpectedly: {names}")
    return env
