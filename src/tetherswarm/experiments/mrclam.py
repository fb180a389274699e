"""``tetherswarm experiment mrclam --data DIR``: swarm localization on a real MRCLAM run.

The experiment layer is the only one that reads the run's ground truth. It uses it twice:

- **calibration** (:func:`calibrate`): the noise model of odometry and readings, and the
  per-robot bearing biases, fitted against the truth on the first ``calibration`` seconds of
  the run only (the way a lab characterises a sensor);
- **scoring** (:func:`score`): every figure is computed on the rest of the run.

The estimators (:mod:`tetherswarm.estimation.recorded`) see only odometry, readings, the
landmark map and the initial poses. :func:`run_mrclam` runs dead reckoning, the paper's
estimator per epoch, the causal joint filter and the smoother with all landmarks known, then
the one-landmark question (each landmark in turn the only one whose readings are kept; robots
reach it through each other's readings) and returns a JSON-serialisable summary.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from tetherswarm.datasets.mrclam import MrclamLog, read_log
from tetherswarm.errors import TetherswarmError
from tetherswarm.estimation.recorded import (
    RecordedEstimate,
    RecordedInputs,
    RecordedNoise,
    dead_reckoning,
    filter_causal,
    filter_paper,
    make_epochs,
    relative,
    smooth,
)
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.models.sensing import SensingModel

FloatArray = NDArray[np.float64]

#: 95 % quantile of chi-square with 2 degrees of freedom: the position bound's level.
CHI2_2_95 = 5.991


# --- truth (experiment layer only) ------------------------------------------------------------
#: Longest gap [s] between ground-truth records across which the truth is interpolated.
MAX_TRUTH_GAP = 0.5


def truth_at(log: MrclamLog, t: FloatArray) -> FloatArray:
    """Ground-truth poses ``(len(t), R, 3)`` interpolated at ``t`` [s] (headings wrapped).

    NaN where the Vicon record has a gap longer than :data:`MAX_TRUTH_GAP` around ``t`` or
    ``t`` lies outside it (a robot out of the cameras' view): such instants are not scored.
    """
    t = np.asarray(t, dtype=float)
    out = np.empty((len(t), len(log.robots), 3))
    for i, r in enumerate(log.robots):
        g = r.groundtruth
        out[:, i, 0] = np.interp(t, g[:, 0], g[:, 1])
        out[:, i, 1] = np.interp(t, g[:, 0], g[:, 2])
        out[:, i, 2] = wrap_angle(np.interp(t, g[:, 0], np.unwrap(g[:, 3])))
        j = np.clip(np.searchsorted(g[:, 0], t), 1, len(g) - 1)
        gap = g[j, 0] - g[j - 1, 0]
        bad = (gap > MAX_TRUTH_GAP) | (t < g[0, 0]) | (t > g[-1, 0])
        out[bad, i] = np.nan
    return out


def inputs_from_log(
    log: MrclamLog, *, landmarks: Sequence[int] | None = None, reading_delay: float = 0.0,
    odometry_delay: float = 0.0,
) -> RecordedInputs:
    """Return what the estimators may see of ``log``: no ground truth but the initial poses.

    ``landmarks`` (subject numbers): keep only these as known references and drop the
    readings of all others (None: all). ``reading_delay`` [s] is subtracted from the
    readings' time stamps (a calibrated camera latency).
    """
    t_start = log.t_start
    keep = log.landmark_ids if landmarks is None else np.asarray(landmarks, dtype=np.int64)
    sel = np.isin(log.landmark_ids, keep)
    meas = []
    n = len(log.robots)
    for r in log.robots:
        m = r.measurements
        subj = m[:, 1].astype(np.int64)
        m = m[(subj >= 1) & ((subj <= n) | np.isin(subj, keep))].copy()
        m[:, 0] -= reading_delay
        meas.append(m)
    X0 = truth_at(log, np.array([t_start]))[0]
    if not np.isfinite(X0).all():
        raise TetherswarmError(f"--data: no ground truth at the start ({t_start:.2f} s) of "
                               f"robots {sorted(set(np.flatnonzero(~np.isfinite(X0[:, 0])) + 1))}")
    return RecordedInputs(
        odometry=tuple(r.odometry + np.array([odometry_delay, 0.0, 0.0]) for r in log.robots),
        measurements=tuple(meas),
        p_GL=log.p_GL[sel],
        landmark_ids=log.landmark_ids[sel],
        X_GR0=X0,
        t_start=t_start,
        t_end=log.t_end,
    )


# --- calibration ------------------------------------------------------------------------------
def _windows(
    gt: FloatArray, dr: FloatArray, dist: FloatArray, turn: FloatArray, lengths: Sequence[int],
    h: float,
) -> list[tuple[FloatArray, FloatArray, FloatArray, float, float]]:
    """Odometry's errors over non-overlapping windows of each length (in epochs).

    Returns per length: errors ``(w, 3)`` (along-track, lateral in the truth's frame at the
    window's start, heading), distances and rotations ``(w,)``, the window's duration [s] and
    its length (the weight of its likelihood).
    """
    out = []
    cd = np.concatenate([np.zeros((1, dist.shape[1])), np.cumsum(dist, 0)])
    ct = np.concatenate([np.zeros((1, turn.shape[1])), np.cumsum(turn, 0)])
    for L in lengths:
        idx = np.arange(0, gt.shape[0] - L, L)
        if not len(idx):
            continue
        e = relative(gt[idx], gt[idx + L]) - relative(dr[idx], dr[idx + L])
        e[..., 2] = wrap_angle(e[..., 2])
        out.append((e.reshape(-1, 3), (cd[idx + L] - cd[idx]).ravel(),
                    (ct[idx + L] - ct[idx]).ravel(), L * h, float(L)))
    return out


def _ou_growth(W: float, tau: float) -> float:
    """``g`` with ``Var(integral of an OU process over W) = sigma^2 W^2 g``: 1 for W << tau."""
    u = W / tau
    return float(2.0 * (u - 1.0 + np.exp(-u)) / u**2) if u > 1e-6 else 1.0


def _bounded(p: FloatArray, calibration: float) -> tuple[float, float, float, float]:
    """Map unconstrained parameters to (sigma <= 1, 1 s <= tau <= 10 calibration, q1, q2)."""
    sig = float(1.0 / (1.0 + np.exp(-p[0])))
    tau = float(1.0 + (10.0 * calibration - 1.0) / (1.0 + np.exp(-p[1])))
    return sig, tau, float(np.exp(p[2])), float(np.exp(p[3]))


def _window_nll(p: FloatArray, windows: list[Any], column: int, calibration: float) -> float:
    """Gaussian NLL of windowed odometry errors: white rates plus an integrated OU error.

    Heading (``column`` 2): ``q1 W + q2 rho + sigma^2 W^2 g(W / tau)`` (turn-rate bias);
    along-track (``column`` 0): ``q1 W + q2 s + sigma^2 s^2 g(W / tau)`` (speed-scale error).
    Windows of several lengths are scored together, each weighted by its length so that
    every scale counts the same data: the short ones pin the white part, the long ones the
    correlated one.
    """
    sig, tau, q1, q2 = _bounded(p, calibration)
    nll = 0.0
    for e, s, rho, W, weight in windows:
        y = e[:, column]
        if column == 2:
            v = q1 * W + q2 * rho + sig**2 * W**2 * _ou_growth(W, tau)
        else:
            v = q1 * W + q2 * s + sig**2 * s**2 * _ou_growth(W, tau)
        ok = np.isfinite(y)
        nll += weight * 0.5 * float(np.sum(np.log(v[ok]) + y[ok] ** 2 / v[ok]))
    return nll


def _gauss_nll(params: FloatArray, e: FloatArray, h: FloatArray, s: FloatArray) -> float:
    a, c = np.exp(params)
    v = a * h + c * s
    return float(0.5 * np.sum(np.log(v) + e * e / v))


def _robust_sigma(e: FloatArray) -> float:
    return float(1.4826 * np.median(np.abs(e - np.median(e)))) if len(e) else 0.0


def fit_odometry_delay(log: MrclamLog, t_cal: float, *, max_delay: float = 0.5) -> float:
    """Fit the lag [s] of the true turn rate behind the logged one on ``[t_start, t_cal)``.

    Grid search (10 ms) of the shift minimising the squared difference between the
    ground truth's turn rate (smoothed over 0.2 s) and the shifted odometry's, all robots.
    """
    tg = np.arange(log.t_start + max_delay, t_cal, 0.02)
    if len(tg) < 50:
        return 0.0
    lags = np.arange(-max_delay, max_delay + 1e-9, 0.01)
    cost = np.zeros(len(lags))
    kernel = np.ones(10) / 10.0
    for r in log.robots:
        g = r.groundtruth
        wg = np.convolve(np.gradient(np.interp(tg, g[:, 0], np.unwrap(g[:, 3])), tg), kernel,
                         "same")
        o = r.odometry
        for q, lag in enumerate(lags):
            j = np.clip(np.searchsorted(o[:, 0], tg - lag, side="right") - 1, 0, len(o) - 1)
            wo = np.where(tg - lag < o[0, 0], 0.0, o[j, 2])
            cost[q] += float(np.sum((wg - wo)[5:-5] ** 2))
    return float(lags[int(np.argmin(cost))])


def _slice_score(
    est: RecordedEstimate, truth: FloatArray, settle: NDArray[np.bool_]
) -> tuple[float, float]:
    """Mean ``log det P + NEES`` of the position errors over ``settle`` epochs, and mean NEES."""
    e = (est.x[settle, :, :2] - truth[settle, :, :2]).reshape(-1, 2)
    P = est.P[settle, :, :2, :2].reshape(-1, 2, 2)
    ok = np.isfinite(e).all(axis=1)
    nees = np.einsum("ka,kab,kb->k", e[ok], np.linalg.inv(P[ok]), e[ok])
    return float(np.mean(np.log(np.linalg.det(P[ok])) + nees)), float(np.mean(nees))


def calibrate(
    log: MrclamLog, *, step: float = 0.25, calibration: float = 120.0,
    motion_inflations: Sequence[float] = (1.0, 3.0, 10.0, 30.0, 100.0),
    reading_inflations: Sequence[float] = (1.0, 1.5, 2.0, 3.0),
) -> tuple[RecordedNoise, dict[str, Any]]:
    """Fit the noise model against ground truth on ``[t_start, t_start + calibration)`` only.

    The odometry's lag, its noise rates and turn-rate bias process, the readings' delay,
    sigmas, range scale and bearing biases are fitted first; then the pair of factors (on the
    odometry's variances, ``motion_inflations``, and on the readings' sigmas,
    ``reading_inflations``) under which the causal filter's errors on the slice are most
    likely. Returns the model and a report (sample counts, outlier fraction, scores).
    """
    t_cal = log.t_start + calibration
    odometry_delay = fit_odometry_delay(log, t_cal)
    ep = make_epochs(inputs_from_log(log, odometry_delay=odometry_delay), step)
    kc = int(np.searchsorted(ep.t, t_cal, side="left"))
    if kc < 8:
        raise TetherswarmError(f"--calibration: {calibration} s holds fewer than 8 epochs")
    gt = truth_at(log, ep.t[:kc])
    d_gt = relative(gt[:-1], gt[1:])
    d_gt[..., 2] = wrap_angle(d_gt[..., 2])
    delta = ep.delta[: kc - 1]
    h = float(np.median(np.diff(ep.t)))
    e = d_gt - delta
    e[..., 2] = wrap_angle(e[..., 2])
    dist, turn = ep.dist[: kc - 1], ep.turn[: kc - 1]
    # Heading (turn-rate bias) and along-track (speed-scale error): white rates plus a
    # first-order Gauss-Markov error, by maximum likelihood on windows of 0.25-16 s (see
    # _window_nll); lateral: white rates on single epochs (its growth over longer windows
    # comes from the heading, which the filter propagates). A Vicon glitch (beyond 8 robust
    # sigma on one epoch) makes that epoch's windows missing.
    dr = dead_reckoning(ep)[:kc]
    bad = np.zeros(e.shape[:2], bool)
    for c in range(3):
        bad |= np.abs(e[..., c]) > 8.0 * _robust_sigma(e[..., c].ravel()) + 1e-6
    gt_m = gt.copy()
    gt_m[1:][bad] = np.nan
    lengths = [L for L in (1, 4, 16, 64) if L * h <= calibration / 4]
    windows = _windows(gt_m, dr, dist, turn, lengths, h)
    fits = {}
    for column, q0 in ((2, (1e-4, 1e-3)), (0, (1.0, 0.5))):
        p0 = np.array([-3.0, -3.0, np.log(q0[0]), np.log(q0[1])])
        f = minimize(_window_nll, p0, args=(windows, column, calibration), method="Nelder-Mead",
                     options={"maxiter": 3000, "xatol": 1e-4, "fatol": 1e-4})
        fits[column] = (_bounded(f.x, calibration), bool(f.success))
    (sb, tau, qt, qr), heading_ok = fits[2]
    (ss, tau_s, xt, xd), along_ok = fits[0]
    one = next(w for w in windows if w[4] == 1.0)
    ey = one[0][:, 1]
    ok = np.isfinite(ey)
    f = minimize(_gauss_nll, np.log([1.0, 0.1]),
                 args=(ey[ok], np.full(ok.sum(), one[3]), one[1][ok]),
                 method="Nelder-Mead", options={"maxiter": 400})
    yt, yd = np.exp(f.x)
    readings = _calibrate_readings(log, t_cal)
    noise = RecordedNoise(
        x_time=xt, x_dist=xd, y_time=float(yt), y_dist=float(yd),
        theta_time=qt, theta_turn=qr, bias_sigma=sb, bias_tau=tau,
        speed_sigma=ss, speed_tau=tau_s,
        odometry_delay=odometry_delay, **readings.pop("fields"),
    )
    # Consistency: the factors on the odometry's variances and the readings' sigmas under
    # which the causal filter's position error on the slice is most likely (the mean of
    # log det P + NEES over the slice's epochs after the first 20 s: a proper score, which
    # rewards both accuracy and a bound that means what it says).
    inputs_cal = inputs_from_log(log, reading_delay=noise.reading_delay,
                                 odometry_delay=odometry_delay)
    ep_cal = make_epochs(dataclasses.replace(inputs_cal, t_end=min(t_cal, log.t_end)), step)
    truth_cal = truth_at(log, ep_cal.t)
    settle = ep_cal.t >= log.t_start + min(20.0, calibration / 4)
    scores = {}
    for km in motion_inflations:
        for kr in reading_inflations:
            est = filter_causal(ep_cal, dataclasses.replace(
                noise, motion_inflation=km, reading_inflation=kr))
            scores[(km, kr)] = _slice_score(est, truth_cal, settle)
    km, kr = min(scores, key=lambda q: scores[q][0])
    noise = dataclasses.replace(noise, motion_inflation=float(km), reading_inflation=float(kr))
    # The smoother uses every reading twice as hard (past and future): the same score, on
    # its own errors over the slice, picks its factor on the readings' sigmas.
    causal_cal = filter_causal(ep_cal, noise)
    smoother_scores = {}
    for kr in sorted({*reading_inflations, 2.0 * max(reading_inflations)}):
        est = smooth(ep_cal, dataclasses.replace(noise, reading_inflation=kr), causal_cal.x)
        smoother_scores[kr] = _slice_score(est, truth_cal, settle)
    smoother_kr = min(smoother_scores, key=lambda q: smoother_scores[q][0])
    noise = dataclasses.replace(noise, smoother_reading_inflation=float(smoother_kr))
    report = {
        "calibration_s": calibration,
        "slice_score_nees_by_inflation": {f"{a}x{b}": v for (a, b), v in scores.items()},
        "slice_score_nees_smoother": {str(k): v for k, v in smoother_scores.items()},
        "epochs": int(kc),
        **readings,
        "odometry_fits_converged": heading_ok and along_ok,
    }
    return noise, report


def _reading_residuals(log: MrclamLog, t_lo: float, t_hi: float) -> dict[str, FloatArray]:
    """Residuals of the readings in ``[t_lo, t_hi)`` against the truth at their instants."""
    R = len(log.robots)
    lm_index = {int(s): j for j, s in enumerate(log.landmark_ids)}
    cols: dict[str, list[FloatArray]] = {
        k: [] for k in ("obs", "subj", "r", "er", "eb", "w", "zb")}
    for i, rl in enumerate(log.robots):
        m = rl.measurements
        m = m[(m[:, 0] >= t_lo) & (m[:, 0] < t_hi) & (m[:, 1] >= 1) & (m[:, 1] != i + 1)]
        if not len(m):
            continue
        allp = truth_at(log, m[:, 0])
        Xo = allp[:, i]
        subj = m[:, 1].astype(np.int64)
        robot = subj <= R
        p_s = np.empty((len(m), 2))
        p_s[robot] = allp[np.flatnonzero(robot), subj[robot] - 1, :2]
        p_s[~robot] = log.p_GL[[lm_index[int(v)] for v in subj[~robot]]]
        d = p_s - Xo[:, :2]
        rt = np.hypot(d[:, 0], d[:, 1])
        bt = np.arctan2(d[:, 1], d[:, 0]) - Xo[:, 2]
        g = rl.groundtruth
        th = np.unwrap(g[:, 3])
        w = np.interp(m[:, 0], (g[1:, 0] + g[:-1, 0]) / 2, np.diff(th) / np.diff(g[:, 0]))
        fin = np.isfinite(rt) & np.isfinite(bt)
        for k, v in (("obs", np.full(len(m), i)), ("subj", subj), ("r", rt),
                     ("er", m[:, 2] - rt), ("eb", wrap_angle(m[:, 3] - bt)), ("w", w),
                     ("zb", m[:, 3])):
            cols[k].append(np.asarray(v, dtype=float)[fin])
    if not cols["r"]:
        raise TetherswarmError("calibration: no readings in the calibration slice")
    return {k: np.concatenate(v) for k, v in cols.items()}


def _ridge(A: FloatArray, y: FloatArray, w: FloatArray, prior: FloatArray
           ) -> tuple[FloatArray, FloatArray]:
    """Weighted least squares with independent zero-mean priors (inf: none); mean, variances."""
    H = A.T @ (A * w[:, None])
    fin = np.isfinite(prior)
    H[np.flatnonzero(fin), np.flatnonzero(fin)] += 1.0 / prior[fin] ** 2
    Hi = np.linalg.inv(H + 1e-12 * np.eye(len(H)))
    return Hi @ (A.T @ (w * y)), np.diag(Hi).copy()


def _calibrate_readings(log: MrclamLog, t_cal: float) -> dict[str, Any]:
    """Range and bearing models of the readings in the calibration slice.

    Bearing: ``z - b_true = beta[observer] + gamma[subject] + delay * omega + noise``;
    range: ``z - r_true = (scale + alpha[subject]) * r + offset + noise``, the subject terms
    with a zero-mean prior whose spread is estimated from the subjects themselves
    (empirical Bayes), so that a subject seen rarely is shrunk to the common model and keeps
    that spread as its uncertainty. Sigmas (constant plus proportional to range, robots and
    landmarks apart) by maximum likelihood on the inliers; outliers beyond chi2_2 99.9 %.
    """
    res = _reading_residuals(log, log.t_start, t_cal)
    R = len(log.robots)
    n_subj = R + len(log.landmark_ids)
    obs = res["obs"].astype(int)
    subj = res["subj"].astype(int)
    rt, er, eb, w, zb = res["r"], res["er"], res["eb"], res["w"], res["zb"]
    robot = subj <= R
    n = len(rt)
    inl = (np.abs(eb - np.median(eb)) < 5 * _robust_sigma(eb)) & (
        np.abs(er - np.median(er)) < 5 * _robust_sigma(er))
    sr = {True: [_robust_sigma(er[robot]) if robot.any() else 50.0, 0.0],
          False: [_robust_sigma(er[~robot]) if (~robot).any() else 50.0, 0.0]}
    sbear = {True: _robust_sigma(eb[robot]) if robot.any() else 0.01,
             False: _robust_sigma(eb[~robot]) if (~robot).any() else 0.01}
    prior_g, prior_a = 0.01, 0.02
    # Columns: bearing = observer biases | subject offsets | delay | distortion (b, b^3);
    # range = subject scales | scale | offset | bearing-dependent scale (b, b^2, b^4) * r
    # | observer scales,
    # b the reading's measured bearing (what the estimator has at run time).
    nb = R + n_subj
    Ab = np.zeros((n, nb + 3))
    Ab[np.arange(n), obs] = 1.0
    Ab[np.arange(n), R + subj - 1] = 1.0
    Ab[:, nb] = w
    Ab[:, nb + 1] = zb
    Ab[:, nb + 2] = zb**3
    Ar = np.zeros((n, n_subj + 5 + R))
    Ar[np.arange(n), subj - 1] = rt
    Ar[:, n_subj] = rt
    Ar[:, n_subj + 1] = 1.0
    Ar[:, n_subj + 2] = rt * zb
    Ar[:, n_subj + 3] = rt * zb**2
    Ar[:, n_subj + 4] = rt * zb**4
    Ar[np.arange(n), n_subj + 5 + obs] = rt
    for _ in range(5):
        sig_b = np.where(robot, sbear[True], sbear[False])
        sig_r = np.where(robot, sr[True][0] + sr[True][1] * rt, sr[False][0] + sr[False][1] * rt)
        # The observer's bias needs no prior; one subject term is fixed by the prior alone.
        pb = np.concatenate([np.full(R, 0.1), np.full(n_subj, prior_g), [np.inf] * 3])
        cb, vb = _ridge(Ab[inl], eb[inl], 1.0 / sig_b[inl] ** 2, pb)
        pr = np.concatenate([np.full(n_subj, prior_a), [np.inf] * 5, np.full(R, 0.05)])
        cr, vr = _ridge(Ar[inl], er[inl], 1.0 / sig_r[inl] ** 2, pr)
        seen = np.bincount(subj[inl] - 1, minlength=n_subj) >= 10
        g, a = cb[R:R + n_subj], cr[:n_subj]
        if seen.sum() >= 3:
            prior_g = float(np.sqrt(max(float(np.mean(g[seen] ** 2)), 1e-6)))
            prior_a = float(np.sqrt(max(float(np.mean(a[seen] ** 2)), 1e-6)))
        eb_c = eb - Ab @ cb
        er_c = er - Ar @ cr
        for kind in (True, False):
            sel = inl & (robot == kind)
            if sel.sum() < 10:
                continue
            sbear[kind] = _robust_sigma(eb_c[sel])
            rr, ee = rt[sel], er_c[sel]

            def nll(p: FloatArray, rr: FloatArray = rr, ee: FloatArray = ee) -> float:
                s = np.exp(p[0]) + np.exp(p[1]) * rr
                return float(np.sum(np.log(s) + 0.5 * (ee / s) ** 2))

            f = minimize(nll, np.log([max(sr[kind][0], 1.0), max(sr[kind][1], 1e-3)]),
                         method="Nelder-Mead")
            sr[kind] = [float(v) for v in np.exp(f.x)]
        sig_b = np.where(robot, sbear[True], sbear[False])
        sig_r = np.where(robot, sr[True][0] + sr[True][1] * rt, sr[False][0] + sr[False][1] * rt)
        inl = (eb_c / sig_b) ** 2 + (er_c / sig_r) ** 2 <= 13.8
    # Each robot's camera: the factor on the pooled sigmas that its inliers' normalised
    # residuals call for (root mean square; 1 for a robot with fewer than 30 inliers).
    f_r, f_b = np.ones(R), np.ones(R)
    for i in range(R):
        sel = inl & (obs == i)
        if sel.sum() >= 30:
            f_r[i] = float(np.sqrt(np.mean((er_c[sel] / sig_r[sel]) ** 2)))
            f_b[i] = float(np.sqrt(np.mean((eb_c[sel] / sig_b[sel]) ** 2)))
    fields = {
        "observer_range_sigma": tuple(float(v) for v in f_r),
        "observer_bearing_sigma": tuple(float(v) for v in f_b),
        "range_sigma0": sr[False][0], "range_sigma_slope": sr[False][1],
        "robot_range_sigma0": sr[True][0], "robot_range_sigma_slope": sr[True][1],
        "range_scale": float(cr[n_subj]), "range_offset": float(cr[n_subj + 1]),
        "range_scale_bearing": tuple(float(v) for v in cr[n_subj + 2:n_subj + 5]),
        "observer_range_scale": tuple(float(v) for v in cr[n_subj + 5:]),
        "bearing_distortion": tuple(float(v) for v in cb[nb + 1:]),
        "bearing_sigma": float(sbear[False]), "robot_bearing_sigma": float(sbear[True]),
        "bearing_bias": tuple(float(v) for v in cb[:R]),
        "subject_range_scale": tuple(float(v) for v in cr[:n_subj]),
        "subject_bearing_bias": tuple(float(v) for v in cb[R:R + n_subj]),
        "subject_scale_sigma": tuple(float(np.sqrt(v)) for v in vr[:n_subj]),
        "subject_bearing_sigma": tuple(float(np.sqrt(v)) for v in vb[R:R + n_subj]),
        "reading_delay": float(cb[nb]),
    }
    return {
        "fields": fields,
        "readings": int(n),
        "reading_outlier_fraction": float(np.mean(~inl)),
        "subject_scale_spread": prior_a,
        "subject_bearing_spread": prior_g,
    }


def for_smoother(noise: RecordedNoise) -> RecordedNoise:
    """Return the noise model the smoother runs with (its own factor on reading sigmas)."""
    return dataclasses.replace(noise, reading_inflation=noise.smoother_reading_inflation)


# --- scoring ----------------------------------------------------------------------------------
def score(
    t: FloatArray, truth: FloatArray, X: FloatArray, P: FloatArray | None, t_eval: float
) -> list[dict[str, float | None]]:
    """Per robot: RMSE, errors at 60 s / 300 s after ``t_eval`` and at the end, NEES, coverage.

    ``X`` (N, R, >=3) estimates, ``P`` (N, R, >=2, >=2) covariances (None: no bound).
    Epochs without ground truth (NaN in ``truth``) are left out, robot by robot.
    """
    out = []
    for i in range(truth.shape[1]):
        ev = (t >= t_eval) & np.isfinite(truth[:, i, 0])
        e = X[ev, i, :2] - truth[ev, i, :2]
        eh = wrap_angle(X[ev, i, 2] - truth[ev, i, 2])
        en = np.hypot(e[:, 0], e[:, 1])
        te = t[ev]

        def at(dt: float, en: FloatArray = en, te: FloatArray = te) -> float | None:
            if te[-1] < te[0] + dt:
                return None
            return float(en[np.searchsorted(te, te[0] + dt)])

        row: dict[str, float | None] = {
            "robot": float(i + 1),
            "rmse_position_mm": float(np.sqrt(np.mean(en**2))),
            "rmse_heading_rad": float(np.sqrt(np.mean(eh**2))),
            "error_60s_mm": at(60.0),
            "error_300s_mm": at(300.0),
            "error_end_mm": float(en[-1]),
            "nees_position": None,
            "coverage95": None,
            "invalid_bound_fraction": None,
            "nees_position_median": None,
        }
        if P is not None:
            # A position covariance that is not positive definite is no bound: its epoch
            # counts as not covered and is left out of the NEES mean.
            # (Numerically singular counts as not positive definite: smallest eigenvalue at
            # most 1e-12 of the largest.)
            Pp = P[ev, i, :2, :2]
            w, V = np.linalg.eigh(0.5 * (Pp + Pp.transpose(0, 2, 1)))
            pd = np.isfinite(w).all(axis=1) & (w[:, 0] > 1e-12 * np.abs(w[:, 1]))
            w = np.where(pd[:, None], w, 1.0)
            nees = np.sum(np.einsum("kab,ka->kb", V, e) ** 2 / w, axis=1)
            row["nees_position"] = float(np.mean(nees[pd])) if pd.any() else None
            row["nees_position_median"] = float(np.median(nees[pd])) if pd.any() else None
            row["coverage95"] = float(np.mean(pd & (nees <= CHI2_2_95)))
            row["invalid_bound_fraction"] = float(np.mean(~pd))
        out.append(row)
    return out


def _mean_row(rows: list[dict[str, float | None]]) -> dict[str, float | None]:
    keys = [k for k in rows[0] if k != "robot"]
    mean: dict[str, float | None] = {}
    for k in keys:
        vals = [r[k] for r in rows if r[k] is not None]
        mean[k] = float(np.mean(vals)) if vals else None  # type: ignore[arg-type]
    return mean


# --- the experiment ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class MrclamOptions:
    """Options of :func:`run_mrclam`.

    Parameters
    ----------
    step : float
        Epoch length [s].
    calibration : float
        Length [s] of the calibration slice at the start of the run.
    one_landmark : bool
        Also run the one-landmark sweep (each of the 15 landmarks in turn).
    sweep_smoother : bool
        Run the smoother in the one-landmark sweep too (the causal filter always runs; off
        by default to keep a run to a few minutes on a shared machine).
    """

    step: float = 0.25
    calibration: float = 120.0
    one_landmark: bool = True
    sweep_smoother: bool = False


@dataclasses.dataclass
class MrclamRun:
    """Everything :func:`run_mrclam` computed (the summary plus arrays for the pictures)."""

    summary: dict[str, Any]
    t: FloatArray
    truth: FloatArray
    estimates: dict[str, tuple[FloatArray, FloatArray | None]]
    t_eval: float


def _noise_report(noise: RecordedNoise) -> dict[str, Any]:
    d = dataclasses.asdict(noise)
    d["bearing_bias"] = list(noise.bearing_bias)
    return d


def run_mrclam(data: str | Path | MrclamLog, options: MrclamOptions | None = None) -> MrclamRun:
    """Run the whole study on one MRCLAM run (a folder, or a log already read)."""
    opt = MrclamOptions() if options is None else options
    t_begin = time.perf_counter()
    log = data if isinstance(data, MrclamLog) else read_log(data)
    if log.t_end - log.t_start <= opt.calibration + 10.0 * opt.step:
        raise TetherswarmError(
            f"--data: the run lasts {log.t_end - log.t_start:.1f} s, too short for a "
            f"{opt.calibration} s calibration slice and an evaluation part"
        )
    t_eval = log.t_start + opt.calibration
    noise, cal_report = calibrate(log, step=opt.step, calibration=opt.calibration)
    delays = {"reading_delay": noise.reading_delay, "odometry_delay": noise.odometry_delay}
    ep = make_epochs(inputs_from_log(log, reading_delay=delays["reading_delay"],
                                     odometry_delay=delays["odometry_delay"]), opt.step)
    truth = truth_at(log, ep.t)
    timings: dict[str, float] = {}
    estimates: dict[str, tuple[FloatArray, FloatArray | None]] = {}

    def timed(name: str, fn: Any) -> Any:
        t0 = time.perf_counter()
        v = fn()
        timings[name] = round(time.perf_counter() - t0, 2)
        return v

    estimates["dead_reckoning"] = (timed("dead_reckoning", lambda: dead_reckoning(ep)), None)
    pp: RecordedEstimate = timed("paper", lambda: filter_paper(ep, noise))
    estimates["paper"] = (pp.x, pp.P)
    causal: RecordedEstimate = timed("joint_causal", lambda: filter_causal(ep, noise))
    estimates["joint_causal"] = (causal.x, causal.P)
    sm: RecordedEstimate = timed("joint_smoother",
                                 lambda: smooth(ep, for_smoother(noise), causal.x))
    estimates["joint_smoother"] = (sm.x, sm.P)
    results: dict[str, Any] = {}
    for name, (X, P) in estimates.items():
        rows = score(ep.t, truth, X, P, t_eval)
        results[name] = {"robots": rows, "mean": _mean_row(rows)}
    sweep: dict[str, Any] = {}
    if opt.one_landmark:
        for lid in log.landmark_ids:
            inp1 = inputs_from_log(log, landmarks=[int(lid)], reading_delay=delays["reading_delay"],
                                   odometry_delay=delays["odometry_delay"])
            ep1 = make_epochs(inp1, opt.step)
            c1 = filter_causal(ep1, noise)
            entry: dict[str, Any] = {"readings": len(ep1.k)}
            r1 = score(ep1.t, truth, c1.x, c1.P, t_eval)
            entry["joint_causal"] = {"robots": r1, "mean": _mean_row(r1)}
            if opt.sweep_smoother:
                s1 = smooth(ep1, for_smoother(noise), c1.x)
                r2 = score(ep1.t, truth, s1.x, s1.P, t_eval)
                entry["joint_smoother"] = {"robots": r2, "mean": _mean_row(r2)}
            sweep[str(int(lid))] = entry
    sensing = SensingModel()
    summary = {
        "experiment": "mrclam",
        "run": log.name,
        "epochs": int(ep.n_epochs),
        "step_s": opt.step,
        "t_eval_s": t_eval - log.t_start,
        "duration_s": log.t_end - log.t_start,
        "readings": len(ep.k),
        "misread_dropped": [r.misread for r in log.robots],
        "calibration": cal_report,
        "noise_fitted": _noise_report(noise),
        "sensing_model_defaults": {
            "sigma_distance_mm": sensing.sigma_distance,
            "sigma_bearing_rad": sensing.sigma_bearing,
            "sensing_range_mm": sensing.sensing_range,
        },
        "paper": "all landmarks only: Appendix B per epoch (estimation.recorded.filter_paper)",
        "all_landmarks": results,
        "one_landmark": sweep,
        "seconds": timings | {"total": round(time.perf_counter() - t_begin, 2)},
    }
    return MrclamRun(summary, ep.t, truth, estimates, t_eval)


def write_summary(run: MrclamRun, out: Path) -> Path:
    """Write ``out/summary.json``; return its path."""
    out.mkdir(parents=True, exist_ok=True)
    p = out / "summary.json"
    p.write_text(json.dumps(run.summary, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    return p




ESTIMATOR_ROWS = ("dead_reckoning", "paper", "joint_causal", "joint_smoother")


def format_table(summary: dict[str, Any]) -> str:
    """Plain-text tables of the summary (per robot and the team mean; the one-landmark sweep)."""
    lines = [f"MRCLAM {summary['run']}: evaluation after {summary['t_eval_s']:.0f} s of "
             f"{summary['duration_s']:.0f} s, {summary['epochs']} epochs of "
             f"{summary['step_s']} s, {summary['readings']} readings"]
    head = (f"{'estimator':<16}{'robot':>6}{'RMSE mm':>9}{'head rad':>9}{'e60 mm':>8}"
            f"{'e300 mm':>9}{'end mm':>8}{'NEES':>9}{'median':>7}{'cov95':>7}{'bad P':>7}")

    def fmt(v: float | None, spec: str) -> str:
        return format("-", f">{spec.split('.')[0]}") if v is None else format(v, spec)

    def block(title: str, results: dict[str, Any]) -> None:
        lines.append(title)
        lines.append(head)
        for name, res in results.items():
            for r in [*res["robots"], {"robot": None, **res["mean"]}]:
                who = "mean" if r["robot"] is None else str(int(r["robot"]))
                lines.append(
                    f"{name:<16}{who:>6}{fmt(r['rmse_position_mm'], '9.1f')}"
                    f"{fmt(r['rmse_heading_rad'], '9.3f')}{fmt(r['error_60s_mm'], '8.0f')}"
                    f"{fmt(r['error_300s_mm'], '9.0f')}{fmt(r['error_end_mm'], '8.0f')}"
                    f"{fmt(r['nees_position'], '9.3g')}{fmt(r['nees_position_median'], '7.2f')}"
                    f"{fmt(r['coverage95'], '7.3f')}{fmt(r['invalid_bound_fraction'], '7.3f')}")

    block("all 15 landmarks known", summary["all_landmarks"])
    if summary["one_landmark"]:
        lines.append("one landmark known (team mean per landmark)")
        lines.append(f"{'landmark':>8}{'readings':>9}{'estimator':>16}{'RMSE mm':>9}"
                     f"{'worst mm':>9}{'NEES':>7}{'cov95':>7}")
        for lid, entry in summary["one_landmark"].items():
            for name in ("joint_causal", "joint_smoother"):
                if name not in entry:
                    continue
                m = entry[name]["mean"]
                worst = max(r["rmse_position_mm"] for r in entry[name]["robots"])
                lines.append(f"{lid:>8}{entry['readings']:>9}{name:>16}"
                             f"{fmt(m['rmse_position_mm'], '9.0f')}{worst:9.0f}"
                             f"{fmt(m['nees_position'], '7.2f')}{fmt(m['coverage95'], '7.3f')}")
    n = summary["noise_fitted"]
    d = summary["sensing_model_defaults"]
    lines.append(
        "fitted on the calibration slice: range sigma "
        f"{n['range_sigma0']:.0f} mm + {n['range_sigma_slope']:.3f} r (landmarks), "
        f"{n['robot_range_sigma0']:.0f} mm + {n['robot_range_sigma_slope']:.3f} r (robots); "
        f"bearing sigma {n['bearing_sigma']:.4f} / {n['robot_bearing_sigma']:.4f} rad; "
        f"bearing biases {[round(b, 4) for b in n['bearing_bias']]} rad; odometry lag "
        f"{n['odometry_delay']:.2f} s, reading delay {n['reading_delay']:.3f} s; inflation "
        f"x{n['motion_inflation']:g} (odometry variances), x{n['reading_inflation']:g} "
        f"(reading sigmas). Sensing model defaults: {d['sigma_distance_mm']:.3f} mm, "
        f"{d['sigma_bearing_rad']:.4f} rad.")
    return "\n".join(lines)


def run_command(data: Path | None, out: Path, *, plot: bool = True, dry_run: bool = False,
                options: MrclamOptions | None = None) -> MrclamRun | None:
    """``tetherswarm experiment mrclam --data DIR``: run, print, write summary and pictures.

    ``dry_run``: read and check the folder, then stop (returns None).
    """
    import typer

    if data is None:
        raise TetherswarmError("--data: the mrclam experiment needs the folder of an MRCLAM run")
    if dry_run:
        log = read_log(data)
        typer.echo(f"dry run: mrclam: {data} read ({len(log.robots)} robots, "
                   f"{log.t_end - log.t_start:.0f} s, "
                   f"{sum(len(r.measurements) for r in log.robots)} readings); nothing computed")
        return None
    run = run_mrclam(data, options)
    typer.echo(format_table(run.summary))
    path = write_summary(run, out)
    typer.echo(f"summary: {path} ({run.summary['seconds']['total']:.0f} s)")
    if plot:
        from tetherswarm.plotting.mrclam import plot_errors, plot_trajectories

        typer.echo(f"figure: {plot_trajectories(run, out / 'mrclam-trajectories.png')}")
        typer.echo(f"figure: {plot_errors(run, out / 'mrclam-errors.png')}")
    return run
