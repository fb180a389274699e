"""Differential-drive motion model: turn toward the goal, then drive straight (paper V).

A command is a pair ``(turn [rad], distance [mm])`` executed from the member's *true* pose.
Its execution is perturbed by three independent errors, each drawn once per command from a
standard normal ``z = (z_turn, z_dist, z_drift)``:

- turn error ``(k_turn * |turn| + sigma_turn0) * z_turn``;
- distance error ``k_dist * s * z_dist`` after ``s`` mm of odometer travel;
- heading drift ``k_drift * s * z_drift`` accumulated uniformly along the straight leg
  (the leg is a circular arc).

Because every error is a fixed multiple of the progress made, a member stopped early (a
guarded move, an obstacle contact) has the errors of the distance it actually drove.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import erf

from tetherswarm.geometry.se2 import wrap_angle

FloatArray = NDArray[np.float64]

#: Fraction of a command's normalised duration spent turning; the rest is the straight leg.
TURN_FRACTION = 0.1

_EPS = float(np.finfo(np.float64).eps)


@dataclass(frozen=True)
class MotionNoise:
    """Motion-noise parameters (their form: the module notes; docs/ARCHITECTURE.md, "Noise values").

    Defaults were calibrated once so that the open-loop baseline of the Table I study matches
    the paper's open-loop swarm-motion performance (p_m 0.659; ``tetherswarm experiment
    calibrate``, the "turn-dominated" shape at scale 3.4; see ``docs/REPRODUCTION.md``).

    Parameters
    ----------
    k_turn : float
        Turn error per radian turned [rad/rad].
    sigma_turn0 : float
        Turn error of any command, even a zero turn [rad].
    k_dist : float
        Distance error per mm driven [mm/mm].
    k_drift : float
        Heading drift per mm driven [rad/mm].
    """

    k_turn: float = 0.17
    sigma_turn0: float = np.deg2rad(3.4)
    k_dist: float = 0.034
    k_drift: float = np.deg2rad(34.0) / 1000.0

    def __post_init__(self) -> None:
        for name in ("k_turn", "sigma_turn0", "k_dist", "k_drift"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"MotionNoise.{name}: must be >= 0, got {getattr(self, name)}")

    @staticmethod
    def noiseless() -> MotionNoise:
        """Return noise parameters that execute every command exactly."""
        return MotionNoise(0.0, 0.0, 0.0, 0.0)


def command_to(X_GM: ArrayLike, p_G_goal: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Turn-then-straight command from poses ``X_GM (n, 3)`` to goals ``p_G_goal (n, 2)``.

    Returns ``(turn, distance)``, each ``(n,)``. A zero-length move gets a zero turn.

    >>> t, d = command_to([[0.0, 0.0, 0.0]], [[0.0, 10.0]])
    >>> round(float(t[0]), 6), float(d[0])
    (1.570796, 10.0)
    """
    X = np.atleast_2d(np.asarray(X_GM, dtype=float))
    g = np.atleast_2d(np.asarray(p_G_goal, dtype=float))
    delta = g - X[:, :2]
    distance = np.hypot(delta[:, 0], delta[:, 1])
    turn = np.where(
        distance > 0.0, wrap_angle(np.arctan2(delta[:, 1], delta[:, 0]) - X[:, 2]), 0.0
    )
    return turn, distance


def _advance(
    X: FloatArray, turn_true: FloatArray, s_true: FloatArray, drift: FloatArray
) -> FloatArray:
    """Pose after turning by ``turn_true`` then driving an arc of length ``s_true``.

    The arc turns by ``drift`` in total; its chord points half-way through the drift.
    """
    heading = X[:, 2] + turn_true
    half = 0.5 * drift
    # chord = s_true * np.sinc(half / pi), with np.sinc's own arithmetic (so bit for bit the
    # same) but without its per-call overhead: this runs at every time sample of a move.
    y = np.pi * (half / np.pi)
    y = np.where(y, y, _EPS)
    chord = s_true * (np.sin(y) / y)
    out = np.empty_like(X)
    out[:, 0] = X[:, 0] + chord * np.cos(heading + half)
    out[:, 1] = X[:, 1] + chord * np.sin(heading + half)
    out[:, 2] = wrap_angle(heading + drift)
    return out


