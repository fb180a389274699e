"""Swarm localization on recorded logs: odometry velocities and range-bearing readings.

The robots of a recorded run (e.g. the MRCLAM data set) report velocities at a high rate and
camera readings of landmarks and of each other at irregular times. Both estimators here work
on the same fixed **epochs** (one pose per robot every ``step`` seconds):

- the odometry between consecutive epochs is integrated exactly (piecewise-constant
  velocities, arcs) into a relative-pose motion factor whose covariance grows with the time,
  distance and rotation it spans; each robot carries a turn-rate bias state, a first-order
  Gauss-Markov process, because real odometry's turn rate is off for tens of seconds at a time;
- a reading taken inside an epoch is referred to the epoch's pose by the odometry between the
  two instants (exactly, for observer and observed robot), so it becomes a range-bearing factor
  on the epoch's poses; its range sigma grows with range; calibrated range scale/offset and
  per-robot bearing biases are removed; gross outliers (misread barcodes) are rejected by a
  redescending weight on their normalised innovation;
- landmarks are known references; robot-robot readings couple the robots' states.

:func:`filter_causal` is a joint extended Kalman filter over all robots (each epoch from the
past only, as a controller would run it). :func:`smooth` solves the whole log as one sparse
nonlinear least-squares problem (Gauss-Newton with a Levenberg-Marquardt fallback, iteratively
reweighted). Every factor links one epoch or two consecutive ones, so the information matrix
is block-tridiagonal in time: one forward-backward block recursion gives both the step and the
marginal covariances, in O(N R^3) for N epochs and R robots.

The estimators never see ground truth: their input, :class:`RecordedInputs`, holds only
odometry, readings, the landmark map and the initial poses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tetherswarm.geometry.se2 import wrap_angle

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: State per robot: x [mm], y [mm], theta [rad], turn-rate bias [rad/s], speed-scale error.
NX = 5
#: Squared normalised innovation beyond which a reading's weight falls off (chi2_2 99.9 %).
GATE = 13.8


@dataclass(frozen=True)
class RecordedNoise:
    """Noise model of recorded odometry and readings (fitted per run on its calibration slice).

    Odometry between two epochs, spanning ``dt`` [s], distance ``s`` [mm] and rotation
    ``rho`` [rad], has independent errors in the robot's frame with variances
    ``var_x = x_time * dt + x_dist * s``, ``var_y = y_time * dt + y_dist * s`` and
    ``var_theta = theta_time * dt + theta_turn * rho`` (besides the bias).

    Parameters
    ----------
    x_time, x_dist, y_time, y_dist : float
        [mm^2/s], [mm]: along-track and lateral variance rates.
    theta_time, theta_turn : float
        [rad^2/s], [rad]: white heading variance per time and per radian turned.
    bias_sigma : float
        Stationary standard deviation of the turn-rate bias [rad/s].
    bias_tau : float
        Its correlation time [s].
    speed_sigma, speed_tau : float
        The same for the relative error of the odometry's speed (the robot drives
        ``(1 + s)`` times the logged distance; ``s`` is a state, first-order Gauss-Markov).
    range_sigma0, range_sigma_slope : float
        Range sigma ``range_sigma0 + range_sigma_slope * range`` [mm] of landmark readings.
    robot_range_sigma0, robot_range_sigma_slope : float
        The same for readings of robots (their barcode is not at their tracked centre).
    range_scale, range_offset : float
        Calibrated range ``(1 + range_scale + observer_range_scale[i] +
        subject_range_scale[s] + c(b)) * range + range_offset`` [mm], ``i`` the observer.
    observer_range_scale : tuple of float
        Per observing robot: its camera's range scale.
    range_scale_bearing : tuple of float
        ``c(b) = c1 b + c2 b^2 + c4 b^4`` of the reading's *measured* bearing ``b`` [rad]:
        the camera's range error depends on where the barcode is in the image (lens
        distortion; on MRCLAM about +3 % at the centre, -9 % at the edges).
    bearing_distortion : tuple of float
        ``d(b) = d1 b + d3 b^3`` added to the predicted bearing [rad], the same for bearing.
    bearing_sigma, robot_bearing_sigma : float
        [rad], of landmark and of robot readings.
    observer_range_sigma, observer_bearing_sigma : tuple of float
        Per observing robot: factors on its readings' range and bearing sigmas (each robot's
        camera has its own noise).
    bearing_bias : tuple of float
        Per observing robot, added to the true bearing [rad].
    subject_range_scale, subject_bearing_bias : tuple of float
        Per subject (index ``subject - 1``): its calibrated range scale and bearing offset.
    subject_scale_sigma, subject_bearing_sigma : tuple of float
        Per subject: the uncertainty left in those two (a subject seen little or not at all
        during calibration keeps the spread between subjects). Its readings' variances grow
        by ``(scale_sigma * range)^2`` and ``bearing_sigma^2``: a bias shared by every reading
        of that subject, modelled as extra noise.
    reading_delay : float
        A reading's instant is its time stamp minus this [s] (applied by the caller to the
        readings' times).
    reading_inflation : float
        Factor on every reading's standard deviation: reading errors are correlated in time
        (the same subject seen from nearly the same place), which independent factors do
        not capture; fitted so that the filter's error is consistent on the calibration slice.
    smoother_reading_inflation : float
        ``reading_inflation`` fitted for the smoother (the caller passes it to
        :func:`smooth` as ``reading_inflation``; it is only recorded here).
    motion_inflation : float
        Factor on every odometry variance: odometry errors are correlated over tens of
        seconds, which a fit of per-epoch increments underestimates; fitted with
        ``reading_inflation`` on the calibration slice.
    odometry_delay : float
        The robot moves with the velocities it logged this long before [s] (its response
        lags the commands; applied by the caller to the odometry's times).
    prior_sigma_position, prior_sigma_heading : float
        Uncertainty of the initial poses [mm], [rad].
    """

    x_time: float = 4.0
    x_dist: float = 0.5
    y_time: float = 4.0
    y_dist: float = 0.5
    theta_time: float = 1e-4
    theta_turn: float = 1e-3
    bias_sigma: float = 0.03
    bias_tau: float = 20.0
    speed_sigma: float = 0.02
    speed_tau: float = 20.0
    range_sigma0: float = 30.0
    range_sigma_slope: float = 0.03
    range_scale: float = 0.0
    range_offset: float = 0.0
    range_scale_bearing: tuple[float, ...] = (0.0, 0.0, 0.0)
    bearing_distortion: tuple[float, ...] = (0.0, 0.0)
    robot_range_sigma0: float = 30.0
    robot_range_sigma_slope: float = 0.03
    bearing_sigma: float = 0.02
    robot_bearing_sigma: float = 0.02
    bearing_bias: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    observer_range_sigma: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0)
    observer_bearing_sigma: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0)
    observer_range_scale: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    subject_range_scale: tuple[float, ...] = (0.0,) * 20
    subject_bearing_bias: tuple[float, ...] = (0.0,) * 20
    subject_scale_sigma: tuple[float, ...] = (0.0,) * 20
    subject_bearing_sigma: tuple[float, ...] = (0.0,) * 20
    reading_delay: float = 0.0
    odometry_delay: float = 0.0
    reading_inflation: float = 1.0
    motion_inflation: float = 1.0
    smoother_reading_inflation: float = 1.0
    prior_sigma_position: float = 10.0
    prior_sigma_heading: float = 0.01

    def reading_sigmas(
        self, r: FloatArray, subject: IntArray, robot: NDArray[np.bool_],
        observer: IntArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Range [mm] and bearing [rad] standard deviations of readings at range ``r``.

        ``observer``: each reading's observing robot (index), for its camera's factors
        (None: factors 1).
        """
        r = np.asarray(r, dtype=float)
        base = np.where(robot, self.robot_range_sigma0 + self.robot_range_sigma_slope * r,
                        self.range_sigma0 + self.range_sigma_slope * r)
        sc = np.asarray(self.subject_scale_sigma, dtype=float)[subject - 1] * r
        bb = np.where(robot, self.robot_bearing_sigma, self.bearing_sigma)
        bs = np.asarray(self.subject_bearing_sigma, dtype=float)[subject - 1]
        k = self.reading_inflation
        fr: FloatArray | float = 1.0
        fb: FloatArray | float = 1.0
        if observer is not None:
            fr = np.asarray(self.observer_range_sigma, dtype=float)[observer]
            fb = np.asarray(self.observer_bearing_sigma, dtype=float)[observer]
        return k * fr * np.sqrt(base**2 + sc**2), k * fb * np.sqrt(bb**2 + bs**2)


@dataclass(frozen=True)
class RecordedInputs:
    """What an estimator may see of a recorded run (no ground truth).

    Parameters
    ----------
    odometry : tuple of (n, 3) ndarray
        Per robot ``t [s], v [mm/s], omega [rad/s]``, each held until the next record.
    measurements : tuple of (k, 4) ndarray
        Per robot ``t [s], subject, range [mm], bearing [rad]``; subjects ``1..R`` are the
        robots, the others landmarks.
    p_GL : (L, 2) ndarray
        Known landmark positions [mm]; ``landmark_ids`` their subject numbers.
    landmark_ids : (L,) ndarray of int
    X_GR0 : (R, 3) ndarray
        Poses at ``t_start``.
    t_start, t_end : float
        [s].
    """

    odometry: tuple[FloatArray, ...]
    measurements: tuple[FloatArray, ...]
    p_GL: FloatArray
    landmark_ids: IntArray
    X_GR0: FloatArray
    t_start: float
    t_end: float

    @property
    def n_robots(self) -> int:
        """Number of robots."""
        return len(self.odometry)


# --- odometry ---------------------------------------------------------------------------------
def integrate_odometry(odometry: FloatArray, t_query: FloatArray) -> tuple[FloatArray, ...]:
    """Dead-reckon one robot, from the identity pose at its first record, to any instants.

    Velocities are zero before the first record and held from each record to the next.

    Parameters
    ----------
    odometry : (n, 3) ndarray
        ``t [s], v [mm/s], omega [rad/s]``.
    t_query : (m,) ndarray
        Instants [s], any order.

    Returns
    -------
    X : (m, 3) ndarray
        The dead-reckoned pose at each instant, relative to the pose at time 0 of the
        integration (the first record's time) [mm, rad]; headings unwrapped.
    s, rho : (m,) ndarray
        Distance travelled [mm] and rotation turned [rad] since then.

    >>> odo = np.array([[0.0, 100.0, 0.0], [1.0, 0.0, np.pi / 2], [2.0, 0.0, 0.0]])
    >>> X, s, rho = integrate_odometry(odo, np.array([1.0, 2.0, 5.0]))
    >>> X.round(9).tolist()
    [[100.0, 0.0, 0.0], [100.0, 0.0, 1.570796327], [100.0, 0.0, 1.570796327]]
    >>> s.tolist(), rho.round(9).tolist()
    ([100.0, 100.0, 100.0], [0.0, 1.570796327, 1.570796327])
    """
    t = odometry[:, 0]
    v = odometry[:, 1]
    w = odometry[:, 2]
    dt = np.diff(t)
    th = np.concatenate([[0.0], np.cumsum(w[:-1] * dt)])
    dth = w[:-1] * dt
    # Exact arc of each record's interval, in the frame at its start.
    ds = v[:-1] * dt
    ax, ay = _arc(ds, dth)
    c, s_ = np.cos(th[:-1]), np.sin(th[:-1])
    x = np.concatenate([[0.0], np.cumsum(c * ax - s_ * ay)])
    y = np.concatenate([[0.0], np.cumsum(s_ * ax + c * ay)])
    dist = np.concatenate([[0.0], np.cumsum(np.abs(ds))])
    turn = np.concatenate([[0.0], np.cumsum(np.abs(dth))])
    tq = np.asarray(t_query, dtype=float)
    j = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, len(t) - 1)
    tau = np.clip(tq - t[j], 0.0, None)
    tau = np.where(tq < t[0], 0.0, tau)
    last = j == len(t) - 1
    vj = np.where(last, v[-1], v[j])
    wj = np.where(last, w[-1], w[j])
    pdth = wj * tau
    pds = vj * tau
    bx, by = _arc(pds, pdth)
    cj, sj = np.cos(th[j]), np.sin(th[j])
    X = np.stack([x[j] + cj * bx - sj * by, y[j] + sj * bx + cj * by, th[j] + pdth], axis=-1)
    return X, dist[j] + np.abs(pds), turn[j] + np.abs(pdth)


def _arc(ds: FloatArray, dth: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Displacement of a constant-curvature arc of length ``ds`` turning ``dth``, start frame."""
    small = np.abs(dth) < 1e-9
    safe = np.where(small, 1.0, dth)
    sinc = np.where(small, 1.0 - dth**2 / 6.0, np.sin(safe) / safe)
    cosc = np.where(small, dth / 2.0, (1.0 - np.cos(safe)) / safe)
    return ds * sinc, ds * cosc


def relative(X_GA: FloatArray, X_GB: FloatArray) -> FloatArray:
    """``X_AB = X_GA^-1 X_GB`` for stacked poses, heading difference not wrapped."""
    c, s = np.cos(X_GA[..., 2]), np.sin(X_GA[..., 2])
    dx = X_GB[..., 0] - X_GA[..., 0]
    dy = X_GB[..., 1] - X_GA[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy, X_GB[..., 2] - X_GA[..., 2]], axis=-1)


# --- epochs -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Epochs:
    """A recorded run cut into fixed epochs.

    Parameters
    ----------
    t : (N,) ndarray
        Epoch instants [s].
    delta : (N-1, R, 3) ndarray
        Odometry's relative pose of each robot from epoch k to k+1 (its frame at k).
    dist, turn : (N-1, R) ndarray
        Distance [mm] and rotation [rad] odometry integrated over each interval.
    k, observer, subject_robot, landmark, subject : (m,) ndarray of int
        Per reading: its epoch, observer robot index, observed robot index (-1: a landmark),
        landmark index into ``p_GL`` (-1: a robot) and the subject's number.
    z : (m, 2) ndarray
        Range [mm], bearing [rad].
    tau : (m,) ndarray
        Reading time minus epoch time [s].
    d_obs, d_subj : (m, 3) ndarray
        Odometry's pose of the observer (observed robot) at the reading's instant relative to
        its pose at the epoch.
    X_GR0 : (R, 3) ndarray
    p_GL : (L, 2) ndarray
    """

    t: FloatArray
    delta: FloatArray
    dist: FloatArray
    turn: FloatArray
    k: IntArray
    observer: IntArray
    subject_robot: IntArray
    landmark: IntArray
    subject: IntArray
    z: FloatArray
    tau: FloatArray
    d_obs: FloatArray
    d_subj: FloatArray
    X_GR0: FloatArray
    p_GL: FloatArray

    @property
    def n_epochs(self) -> int:
        """N."""
        return len(self.t)

    @property
    def n_robots(self) -> int:
        """R."""
        return self.delta.shape[1]

    def select(self, keep: NDArray[np.bool_]) -> Epochs:
        """Return the same epochs with only the readings where ``keep`` is true."""
        from dataclasses import replace

        return replace(
            self,
            k=self.k[keep], observer=self.observer[keep], subject_robot=self.subject_robot[keep],
            landmark=self.landmark[keep], subject=self.subject[keep], z=self.z[keep],
            tau=self.tau[keep],
            d_obs=self.d_obs[keep], d_subj=self.d_subj[keep],
        )


def make_epochs(inputs: RecordedInputs, step: float = 0.25) -> Epochs:
    """Cut ``inputs`` into epochs ``step`` [s] apart from ``t_start`` to ``t_end``.

    A reading belongs to the nearest epoch; readings of unknown subjects (not a robot, not a
    landmark of ``inputs.p_GL``) and readings outside the epochs are dropped.
    """
    if not step > 0.0:
        raise ValueError(f"step: must be > 0, got {step}")
    n = int(np.floor((inputs.t_end - inputs.t_start) / step + 1e-9)) + 1
    t: FloatArray = inputs.t_start + step * np.arange(n, dtype=np.float64)
    R = inputs.n_robots
    X = np.empty((n, R, 3))
    dist = np.empty((n, R))
    turn = np.empty((n, R))
    for i, odo in enumerate(inputs.odometry):
        X[:, i], dist[:, i], turn[:, i] = integrate_odometry(odo, t)
    delta = relative(X[:-1], X[1:])
    lm_index = {int(s): j for j, s in enumerate(inputs.landmark_ids)}
    parts = []
    for i, m in enumerate(inputs.measurements):
        if len(m) == 0:
            continue
        tm = m[:, 0]
        k = np.rint((tm - inputs.t_start) / step).astype(np.int64)
        subj = m[:, 1].astype(np.int64)
        is_robot = (subj >= 1) & (subj <= R) & (subj != i + 1)
        lmk = np.array([lm_index.get(int(s), -1) for s in subj], dtype=np.int64)
        ok = (k >= 0) & (k < n) & (is_robot | (lmk >= 0)) & (m[:, 2] > 0.0)
        k, subj, is_robot, lmk, m = k[ok], subj[ok], is_robot[ok], lmk[ok], m[ok]
        Xr, _, _ = integrate_odometry(inputs.odometry[i], m[:, 0])
        d_obs = relative(X[k, i], Xr)
        srob = np.where(is_robot, subj - 1, -1)
        d_subj = np.zeros_like(d_obs)
        for j in np.unique(srob[srob >= 0]):
            sel = srob == j
            Xs, _, _ = integrate_odometry(inputs.odometry[j], m[sel, 0])
            d_subj[sel] = relative(X[k[sel], j], Xs)
        parts.append((k, np.full(len(k), i), srob, np.where(is_robot, -1, lmk), m[:, 2:4],
                      m[:, 0] - t[k], d_obs, d_subj, subj))
    if parts:
        cols = [np.concatenate([p[c] for p in parts]) for c in range(9)]
    else:
        cols = [np.zeros(0, np.int64)] * 4 + [np.zeros((0, 2)), np.zeros(0), np.zeros((0, 3)),
                                                np.zeros((0, 3)), np.zeros(0, np.int64)]
    order = np.argsort(cols[0], kind="stable")
    cols = [c[order] for c in cols]
    return Epochs(t, delta, np.diff(dist, axis=0), np.diff(turn, axis=0),
                  cols[0].astype(np.int64), cols[1].astype(np.int64), cols[2].astype(np.int64),
                  cols[3].astype(np.int64), cols[8].astype(np.int64), cols[4], cols[5], cols[6],
                  cols[7],
                  np.asarray(inputs.X_GR0, dtype=float), np.asarray(inputs.p_GL, dtype=float))


def dead_reckoning(ep: Epochs) -> FloatArray:
    """Odometry alone from the initial poses: ``(N, R, 3)`` poses at the epochs."""
    n, R = ep.n_epochs, ep.n_robots
    X = np.empty((n, R, 3))
    X[0] = ep.X_GR0
    th = ep.X_GR0[:, 2] + np.concatenate([np.zeros((1, R)), np.cumsum(ep.delta[:, :, 2], 0)])
    c, s = np.cos(th[:-1]), np.sin(th[:-1])
    dx = c * ep.delta[:, :, 0] - s * ep.delta[:, :, 1]
    dy = s * ep.delta[:, :, 0] + c * ep.delta[:, :, 1]
    X[:, :, 0] = ep.X_GR0[:, 0] + np.concatenate([np.zeros((1, R)), np.cumsum(dx, 0)])
    X[:, :, 1] = ep.X_GR0[:, 1] + np.concatenate([np.zeros((1, R)), np.cumsum(dy, 0)])
    X[:, :, 2] = wrap_angle(th)
    return X


# --- factors ----------------------------------------------------------------------------------
def motion_variances(ep: Epochs, noise: RecordedNoise) -> FloatArray:
    """``(N-1, R, 3)`` variances of the odometry's relative pose (x, y, theta) per interval."""
    dt = np.diff(ep.t)[:, None]
    return noise.motion_inflation * np.stack([
        noise.x_time * dt + noise.x_dist * ep.dist,
        noise.y_time * dt + noise.y_dist * ep.dist,
        noise.theta_time * dt + noise.theta_turn * ep.turn,
    ], axis=-1)


def bias_ar(noise: RecordedNoise, dt: FloatArray) -> tuple[FloatArray, FloatArray]:
    """AR(1) coefficients and driving variances over ``dt`` [s]: ``(..., 2)`` arrays.

    Column 0: the turn-rate bias; column 1: the speed-scale error.
    """
    dt = np.asarray(dt, dtype=float)[..., None]
    tau = np.array([noise.bias_tau, noise.speed_tau])
    sig = np.array([noise.bias_sigma, noise.speed_sigma])
    phi = np.exp(-dt / tau)
    return phi, sig**2 * (1.0 - phi**2)


def predict_motion(
    x: FloatArray, delta: FloatArray, dt: FloatArray | float, phi: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Propagate states ``x`` (..., 5) by odometry ``delta`` (..., 3); return x' and dx'/dx.

    The turn-rate bias ``b`` adds ``b dt`` to the heading increment and turns the
    displacement by ``b dt / 2`` (first order in ``b dt``); the speed-scale error ``s``
    stretches the displacement by ``1 + s``. ``phi`` (..., 2) are the AR(1) coefficients of
    ``b`` and ``s`` (:func:`bias_ar`).
    """
    dt = np.asarray(dt, dtype=float)
    phi = np.asarray(phi, dtype=float)
    psi = x[..., 2] + x[..., 3] * dt / 2.0
    c, s = np.cos(psi), np.sin(psi)
    gx0 = c * delta[..., 0] - s * delta[..., 1]
    gy0 = s * delta[..., 0] + c * delta[..., 1]
    k = 1.0 + x[..., 4]
    gx, gy = k * gx0, k * gy0
    xn = np.stack([x[..., 0] + gx, x[..., 1] + gy, x[..., 2] + delta[..., 2] + x[..., 3] * dt,
                   phi[..., 0] * x[..., 3], phi[..., 1] * x[..., 4]], axis=-1)
    F = np.zeros((*x.shape[:-1], NX, NX))
    F[..., 0, 0] = F[..., 1, 1] = F[..., 2, 2] = 1.0
    F[..., 0, 2] = -gy
    F[..., 1, 2] = gx
    F[..., 0, 3] = -gy * dt / 2.0
    F[..., 1, 3] = gx * dt / 2.0
    F[..., 2, 3] = dt
    F[..., 3, 3] = phi[..., 0]
    F[..., 0, 4] = gx0
    F[..., 1, 4] = gy0
    F[..., 4, 4] = phi[..., 1]
    return xn, F


def measurement_model(
    ep: Epochs, x: FloatArray, noise: RecordedNoise, rows: IntArray | slice | None = None
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Residuals and Jacobians of readings ``rows`` at the states ``x`` (N, R, 5).

    Returns
    -------
    r : (m, 2) ndarray
        Whitened residuals (range, bearing).
    J_obs, J_subj : (m, 2, 5) ndarray
        Whitened Jacobians with respect to the observer's and the observed robot's state at
        the reading's epoch (``J_subj`` is zero for landmarks).
    sig : (m, 2) ndarray
        The readings' standard deviations.
    """
    sel = slice(None) if rows is None else rows
    k, i, j = ep.k[sel], ep.observer[sel], ep.subject_robot[sel]
    return _reading_terms(ep, sel, x[k, i], x[k, np.where(j >= 0, j, 0)], noise)


def _camera_terms(
    noise: RecordedNoise, observer: IntArray, subject: IntArray, zb: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Return the calibrated range scale and bearing bias of readings (one model, used twice).

    ``observer``: the observing robots' indices; ``subject``: the read subjects' barcode
    numbers (1-based); ``zb``: the measured bearings in the image [rad].
    """
    c1, c2, c4 = noise.range_scale_bearing
    d1, d3 = noise.bearing_distortion
    scale = (1.0 + noise.range_scale + np.asarray(noise.observer_range_scale)[observer]
             + np.asarray(noise.subject_range_scale)[subject - 1]
             + c1 * zb + c2 * zb**2 + c4 * zb**4)
    bias = (np.asarray(noise.bearing_bias, dtype=float)[observer]
            + np.asarray(noise.subject_bearing_bias, dtype=float)[subject - 1]
            + d1 * zb + d3 * zb**3)
    return scale, bias


def _reading_terms(
    ep: Epochs, sel: IntArray | slice, xo: FloatArray, xs: FloatArray, noise: RecordedNoise
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`measurement_model` given the observer's and observed robot's states per reading."""
    i, j, lm = ep.observer[sel], ep.subject_robot[sel], ep.landmark[sel]
    z, tau, do, ds = ep.z[sel], ep.tau[sel], ep.d_obs[sel], ep.d_subj[sel]
    co, so = np.cos(xo[:, 2]), np.sin(xo[:, 2])
    ro = np.stack([co * do[:, 0] - so * do[:, 1], so * do[:, 0] + co * do[:, 1]], -1)
    p_o = xo[:, :2] + ro
    th_o = xo[:, 2] + do[:, 2] + xo[:, 3] * tau
    robot = j >= 0
    cs, ss = np.cos(xs[:, 2]), np.sin(xs[:, 2])
    rs = np.stack([cs * ds[:, 0] - ss * ds[:, 1], ss * ds[:, 0] + cs * ds[:, 1]], -1)
    p_s = np.where(robot[:, None], xs[:, :2] + rs, ep.p_GL[np.where(robot, 0, lm)])
    d = p_s - p_o
    r = np.hypot(d[:, 0], d[:, 1])
    r = np.maximum(r, 1.0)
    u = d / r[:, None]
    nvec = np.stack([-d[:, 1], d[:, 0]], -1) / (r**2)[:, None]
    subject = ep.subject[sel]
    zb = z[:, 1]
    scale, bias = _camera_terms(noise, i, subject, zb)
    pred_r = scale * r + noise.range_offset
    pred_b = np.arctan2(d[:, 1], d[:, 0]) - th_o + bias
    sig = np.stack(noise.reading_sigmas(r, subject, robot, i), -1)
    res = np.stack([z[:, 0] - pred_r, wrap_angle(z[:, 1] - pred_b)], -1)
    # d(d)/d(observer): -I on position, -J R(theta) d_obs on heading; J ro = (-ro_y, ro_x).
    dd_th_o = -np.stack([-ro[:, 1], ro[:, 0]], -1)
    dd_th_s = np.where(robot[:, None], np.stack([-rs[:, 1], rs[:, 0]], -1), 0.0)
    m = len(r)
    Jo = np.zeros((m, 2, NX))
    Js = np.zeros((m, 2, NX))
    # Jacobians of the *prediction*; the residual is z - h, whitened below.
    scale = scale[:, None]
    Jo[:, 0, 0:2] = -scale * u
    Jo[:, 0, 2] = scale[:, 0] * np.sum(u * dd_th_o, -1)
    Jo[:, 1, 0:2] = -nvec
    Jo[:, 1, 2] = np.sum(nvec * dd_th_o, -1) - 1.0
    Jo[:, 1, 3] = -tau
    Js[:, 0, 0:2] = np.where(robot[:, None], scale * u, 0.0)
    Js[:, 0, 2] = scale[:, 0] * np.sum(u * dd_th_s, -1)
    Js[:, 1, 0:2] = np.where(robot[:, None], nvec, 0.0)
    Js[:, 1, 2] = np.sum(nvec * dd_th_s, -1)
    return res / sig, Jo / sig[:, :, None], Js / sig[:, :, None], sig


def robust_weight(d2: FloatArray, gate: float = GATE) -> FloatArray:
    """Weight of a reading with squared normalised innovation ``d2``: 1 inside ``gate``.

    Beyond it the weight falls as ``(gate / d2)^2`` (redescending: a misread barcode far from
    its prediction has almost no influence).

    >>> robust_weight(np.array([1.0, 13.8, 27.6])).round(3).tolist()
    [1.0, 1.0, 0.25]
    """
    return np.where(d2 <= gate, 1.0, (gate / np.maximum(d2, gate)) ** 2)


# --- estimates --------------------------------------------------------------------------------
@dataclass(frozen=True)
class RecordedEstimate:
    """Estimated states at the epochs.

    Parameters
    ----------
    x : (N, R, 5) ndarray
        x [mm], y [mm], theta [rad], turn-rate bias [rad/s], speed-scale error.
    P : (N, R, 5, 5) ndarray
        Marginal covariance of each robot's state.
    weights : (m,) ndarray
        Final weight of each reading (0: rejected as an outlier).
    """

    x: FloatArray
    P: FloatArray
    weights: FloatArray


def _prior(ep: Epochs, noise: RecordedNoise) -> tuple[FloatArray, FloatArray]:
    R = ep.n_robots
    x0 = np.zeros((R, NX))
    x0[:, :3] = ep.X_GR0
    p0 = np.array([noise.prior_sigma_position**2, noise.prior_sigma_position**2,
                   noise.prior_sigma_heading**2, noise.bias_sigma**2, noise.speed_sigma**2])
    return x0, np.tile(p0, (R, 1))


def filter_causal(ep: Epochs, noise: RecordedNoise, *, iterations: int = 2) -> RecordedEstimate:
    """Joint (iterated) extended Kalman filter over all robots; each epoch from the past only.

    The state stacks every robot's (x, y, theta, turn-rate bias, speed error), so robot-robot
    readings keep the correlations they create. At each epoch the readings are applied
    together, relinearised ``iterations`` times; a reading's weight follows its normalised
    innovation against the predicted covariance (:func:`robust_weight`).
    """
    N, R = ep.n_epochs, ep.n_robots
    n = R * NX
    x0, p0 = _prior(ep, noise)
    x = x0.reshape(-1).copy()
    P = np.diag(p0.reshape(-1))
    xs = np.empty((N, R, NX))
    Ps = np.empty((N, R, NX, NX))
    weights = np.ones(len(ep.k))
    var = motion_variances(ep, noise)
    dts = np.diff(ep.t)
    phi, qb = bias_ar(noise, dts)
    starts = np.searchsorted(ep.k, np.arange(N + 1))
    idx = np.arange(n).reshape(R, NX)
    for k in range(N):
        if k > 0:
            xr = x.reshape(R, NX)
            xn, F = predict_motion(xr, ep.delta[k - 1], dts[k - 1], phi[k - 1])
            psi = xr[:, 2] + xr[:, 3] * dts[k - 1] / 2.0
            c, s = np.cos(psi), np.sin(psi)
            Q = np.zeros((R, NX, NX))
            vx, vy, vt = var[k - 1].T
            Q[:, 0, 0] = c * c * vx + s * s * vy
            Q[:, 1, 1] = s * s * vx + c * c * vy
            Q[:, 0, 1] = Q[:, 1, 0] = c * s * (vx - vy)
            Q[:, 2, 2] = vt
            Q[:, 3, 3] = qb[k - 1, 0]
            Q[:, 4, 4] = qb[k - 1, 1]
            Fb = np.zeros((n, n))
            Qb = np.zeros((n, n))
            for i in range(R):
                Fb[idx[i][:, None], idx[i]] = F[i]
                Qb[idx[i][:, None], idx[i]] = Q[i]
            x = xn.reshape(-1)
            P = Fb @ P @ Fb.T + Qb
        a, b = starts[k], starts[k + 1]
        if b > a:
            rows = np.arange(a, b)
            x_lin = x.copy()
            xprior = x.copy()
            Pprior = P
            w = np.ones(b - a)
            m = b - a
            ii = ep.observer[rows]
            jj = ep.subject_robot[rows]
            robot = jj >= 0
            qs = np.arange(m)
            for it in range(iterations):
                xe = x_lin.reshape(R, NX)
                res, Jo, Js, _ = _reading_terms(ep, rows, xe[ii], xe[np.where(robot, jj, 0)],
                                                noise)
                H4 = np.zeros((m, 2, R, NX))
                H4[qs, :, ii, :] = Jo
                H4[qs[robot], :, jj[robot], :] = Js[robot]
                H = H4.reshape(2 * m, n)
                # Innovation of the linearisation at x_lin, referred to the prior (IEKF).
                nu = res.reshape(-1) - H @ (xprior - x_lin)
                if it == 0:
                    S4 = (H @ Pprior @ H.T).reshape(m, 2, m, 2)
                    Sq = S4[qs, :, qs, :] + np.eye(2)
                    e2 = nu.reshape(m, 2)
                    d2 = np.einsum("ma,ma->m", e2, np.linalg.solve(Sq, e2[..., None])[..., 0])
                    w = robust_weight(d2)
                keep = w > 1e-3
                sw = np.repeat(np.sqrt(np.where(keep, w, 1.0)), 2)
                Hk = (H * sw[:, None])[np.repeat(keep, 2)]
                nuk = (nu * sw)[np.repeat(keep, 2)]
                if Hk.shape[0] == 0:
                    break
                S = Hk @ Pprior @ Hk.T + np.eye(Hk.shape[0])
                K = np.linalg.solve(S, Hk @ Pprior).T
                x_new = xprior + K @ nuk
                x_lin = x_new
            weights[a:b] = w
            if Hk.shape[0]:
                x = x_lin
                IKH = np.eye(n) - K @ Hk
                P = IKH @ Pprior @ IKH.T + K @ K.T
        xr = x.reshape(R, NX)
        xr[:, 2] = wrap_angle(xr[:, 2])
        x = xr.reshape(-1)
        xs[k] = xr
        for i in range(R):
            Ps[k, i] = P[idx[i][:, None], idx[i]]
    return RecordedEstimate(xs, Ps, weights)


def _normal_equations(
    ep: Epochs, x: FloatArray, noise: RecordedNoise, w: FloatArray, x0: FloatArray,
    p0: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, float, FloatArray]:
    """Block-tridiagonal ``H = J^T W J`` (diagonal D, super-diagonal B), ``g = -J^T W r``."""
    N, R = ep.n_epochs, ep.n_robots
    n = R * NX
    D = np.zeros((N, n, n))
    B = np.zeros((N - 1, n, n))
    g = np.zeros((N, n))
    cost = 0.0
    # Prior on the first epoch.
    r0 = x[0] - x0
    r0[:, 2] = wrap_angle(r0[:, 2])
    for i in range(R):
        sl = slice(i * NX, (i + 1) * NX)
        D[0, sl, sl] += np.diag(1.0 / p0[i])
        g[0, sl] -= r0[i] / p0[i]
    cost += float(np.sum(r0**2 / p0))
    # Motion factors: residual r = x_{k+1} - f(x_k) in the robot's frame, whitened.
    dts = np.diff(ep.t)
    phi, qb = bias_ar(noise, dts)
    var = motion_variances(ep, noise)
    xk = x[:-1]
    xn, F = predict_motion(xk, ep.delta, dts[:, None], phi[:, None, :])
    e = x[1:] - xn
    e[..., 2] = wrap_angle(e[..., 2])
    psi = xk[..., 2] + xk[..., 3] * dts[:, None] / 2.0
    c, s = np.cos(psi), np.sin(psi)
    # Rotate the position residual into the frame psi: independent x/y noise there.
    Rt = np.zeros((N - 1, R, NX, NX))
    Rt[..., 0, 0] = c
    Rt[..., 0, 1] = s
    Rt[..., 1, 0] = -s
    Rt[..., 1, 1] = c
    Rt[..., 2, 2] = Rt[..., 3, 3] = Rt[..., 4, 4] = 1.0
    sd = np.sqrt(np.concatenate([var, np.broadcast_to(qb[:, None, :], (N - 1, R, 2))], -1))
    rw = np.einsum("krab,krb->kra", Rt, e) / sd
    # d r / d x_{k+1} = Rt / sd ; d r / d x_k = -Rt F / sd (the rotation's own derivative
    # multiplies a residual that is ~0 at the optimum; Gauss-Newton drops it).
    A1 = Rt / sd[..., None]
    A0 = -np.einsum("krab,krbc->krac", Rt, F) / sd[..., None]
    cost += float(np.sum(rw**2))
    for i in range(R):
        sl = slice(i * NX, (i + 1) * NX)
        D[:-1, sl, sl] += np.einsum("kab,kac->kbc", A0[:, i], A0[:, i])
        D[1:, sl, sl] += np.einsum("kab,kac->kbc", A1[:, i], A1[:, i])
        B[:, sl, sl] += np.einsum("kab,kac->kbc", A0[:, i], A1[:, i])
        g[:-1, sl] -= np.einsum("kab,ka->kb", A0[:, i], rw[:, i])
        g[1:, sl] -= np.einsum("kab,ka->kb", A1[:, i], rw[:, i])
    # Readings (residual z - h: the gradient of 1/2 |r|^2 is -J_h^T r).
    if len(ep.k):
        res, Jo, Js, _ = measurement_model(ep, x, noise)
        sw = np.sqrt(w)
        res = res * sw[:, None]
        Jo = Jo * sw[:, None, None]
        Js = Js * sw[:, None, None]
        cost += float(np.sum(res**2))
        k, obs, sub = ep.k, ep.observer, ep.subject_robot
        oi = obs[:, None] * NX + np.arange(NX)
        robot = sub >= 0
        sj = np.where(robot, sub, 0)[:, None] * NX + np.arange(NX)
        Hoo = np.einsum("mab,mac->mbc", Jo, Jo)
        np.add.at(D, (k[:, None, None], oi[:, :, None], oi[:, None, :]), Hoo)
        np.add.at(g, (k[:, None], oi), np.einsum("mab,ma->mb", Jo, res))
        kr, oir, sjr = k[robot], oi[robot], sj[robot]
        Jor, Jsr, resr = Jo[robot], Js[robot], res[robot]
        np.add.at(D, (kr[:, None, None], sjr[:, :, None], sjr[:, None, :]),
                  np.einsum("mab,mac->mbc", Jsr, Jsr))
        Hos = np.einsum("mab,mac->mbc", Jor, Jsr)
        np.add.at(D, (kr[:, None, None], oir[:, :, None], sjr[:, None, :]), Hos)
        np.add.at(D, (kr[:, None, None], sjr[:, :, None], oir[:, None, :]),
                  np.transpose(Hos, (0, 2, 1)))
        np.add.at(g, (kr[:, None], sjr), np.einsum("mab,ma->mb", Jsr, resr))
    d2 = np.zeros(0)
    return D, B, g, cost, d2


def solve_block_tridiagonal(
    D: FloatArray, B: FloatArray, g: FloatArray, *, marginals: bool = False
) -> tuple[FloatArray, FloatArray | None]:
    """Solve ``H d = g`` for block-tridiagonal SPD ``H``; optionally its diagonal blocks of H^-1.

    ``D`` (N, n, n) diagonal blocks, ``B`` (N-1, n, n) blocks ``H[k, k+1]``. Forward
    elimination (the information filter's Schur complements), back substitution, and for
    ``marginals`` the backward recursion ``S_k = L_k^-1 + L_k^-1 B_k S_{k+1} B_k^T L_k^-1``.

    >>> D = np.array([[[2.0]], [[2.0]]]); B = np.array([[[-1.0]]])
    >>> d, S = solve_block_tridiagonal(D, B, np.array([[1.0], [1.0]]), marginals=True)
    >>> d.ravel().tolist(), S.ravel().round(6).tolist()
    ([1.0, 1.0], [0.666667, 0.666667])
    """
    N, _n, _ = D.shape
    Linv = np.empty_like(D)
    y = np.empty_like(g)
    Lam = D[0]
    yk = g[0]
    for k in range(N):
        if k > 0:
            Lam = D[k] - B[k - 1].T @ Linv[k - 1] @ B[k - 1]
            yk = g[k] - B[k - 1].T @ (Linv[k - 1] @ y[k - 1])
        Li = np.linalg.inv(Lam)
        Linv[k] = (Li + Li.T) / 2.0
        y[k] = yk
    d = np.empty_like(g)
    d[-1] = Linv[-1] @ y[-1]
    for k in range(N - 2, -1, -1):
        d[k] = Linv[k] @ (y[k] - B[k] @ d[k + 1])
    if not marginals:
        return d, None
    S = np.empty_like(D)
    S[-1] = Linv[-1]
    for k in range(N - 2, -1, -1):
        G = Linv[k] @ B[k]
        S[k] = Linv[k] + G @ S[k + 1] @ G.T
    return d, S


def smooth(
    ep: Epochs, noise: RecordedNoise, init: FloatArray, *, max_iterations: int = 15,
    tol: float = 1e-4,
) -> RecordedEstimate:
    """Solve the whole log as one sparse MAP problem (robust Gauss-Newton/Levenberg-Marquardt).

    ``init`` (N, R, 5) is the starting point (e.g. :func:`filter_causal`'s estimate). Reading
    weights are re-evaluated from the whitened residuals at every iteration
    (:func:`robust_weight`); the covariances are the inverse of the final weighted
    information matrix.
    """
    N, R = ep.n_epochs, ep.n_robots
    x0, p0 = _prior(ep, noise)
    x = init.copy()
    lam = 0.0
    w = np.ones(len(ep.k))

    def weights_at(xx: FloatArray) -> FloatArray:
        if not len(ep.k):
            return w
        res, _, _, _ = measurement_model(ep, xx, noise)
        return robust_weight(np.sum(res**2, -1))

    w = weights_at(x)
    D, B, g, cost, _ = _normal_equations(ep, x, noise, w, x0, p0)
    for _ in range(max_iterations):
        Dl = D
        if lam > 0.0:  # Levenberg-Marquardt: damp the diagonal in proportion to itself
            Dl = D.copy()
            diag = np.arange(R * NX)
            Dl[:, diag, diag] *= 1.0 + lam
        d, _ = solve_block_tridiagonal(Dl, B, g)
        xt = x + d.reshape(N, R, NX)
        xt[..., 2] = wrap_angle(xt[..., 2])
        Dt, Bt, gt, cost_t, _ = _normal_equations(ep, xt, noise, w, x0, p0)
        if cost_t <= cost:
            x = xt
            lam = lam / 10.0 if lam > 1e-6 else 0.0
            w_new = weights_at(x)
            changed = not np.allclose(w_new, w)
            w = w_new
            D, B, g, cost_new, _ = (
                _normal_equations(ep, x, noise, w, x0, p0) if changed else (Dt, Bt, gt, cost_t, 0)
            )
            improvement = (cost - cost_t) / max(cost, 1e-12)
            cost = cost_new
            if improvement < tol and not changed:
                break
        else:
            lam = 1e-4 if lam == 0.0 else lam * 10.0
            if lam > 1e4:
                break
    _, S = solve_block_tridiagonal(D, B, g, marginals=True)
    assert S is not None
    P = np.empty((N, R, NX, NX))
    for i in range(R):
        P[:, i] = S[:, i * NX:(i + 1) * NX, i * NX:(i + 1) * NX]
    return RecordedEstimate(x, P, w)


# --- the paper's estimator on the same epochs -------------------------------------------------
def filter_paper(ep: Epochs, noise: RecordedNoise, *, gate: float | None = None,
                 robust: bool = False) -> RecordedEstimate:
    """Appendix B's estimator (:func:`~tetherswarm.estimation.paper.localize_paper`) per epoch.

    Its preliminary estimate is its own previous estimate propagated by the odometry with
    the motion factors' covariance (x, y, theta only: Appendix B has no bias states); the
    epoch's readings, with the calibrated range scales, offsets and bearing biases removed,
    are its distance-bearing readings, with one sigma per epoch (the median of the readings'
    calibrated sigmas at their ranges: its model has a constant sigma). ``gate``: drop
    readings whose squared normalised innovation against the preliminary estimate (marginal
    covariances) exceeds it (None: none dropped, as Appendix B; with a gate, an estimate
    that became overconfident rejects every later reading and never recovers: measured on a
    synthetic log, errors of metres). ``robust``: the estimator's own Huber loss. The
    members read or seen at the epoch are re-estimated; the others keep their propagated
    estimate. ``P`` holds the estimator's reported covariances as they are (its bias-state
    blocks zero), which need not be positive definite.
    """
    from tetherswarm.estimation.belief import Belief
    from tetherswarm.estimation.paper import localize_paper
    from tetherswarm.estimation.types import LocalizerParams
    from tetherswarm.interface.swarm_io import Measurements
    from tetherswarm.models.sensing import SensingModel
    from tetherswarm.world import Landmark, World

    N, R = ep.n_epochs, ep.n_robots
    span = float(np.max(np.abs(ep.p_GL))) + 1e5 if len(ep.p_GL) else 1e5
    world = World.create((-span, -span, span, span), tuple(
        Landmark(f"L{j + 1}", np.asarray(p, dtype=float)) for j, p in enumerate(ep.p_GL)))
    params = LocalizerParams(method="paper", robust=robust)
    x0, p0 = _prior(ep, noise)
    X = x0[:, :3].copy()
    P = np.array([np.diag(p0[i, :3]) for i in range(R)])
    xs = np.zeros((N, R, NX))
    Ps = np.zeros((N, R, NX, NX))
    weights = np.zeros(len(ep.k))
    var = motion_variances(ep, noise)
    dts = np.diff(ep.t)
    starts = np.searchsorted(ep.k, np.arange(N + 1))
    for k in range(N):
        if k > 0:
            x5 = np.zeros((R, NX))
            x5[:, :3] = X
            xn, F = predict_motion(x5, ep.delta[k - 1], dts[k - 1], np.zeros((R, 2)))
            F3 = F[:, :3, :3]
            c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
            vx, vy, vt = var[k - 1].T
            Q = np.zeros((R, 3, 3))
            Q[:, 0, 0] = c * c * vx + s * s * vy
            Q[:, 1, 1] = s * s * vx + c * c * vy
            Q[:, 0, 1] = Q[:, 1, 0] = c * s * (vx - vy)
            Q[:, 2, 2] = vt
            X = xn[:, :3]
            P = F3 @ P @ F3.transpose(0, 2, 1) + Q
        a, b = starts[k], starts[k + 1]
        if b > a:
            rows = np.arange(a, b)
            xe = np.zeros((R, NX))
            xe[:, :3] = X
            ii, jj = ep.observer[rows], ep.subject_robot[rows]
            rob = jj >= 0
            res, Jo, Js, sig = _reading_terms(ep, rows, xe[ii], xe[np.where(rob, jj, 0)], noise)
            S = np.einsum("mai,mij,mbj->mab", Jo[:, :, :3], P[ii], Jo[:, :, :3]) + np.eye(2)
            S[rob] += np.einsum("mai,mij,mbj->mab", Js[rob][:, :, :3], P[jj[rob]],
                                Js[rob][:, :, :3])
            d2 = np.einsum("ma,ma->m", res, np.linalg.solve(S, res[..., None])[..., 0])
            ok = d2 <= (np.inf if gate is None else gate)
            weights[a:b] = ok
            if ok.any():
                zr, zb, subj = ep.z[rows, 0], ep.z[rows, 1], ep.subject[rows]
                scale, bias = _camera_terms(noise, ii, subj, zb)
                rc = (zr - noise.range_offset) / scale
                bc = wrap_angle(zb - bias)
                sensing = SensingModel(
                    sensing_range=1e9, var_distance=float(np.median(sig[ok, 0]) ** 2),
                    var_bearing_deg2=float(np.rad2deg(np.median(sig[ok, 1])) ** 2))
                ro, lo = ok & rob, ok & ~rob
                meas = Measurements.from_arrays(
                    ii[ro] + 1, jj[ro] + 1, rc[ro], bc[ro],
                    ii[lo] + 1, ep.landmark[rows][lo], rc[lo], bc[lo])
                # Member 0 is the paper's home base: none here, so it never takes part.
                prior = Belief(np.vstack([np.zeros((1, 3)), X]),
                               np.concatenate([np.zeros((1, 3, 3)), P]), np.zeros(R + 1))
                members = np.unique(np.concatenate([ii[ok], jj[ro]])) + 1
                est = localize_paper(meas, prior, world, sensing, params, members)
                upd = members - 1
                X[upd] = est.X_GM[members]
                P[upd] = est.cov[members]
        X[:, 2] = wrap_angle(X[:, 2])
        xs[k, :, :3] = X
        Ps[k, :, :3, :3] = P
    return RecordedEstimate(xs, Ps, weights)