@dataclass(frozen=True)
class MotionModel:
    """The noisy turn-then-straight motion of a member."""

    noise: MotionNoise = MotionNoise()

    def nominal(self, X_GM: ArrayLike, turn: ArrayLike, distance: ArrayLike) -> FloatArray:
        """Noise-free execution: the pose a member believes it reached (dead reckoning).

        >>> MotionModel().nominal([[0.0, 0.0, 0.0]], [np.pi / 2], [5.0]).round(9).tolist()
        [[0.0, 5.0, 1.570796327]]
        """
        X = np.atleast_2d(np.asarray(X_GM, dtype=float))
        t = np.asarray(turn, dtype=float).reshape(-1)
        d = np.asarray(distance, dtype=float).reshape(-1)
        return _advance(X, t, d, np.zeros_like(d))

    def draw(self, n: int, *, rng: np.random.Generator) -> FloatArray:
        """Standard-normal error draws ``(n, 3)`` for ``n`` commands."""
        return rng.standard_normal((n, 3))

    def turn_sigma(self, turn: ArrayLike) -> FloatArray:
        """Return the standard deviation of the turn error of a commanded turn [rad]."""
        return self.noise.k_turn * np.abs(np.asarray(turn, dtype=float)) + self.noise.sigma_turn0

    def realise(
        self,
        X_GM: ArrayLike,
        turn: ArrayLike,
        odometer: ArrayLike,
        z: ArrayLike,
        turn_progress: ArrayLike = 1.0,
    ) -> FloatArray:
        """Return the true pose after part of the turn and ``odometer`` mm of the straight leg.

        Parameters
        ----------
        X_GM : (n, 3) array_like
            True pose at the start of the command.
        turn : (n,) array_like
            Commanded turn [rad].
        odometer : (n,) array_like
            Distance driven so far as the member's odometry counts it [mm].
        z : (n, 3) array_like
            The command's error draws from :meth:`draw`; zeros give the nominal motion.
        turn_progress : float or (n,) array_like
            Fraction of the turn completed, in ``[0, 1]``.
        """
        X = np.atleast_2d(np.asarray(X_GM, dtype=float))
        t = np.asarray(turn, dtype=float).reshape(-1)
        s = np.asarray(odometer, dtype=float).reshape(-1)
        zz = np.atleast_2d(np.asarray(z, dtype=float))
        f = np.broadcast_to(np.asarray(turn_progress, dtype=float), t.shape)
        n = self.noise
        turn_true = f * (t + self.turn_sigma(t) * zz[:, 0])
        s_true = s * (1.0 + n.k_dist * zz[:, 1])
        drift = n.k_drift * s * zz[:, 2]
        return _advance(X, turn_true, np.maximum(s_true, 0.0), drift)

    def trajectory(
        self, X_GM: ArrayLike, turn: ArrayLike, z: ArrayLike
    ) -> Callable[[FloatArray, float], FloatArray]:
        """Return the noisy path of commands as a function of progress (:meth:`realise`).

        ``trajectory(X_GM, turn, z)(odometer, turn_progress)`` equals
        ``realise(X_GM, turn, odometer, z, turn_progress)`` bit for bit; the terms that do not
        depend on the progress are computed once, for simulators that sample a move at many
        instants.

        >>> m = MotionModel()
        >>> X, t, z = np.zeros((1, 3)), np.array([0.3]), np.array([[0.5, -1.0, 2.0]])
        >>> at = m.trajectory(X, t, z)
        >>> bool(np.array_equal(at(np.array([40.0]), 1.0), m.realise(X, t, [40.0], z)))
        True
        """
        X = np.atleast_2d(np.asarray(X_GM, dtype=float))
        t = np.asarray(turn, dtype=float).reshape(-1)
        zz = np.atleast_2d(np.asarray(z, dtype=float))
        n = self.noise
        turn_full = t + self.turn_sigma(t) * zz[:, 0]
        gain = 1.0 + n.k_dist * zz[:, 1]
        z_drift = zz[:, 2]
        k_drift = n.k_drift

        def at(odometer: FloatArray, turn_progress: float = 1.0) -> FloatArray:
            s = np.asarray(odometer, dtype=float).reshape(-1)
            s_true = s * gain
            return _advance(
                X, turn_progress * turn_full, np.maximum(s_true, 0.0), k_drift * s * z_drift
            )

        return at

    def sample(
        self,
        X_GM: ArrayLike,
        turn: ArrayLike,
        distance: ArrayLike,
        *,
        rng: np.random.Generator,
    ) -> FloatArray:
        """Noisy execution of whole commands from true poses ``X_GM (n, 3)``."""
        X = np.atleast_2d(np.asarray(X_GM, dtype=float))
        return self.realise(X, turn, distance, self.draw(len(X), rng=rng))

    def error_moments(
        self, turn: ArrayLike, distance: ArrayLike, heading_var: ArrayLike = 0.0
    ) -> tuple[FloatArray, FloatArray]:
        """Exact mean ``(n, 3)`` and mean square ``(n, 3, 3)`` of the end-pose error.

        The error is that of the true end pose of commands ``(turn, distance)`` about their
        *nominal* end pose (:meth:`nominal`, what a member believes it reached), in the frame
        of the commanded heading: ``(along-track, cross-track, heading)``. The mean square
        is about the nominal pose, not about the true mean: it includes the squared
        along-track bias, since beliefs stay at the nominal pose (docs/ARCHITECTURE.md,
        "Belief of a member").

        The straight leg is an arc, so the displacement is ``s W`` with
        ``W = ∫_0^1 exp(i (ε + β u)) du`` (complex plane, commanded heading along the real
        axis): heading error ``ε`` before the arc (the turn error, plus the start pose's
        heading error of variance ``heading_var`` if any), drift ``β ~ N(0, a)``,
        ``a = (k_drift d)^2``, odometer ``s = d (1 + k_dist z)``, all independent Gaussians.
        With ``v = var ε``, Gaussian characteristic functions (``E cos ε = exp(-v / 2)``,
        ``E cos 2ε = exp(-2 v)``) and the drift integrals ``J_k`` of :func:`arc_integrals`:

        - ``E C = exp(-v/2) J_0(1)`` (``C, S = Re W, Im W``), the mean advance over ``d``
          (< 1: the member falls short of its nominal pose by ``d (1 - E C)`` on average);
        - ``E C^2, E S^2 = (I_1 ± exp(-2 v) I_2) / 2``;
        - along-track ``d^2 ((1 + k^2) E C^2 - 2 E C + 1)``, cross-track
          ``d^2 (1 + k^2) E S^2``, heading ``v + a``, cross-heading
          ``d exp(-v/2) (v J_0(1) + a J_1(1))`` (``E[x sin y] = cov(x, y) exp(-var y / 2)``);
          the along-track error is uncorrelated with the others (symmetry).

        To first order in the noise these are the familiar ``(k d)^2``, ``d^2 (v + a / 4)``,
        ``v + a`` and ``d (v + a / 2)``; the exact form keeps the along-track shortening
        ``d (1 - cos ε)`` that matters for turn errors of tenths of a radian.

        Parameters
        ----------
        turn, distance : (n,) array_like
            Commanded turns [rad] and distances [mm].
        heading_var : float or (n,) array_like
            Variance of the heading error the member already had at the start [rad^2]
            (0: the start pose is known); it adds to the turn error before the straight leg.

        Returns
        -------
        mean : (n, 3) ndarray
            Mean error ``(d (E C - 1), 0, 0)`` [mm, mm, rad].
        mean_square : (n, 3, 3) ndarray
            ``E[e e^T]`` about the nominal end pose [mm^2, mm rad, rad^2].

        >>> mean, ms = MotionModel().error_moments([0.0], [0.0])
        >>> bool(np.allclose(ms[0], np.diag([0.0, 0.0, MotionNoise().sigma_turn0**2])))
        True
        """
        t = np.asarray(turn, dtype=float).reshape(-1)
        return command_error_moments(
            self.turn_sigma(t), distance, self.noise.k_dist, self.noise.k_drift, heading_var
        )

    def covariance(self, turn: ArrayLike, distance: ArrayLike) -> FloatArray:
        """Mean-square error ``(n, 3, 3)`` of the end pose of commands about the nominal pose.

        The exact second moments of :meth:`error_moments` for a start pose known exactly,
        in the frame aligned with the commanded heading ``(along, cross, heading)``; the
        caller rotates it into G (:func:`tetherswarm.estimation.belief.propagate`, which
        also carries the start pose's own error through the command).
        """
        return self.error_moments(turn, distance)[1]


def command_error_moments(
    sigma_turn: ArrayLike,
    distance: ArrayLike,
    k_dist: ArrayLike,
    k_drift: ArrayLike,
    heading_var: ArrayLike = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """:meth:`MotionModel.error_moments` from each command's own noise.

    ``sigma_turn (n,)`` is the turn error's standard deviation of each command [rad];
    ``k_dist``, ``k_drift`` scalars or ``(n,)``. Returns the mean ``(n, 3)`` and the mean
    square ``(n, 3, 3)`` of the end-pose error about the nominal pose, in the frame of the
    commanded heading ``(along, cross, heading)``.
    """
    st = np.asarray(sigma_turn, dtype=float).reshape(-1)
    d = np.broadcast_to(np.asarray(distance, dtype=float).reshape(-1), st.shape)
    # The start pose is exact but for its heading variance; in the commanded frame (h = 0).
    before = ErrorMoments.from_mean_square(np.zeros((len(st), 3, 3)))
    before = dataclasses.replace(
        before, var_heading=np.broadcast_to(np.asarray(heading_var, float), st.shape)
    )
    after = carry_error_moments(before, np.zeros(len(st)), d, st**2, k_dist, k_drift)
    mean = np.zeros((len(st), 3))
    mean[:, 0] = after.mean.real
    ms = after.mean_square()
    ms[:, 0, 0] = np.maximum(ms[:, 0, 0], 0.0)
    ms[:, 1, 1] = np.maximum(ms[:, 1, 1], 0.0)
    return mean, ms



def arc_integrals(var_drift: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Drift integrals ``J_k(c) = ∫_0^c w^k exp(-a w^2 / 2) dw`` for ``k = 0, 1``, ``c = 1, 2``.

    ``exp(-a w^2 / 2)`` is the characteristic function ``E cos(β w)`` of the drift
    ``β ~ N(0, a)`` of a straight leg, ``a = var_drift`` [rad^2]; averaging over the arc
    parameter gives the moments of the arc's displacement (:meth:`MotionModel.error_moments`,
    :func:`tetherswarm.estimation.belief.propagate`). Closed forms:
    ``J_0(c) = sqrt(pi / (2 a)) erf(c sqrt(a / 2))``, ``J_1(c) = (1 - exp(-a c^2 / 2)) / a``
    (``c`` and ``c^2 / 2`` at ``a = 0``).

    Returns
    -------
    J_0(1), J_0(2), J_1(1), J_1(2) : ndarrays shaped like ``var_drift``

    >>> [round(float(x), 12) for x in arc_integrals(0.0)]
    [1.0, 2.0, 0.5, 2.0]
    """
    a = np.asarray(var_drift, dtype=float)
    pos = a > 0.0
    sa = np.where(pos, a, 1.0)
    sr = np.sqrt(0.5 * sa)

    def j0(c: float) -> FloatArray:
        return np.where(pos, 0.5 * np.sqrt(np.pi) * erf(c * sr) / sr, c)

    def j1(c: float) -> FloatArray:
        return np.where(pos, -np.expm1(-0.5 * sa * c * c) / sa, 0.5 * c * c)

    return j0(1.0), j0(2.0), j1(1.0), j1(2.0)


def arc_double_integrals(
    j0_1: FloatArray, j0_2: FloatArray, j1_1: FloatArray, j1_2: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``I_1 = ∫∫ exp(-a (u - w)^2 / 2)``, ``I_2 = ∫∫ exp(-a (u + w)^2 / 2)`` on ``[0, 1]^2``.

    From :func:`arc_integrals` (the densities of ``u - w`` and ``u + w`` are triangles):
    ``I_1 = E|W|^2`` and ``exp(-2 var ε) I_2 = E W^2`` for the arc displacement ``W``.
    """
    i1 = 2.0 * (j0_1 - j1_1)
    i2 = 2.0 * j1_1 - j1_2 + 2.0 * (j0_2 - j0_1)
    return i1, i2


@dataclass(frozen=True, eq=False)
class ErrorMoments:
    """Exact moments of pose errors, with positions as complex numbers ``z = e_x + i e_y``.

    ``z`` is the position error (G) and ``δ`` the heading error of a pose about its nominal
    value; all fields are ``(n,)`` arrays.

    Parameters
    ----------
    abs2 : E|z|^2 [mm^2]
    sq : E z^2 (complex) [mm^2]
    cross : E[z δ] (complex) [mm rad]
    var_heading : E δ^2 [rad^2]
    mean : E z (complex) [mm]
    rot_plus, rot_minus : E[z e^{iδ}], E[z e^{-iδ}] (complex) [mm]
    """

    abs2: FloatArray
    sq: NDArray[np.complex128]
    cross: NDArray[np.complex128]
    var_heading: FloatArray
    mean: NDArray[np.complex128]
    rot_plus: NDArray[np.complex128]
    rot_minus: NDArray[np.complex128]

    @staticmethod
    def from_mean_square(
        mean_square: ArrayLike, trig: ArrayLike | None = None
    ) -> ErrorMoments:
        """Build from ``E[e e^T] (n, 3, 3)`` over ``(x, y, theta)`` and the trig moments.

        ``trig (n, 3)`` is ``(E z, E[z e^{iδ}], E[z e^{-iδ}])``, zero if None.
        """
        P = np.asarray(mean_square, dtype=float).reshape(-1, 3, 3)
        T = np.zeros((len(P), 3), complex) if trig is None else np.asarray(trig, complex)
        mu, K, L = T.reshape(-1, 3).T
        return ErrorMoments(
            P[:, 0, 0] + P[:, 1, 1],
            P[:, 0, 0] - P[:, 1, 1] + 2j * P[:, 0, 1],
            P[:, 0, 2] + 1j * P[:, 1, 2],
            P[:, 2, 2],
            mu, K, L,
        )  # fmt: skip

    def mean_square(self) -> FloatArray:
        """``E[e e^T] (n, 3, 3)`` over ``(x, y, theta)``."""
        A, B, c = self.abs2, self.sq, self.cross
        P = np.empty((len(A), 3, 3))
        P[:, 0, 0] = 0.5 * (A + B.real)
        P[:, 1, 1] = 0.5 * (A - B.real)
        P[:, 0, 1] = P[:, 1, 0] = 0.5 * B.imag
        P[:, 0, 2] = P[:, 2, 0] = c.real
        P[:, 1, 2] = P[:, 2, 1] = c.imag
        P[:, 2, 2] = self.var_heading
        return P


def carry_error_moments(
    before: ErrorMoments,
    heading: ArrayLike,
    distance: ArrayLike,
    var_turn: ArrayLike,
    k_dist: ArrayLike,
    k_drift: ArrayLike,
) -> ErrorMoments:
    """Moments of the errors after one command, exactly, from those before it.

    The command turns to the commanded ``heading`` ``h`` [rad] and drives ``distance`` ``d``
    [mm]; its turn error has variance ``var_turn`` ``σ_t^2`` [rad^2]. With ``z, δ`` the
    errors before, turn error ``ε ~ N(0, σ_t^2)``, drift ``β ~ N(0, a)``, ``a = (k_drift
    d)^2``, and odometer ``s = d (1 + k_dist ζ)``, the errors after are ``δ' = δ + ε + β``
    and ``z' = z + Δ``, ``Δ = e^{ih} (s e^{iδ} W - d)``, ``W = ∫_0^1 e^{i(ε + β u)} du``.
    Characteristic functions give, in terms of ``E W = e^{-σ_t^2/2} J_0(1)``,
    ``E|W|^2 = I_1``, ``E W^2 = e^{-2σ_t^2} I_2`` (:func:`arc_integrals`) and ``V = E δ^2``:

    - ``E|z'|^2 = E|z|^2 + 2 Re(e^{ih} d (conj(E[z e^{-iδ}]) E W - conj(E z)))
      + d^2 ((1 + k^2) I_1 - 2 e^{-V/2} E W + 1)``;
    - ``E z'^2 = E z^2 + 2 e^{ih} d (E[z e^{iδ}] E W - E z)
      + e^{2ih} d^2 ((1 + k^2) e^{-2V} E W^2 - 2 e^{-V/2} E W + 1)``;
    - ``E[z' δ'] = E[z δ] + i e^{ih} d e^{-v/2} (v J_0(1) + a J_1(1))``, ``v = V + σ_t^2``;
      ``E δ'^2 = v + a``;
    - with ``η = E e^{i(ε + β)}``: ``E z' = E z + e^{ih} d (e^{-v/2} J_0(1) - 1)``,
      ``E[z' e^{iδ'}] = E[z e^{iδ}] η + e^{ih} d (e^{-2V - 2σ_t^2} (J_0(2) - J_0(1))
      - e^{-V/2} η)``, ``E[z' e^{-iδ'}] = E[z e^{-iδ}] η + e^{ih} d (J_0(1) - e^{-V/2} η)``.

    Exact for commands that do not depend on the errors of the same command, from errors
    whose moments are known (``z, δ`` need not be Gaussian).
    """
    u = np.exp(1j * np.asarray(heading, dtype=float))  # the commanded heading
    d = np.asarray(distance, dtype=float)
    st2 = np.asarray(var_turn, dtype=float)
    A, B, c, V = before.abs2, before.sq, before.cross, before.var_heading
    mu, K, L = before.mean, before.rot_plus, before.rot_minus
    a = (np.asarray(k_drift, dtype=float) * d) ** 2
    k2 = np.asarray(k_dist, dtype=float) ** 2
    j0_1, j0_2, j1_1, j1_2 = arc_integrals(a)
    i1, i2 = arc_double_integrals(j0_1, j0_2, j1_1, j1_2)
    EW = np.exp(-0.5 * st2) * j0_1
    EW2 = np.exp(-2.0 * st2) * i2
    ev = np.exp(-0.5 * V)  # E e^{iδ}
    e2v = np.exp(-2.0 * V)  # E e^{2iδ}
    eta = np.exp(-0.5 * (st2 + a))  # E e^{i(ε + β)}
    v = V + st2
    A1 = A + 2.0 * np.real(u * d * (np.conj(L) * EW - np.conj(mu))) + d**2 * (
        (1.0 + k2) * i1 - 2.0 * ev * EW + 1.0
    )
    B1 = B + 2.0 * u * d * (K * EW - mu) + u**2 * d**2 * (
        (1.0 + k2) * e2v * EW2 - 2.0 * ev * EW + 1.0
    )
    c1 = c + 1j * u * d * np.exp(-0.5 * v) * (v * j0_1 + a * j1_1)
    mu1 = mu + u * d * (ev * EW - 1.0)
    # E[W e^{i(ε+β)}] = e^{-2σ_t^2} (J_0(2) - J_0(1)); E[W e^{-i(ε+β)}] = J_0(1).
    K1 = K * eta + u * d * (e2v * np.exp(-2.0 * st2) * (j0_2 - j0_1) - ev * eta)
    L1 = L * eta + u * d * (j0_1 - ev * eta)
    return ErrorMoments(A1, B1, c1, v + a, mu1, K1, L1)


#: Largest drift standard deviation ``k_drift * d`` [rad] of a command whose noise draws
#: :func:`command_noise` recovers: half the drift is the angle between the chord and the
#: end heading, unique while it stays well inside ``(-pi, pi)`` (3 sigma < pi / 2 here).
EXACT_DRIFT_LIMIT = np.pi / 3.0


def _arc_ratio(h: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``f(h) = h / sin h`` (arc length over chord length of half-angle ``h``) and ``f'(h)``."""
    small = np.abs(h) < 1e-3
    hs = np.where(small, 1.0, h)
    s, c = np.sin(hs), np.cos(hs)
    f = np.where(small, 1.0 + h * h / 6.0, hs / s)
    df = np.where(small, h / 3.0, (s - hs * c) / (s * s))
    return f, df


def command_noise(
    X_start: ArrayLike,
    X_end: ArrayLike,
    turn: ArrayLike,
    distance: ArrayLike,
    sigma_turn: ArrayLike,
    k_dist: ArrayLike,
    k_drift: ArrayLike,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Standard-normal draws ``z`` that take ``X_start`` to ``X_end`` under a command.

    The inverse of :meth:`MotionModel.realise` for whole commands: the straight leg is an arc
    whose chord, from the start to the end position (length ``c``, direction ``g``), points
    half-way through the drift ``beta``, so ``beta = 2 (theta_end - g)``, the true heading
    after the turn is ``g - beta / 2``, and the arc length is ``c (beta/2) / sin(beta/2)``.
    Then ``z = (turn error / sigma_turn, (arc / d - 1) / k_dist, beta / (k_drift d))``.
    It is unique while ``|beta| < 2 pi`` (see :data:`EXACT_DRIFT_LIMIT`).

    Parameters
    ----------
    X_start, X_end : (a, 3) array_like
        Poses at the start and the end of the command [mm, rad].
    turn, distance : (a,) array_like
        The executed command: turn [rad], odometer distance [mm] (> 0).
    sigma_turn, k_dist, k_drift : (a,) array_like
        Turn-error standard deviation of this turn [rad], distance error per mm, drift per
        mm [rad/mm] (all > 0).

    Returns
    -------
    z : (a, 3) ndarray
        The draws ``(z_turn, z_dist, z_drift)``.
    dz_dstart, dz_dend : (a, 3, 3) ndarrays
        Their Jacobians with respect to the start and the end pose.

    >>> m = MotionModel()
    >>> S, z = np.array([[10.0, -5.0, 0.4]]), np.array([[0.7, -1.2, 0.9]])
    >>> X = m.realise(S, [0.5], [300.0], z)
    >>> zz, _, _ = command_noise(S, X, [0.5], [300.0], m.turn_sigma([0.5]),
    ...                          [m.noise.k_dist], [m.noise.k_drift])
    >>> bool(np.allclose(zz, z))
    True
    """
    S = np.atleast_2d(np.asarray(X_start, dtype=float))
    X = np.atleast_2d(np.asarray(X_end, dtype=float))
    t = np.asarray(turn, dtype=float).reshape(-1)
    d = np.asarray(distance, dtype=float).reshape(-1)
    st = np.asarray(sigma_turn, dtype=float).reshape(-1)
    kd = np.broadcast_to(np.asarray(k_dist, dtype=float), t.shape)
    kr = np.broadcast_to(np.asarray(k_drift, dtype=float), t.shape)
    dx = X[:, 0] - S[:, 0]
    dy = X[:, 1] - S[:, 1]
    c2 = np.maximum(dx * dx + dy * dy, 1e-12)
    c = np.sqrt(c2)
    g = np.arctan2(dy, dx)
    half = wrap_angle(X[:, 2] - g)
    eps = wrap_angle(g - half - S[:, 2] - t)
    f, df = _arc_ratio(half)
    arc = c * f
    z = np.column_stack([eps / st, (arc / d - 1.0) / kd, 2.0 * half / (kr * d)])
    # Partial derivatives with respect to the end pose (x, y, theta).
    gx, gy = -dy / c2, dx / c2
    cx, cy = dx / c, dy / c
    zero = np.zeros_like(gx)
    one = np.ones_like(gx)
    d_g = np.stack([gx, gy, zero], axis=1)
    d_c = np.stack([cx, cy, zero], axis=1)
    d_half = np.stack([-gx, -gy, one], axis=1)
    d_eps = d_g - d_half
    d_arc = f[:, None] * d_c + (c * df)[:, None] * d_half
    dz_dend = np.stack(
        [d_eps / st[:, None], d_arc / (kd * d)[:, None], 2.0 * d_half / (kr * d)[:, None]],
        axis=1,
    )
    # The start position enters only through the chord (the negative of the end position's
    # part); the start heading only through the turn error.
    dz_dstart = -dz_dend.copy()
    dz_dstart[:, :, 2] = 0.0
    dz_dstart[:, 0, 2] = -1.0 / st
    return z, dz_dstart, dz_dend
