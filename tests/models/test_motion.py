"""Motion model: exact noiseless execution, noise statistics and the exact error moments.

The simulator-level motion properties (guards, obstacle contact, members that are not
commanded or have failed) are in ``tests/test_simulation.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tetherswarm.geometry.se2 import rot2, wrap_angle
from tetherswarm.models.motion import (
    MotionModel,
    MotionNoise,
    arc_integrals,
    command_noise,
    command_to,
)

coord = st.floats(-2000, 2000, allow_nan=False)
heading = st.floats(-10, 10, allow_nan=False)

SMALL = MotionNoise(
    k_turn=0.01, sigma_turn0=np.deg2rad(0.3), k_dist=0.01, k_drift=np.deg2rad(0.5) / 100.0
)


def recover_errors(
    X0: np.ndarray, turn: float, distance: float, X1: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Turn error, distance error and heading drift that turn ``X0`` into ``X1``, exactly.

    The straight leg is an arc whose chord points half-way through the drift, so the chord
    direction and the end heading separate the turn from the drift.
    """
    delta = X1[:, :2] - X0[:, :2]
    chord_dir = np.arctan2(delta[:, 1], delta[:, 0])
    drift = 2.0 * wrap_angle(X1[:, 2] - chord_dir)
    turn_true = wrap_angle(chord_dir - 0.5 * drift - X0[:, 2])
    s_true = np.hypot(delta[:, 0], delta[:, 1]) / np.sinc(0.5 * drift / np.pi)
    return wrap_angle(turn_true - turn), s_true - distance, drift


@settings(max_examples=80, deadline=None)
@given(st.tuples(coord, coord, heading), st.tuples(coord, coord))
def test_noiseless_command_lands_exactly_on_goal(X, goal) -> None:
    X0 = np.array([X])
    g = np.array([goal])
    turn, distance = command_to(X0, g)
    scale = 1e-9 * max(1.0, float(np.abs(X0[0, :2]).max()), float(np.abs(g).max()))
    model = MotionModel()  # nominal() ignores the noise
    X1 = model.nominal(X0, turn, distance)
    assert np.allclose(X1[:, :2], g, atol=scale)
    # realise() with zero draws is the nominal motion, noisy parameters or not.
    assert np.allclose(model.realise(X0, turn, distance, np.zeros((1, 3))), X1, atol=1e-9)
    noiseless = MotionModel(MotionNoise.noiseless())
    assert np.allclose(
        noiseless.sample(X0, turn, distance, rng=np.random.default_rng(0)), X1, atol=1e-9
    )
    if distance[0] > 0:
        # The end heading points along the move.
        d = g[0] - X0[0, :2]
        assert abs(wrap_angle(X1[0, 2] - np.arctan2(d[1], d[0]))) <= 1e-9
    else:
        assert turn[0] == 0.0 and X1[0, 2] == pytest.approx(float(wrap_angle(X0[0, 2])))


def test_command_to_is_turn_then_distance() -> None:
    X0 = np.array([[10.0, 20.0, np.pi / 2], [0.0, 0.0, 0.0], [5.0, 5.0, 3.0]])
    goals = np.array([[10.0, 120.0], [-30.0, 0.0], [5.0, 5.0]])
    turn, distance = command_to(X0, goals)
    assert turn == pytest.approx([0.0, -np.pi, 0.0])
    assert distance == pytest.approx([100.0, 30.0, 0.0])


def test_partial_turn_progress_rotates_in_place() -> None:
    model = MotionModel()
    X0 = np.array([[5.0, -3.0, 0.2]])
    X = model.realise(X0, [1.0], [0.0], np.zeros((1, 3)), turn_progress=0.25)
    assert np.allclose(X, [[5.0, -3.0, 0.45]])


def test_noise_statistics_match_the_model() -> None:
    rng = np.random.default_rng(11)
    model = MotionModel()  # the calibrated defaults
    noise = model.noise
    n = 20_000
    turn, distance = 1.2, 250.0
    X0 = np.tile([100.0, -50.0, 0.4], (n, 1))
    X1 = model.sample(X0, np.full(n, turn), np.full(n, distance), rng=rng)
    e_turn, e_dist, drift = recover_errors(X0, turn, distance, X1)
    for err, sigma in [
        (e_turn, noise.k_turn * abs(turn) + noise.sigma_turn0),
        (e_dist, noise.k_dist * distance),
        (drift, noise.k_drift * distance),
    ]:
        assert abs(err.mean()) <= 4 * sigma / np.sqrt(n)
        assert abs(err.std(ddof=1) - sigma) <= 4 * sigma / np.sqrt(n)
    # The three errors are independent.
    corr = np.corrcoef([e_turn, e_dist, drift])
    assert np.all(np.abs(corr[np.triu_indices(3, 1)]) <= 4 / np.sqrt(n))


def test_early_stop_has_the_errors_of_the_distance_driven() -> None:
    rng = np.random.default_rng(5)
    model = MotionModel()
    n = 200
    X0 = rng.uniform(-100, 100, size=(n, 3))
    turn = rng.uniform(-2, 2, size=n)
    z = model.draw(n, rng=rng)
    full, part = 300.0, 120.0
    _, e_full, drift_full = recover_errors(X0, 0, 0, model.realise(X0, turn, np.full(n, full), z))
    _, e_part, drift_part = recover_errors(X0, 0, 0, model.realise(X0, turn, np.full(n, part), z))
    # Errors are fixed multiples of the progress: (s_true - 0) scales with the odometer.
    assert np.allclose(e_part / e_full, part / full, rtol=1e-9)
    assert np.allclose(drift_part, drift_full * part / full, atol=1e-12)


def whitened(empirical: np.ndarray, model: np.ndarray) -> np.ndarray:
    """Eigenvalues of ``L^-1 C L^-T`` for ``model = L L^T``: all 1 if the two agree."""
    L = np.linalg.cholesky(model)
    Li = np.linalg.inv(L)
    return np.linalg.eigvalsh(Li @ empirical @ Li.T)


@pytest.mark.parametrize("noise", [SMALL, MotionNoise()], ids=["small", "calibrated"])
@pytest.mark.parametrize(("turn", "distance"), [(0.8, 250.0), (-2.5, 120.0), (0.0, 300.0)])
def test_error_moments_match_sampling(noise: MotionNoise, turn: float, distance: float) -> None:
    """Mean and mean square of the end-pose error about the nominal pose, by Monte Carlo.

    At the calibrated noise a turn of 2.5 rad has a turn error of sigma ~0.5 rad: the member
    falls short of its nominal pose by ~10 % of the distance on average, a second-order
    effect the first-order covariance omitted (its along-track variance was ~25x too small).
    """
    rng = np.random.default_rng(3)
    model = MotionModel(noise)
    n = 40_000
    X0 = np.tile([40.0, 30.0, -1.0], (n, 1))
    X1 = model.sample(X0, np.full(n, turn), np.full(n, distance), rng=rng)
    X_nom = model.nominal(X0[:1], [turn], [distance])[0]
    # Errors in the frame of the commanded heading: along-track, cross-track, heading.
    h = X0[0, 2] + turn
    e = np.column_stack(
        [(X1[:, :2] - X_nom[:2]) @ rot2(h), wrap_angle(X1[:, 2] - X_nom[2])]
    )
    mean, ms = model.error_moments([turn], [distance])
    cov = model.covariance([turn], [distance])[0]
    assert np.array_equal(cov, ms[0]) and np.allclose(cov, cov.T)
    eig = whitened(e.T @ e / n, cov)
    assert np.all(np.abs(eig - 1.0) <= 0.05), eig
    se = e.std(axis=0, ddof=1) / np.sqrt(n)
    assert np.all(np.abs(e.mean(axis=0) - mean[0]) <= 4 * se), (e.mean(axis=0), mean[0], se)
    if noise == MotionNoise() and abs(turn) > 2:
        assert -mean[0, 0] > 20 * se[0]  # the shortening is real, and large


def test_error_moments_reduce_to_first_order_for_small_noise() -> None:
    """To first order: (k d)^2, d^2 (v + a/4), v + a, d (v + a/2); no along-track bias."""
    tiny = MotionNoise(*(1e-4 * np.array([0.17, np.deg2rad(3.4), 0.034, np.deg2rad(34) / 1e3])))
    model = MotionModel(tiny)
    t, d = np.array([0.8, -2.5, 0.0]), np.array([250.0, 120.0, 300.0])
    mean, ms = model.error_moments(t, d)
    v = model.turn_sigma(t) ** 2
    a = (tiny.k_drift * d) ** 2
    first = np.zeros((3, 3, 3))
    first[:, 0, 0] = (tiny.k_dist * d) ** 2
    first[:, 1, 1] = d**2 * (v + a / 4)
    first[:, 2, 2] = v + a
    first[:, 1, 2] = first[:, 2, 1] = d * (v + a / 2)
    scale = np.sqrt(np.einsum("kii,kjj->kij", first, first))
    assert np.all(np.abs(ms - first) <= 1e-3 * scale + 1e-300)
    assert np.all(np.abs(mean[:, 0]) <= 1e-3 * np.sqrt(first[:, 0, 0]))
    # A start heading error adds to the turn error.
    _, ms_h = model.error_moments(t, d, heading_var=1e-8)
    assert ms_h[:, 2, 2] == pytest.approx(ms[:, 2, 2] + 1e-8)


@pytest.mark.parametrize("var_drift", [0.0, 1e-9, 1e-3, 0.09, 1.4, 30.0])
def test_arc_integrals_match_quadrature(var_drift: float) -> None:
    from scipy.integrate import quad

    got = arc_integrals(var_drift)
    for (k, c), j in zip([(0, 1.0), (0, 2.0), (1, 1.0), (1, 2.0)], got, strict=True):
        ref = quad(lambda w, k=k: w**k * np.exp(-0.5 * var_drift * w * w), 0.0, c)[0]
        assert float(j) == pytest.approx(ref, rel=1e-12, abs=1e-15)


def test_covariance_of_a_zero_command_is_the_turn_floor() -> None:
    cov = MotionModel().covariance([0.0], [0.0])[0]
    expected = np.zeros((3, 3))
    expected[2, 2] = MotionNoise().sigma_turn0**2
    assert np.allclose(cov, expected)


def test_noise_parameters_are_validated() -> None:
    with pytest.raises(ValueError, match=r"^MotionNoise\.k_dist: must be >= 0, got -0\.1$"):
        MotionNoise(k_dist=-0.1)
    with pytest.raises(ValueError, match=r"^MotionNoise\.k_turn: must be >= 0, got nan$"):
        MotionNoise(k_turn=float("nan"))


# --------------------------------------------------------------------------------------
# The inverse: noise draws from the start and end poses (the exact motion prior)
# --------------------------------------------------------------------------------------
def _noise_args(m: MotionModel, turn: np.ndarray, distance: np.ndarray) -> tuple:
    k = len(turn)
    return (turn, distance, m.turn_sigma(turn), np.full(k, m.noise.k_dist),
            np.full(k, m.noise.k_drift))  # fmt: skip


@settings(max_examples=60, deadline=None)
@given(
    st.tuples(coord, coord, heading),
    st.floats(-np.pi, np.pi),
    st.floats(1.0, 1700.0),
    st.tuples(*[st.floats(-3.0, 3.0)] * 3),
)
def test_command_noise_inverts_realise(X0, turn, distance, z) -> None:
    """The draws recovered from the start and end poses are those that were drawn.

    Distances up to 1,700 mm keep 3 sigma of drift below pi (EXACT_DRIFT_LIMIT's premise).
    """
    m = MotionModel()
    S = np.array([X0])
    t, d = np.array([turn]), np.array([distance])
    X1 = m.realise(S, t, d, np.array([z]))
    zz, _, _ = command_noise(S, X1, *_noise_args(m, t, d))
    np.testing.assert_allclose(zz[0], z, atol=1e-6)
    # ... and agree with the test's own inverse (recover_errors, written from the geometry).
    e_turn, e_dist, drift = recover_errors(S, turn, distance, X1)
    np.testing.assert_allclose(
        [e_turn[0] / m.turn_sigma(t)[0], e_dist[0] / (m.noise.k_dist * distance),
         drift[0] / (m.noise.k_drift * distance)], z, atol=1e-6,
    )  # fmt: skip


def test_command_noise_jacobians_match_finite_differences() -> None:
    m = MotionModel()
    rng = np.random.default_rng(5)
    k = 40
    S = np.column_stack([rng.uniform(-500, 500, (k, 2)), rng.uniform(-np.pi, np.pi, k)])
    t, d = rng.uniform(-np.pi, np.pi, k), rng.uniform(5.0, 1500.0, k)
    X = m.realise(S, t, d, rng.standard_normal((k, 3)))
    args = _noise_args(m, t, d)
    _, dz_s, dz_x = command_noise(S, X, *args)
    for A, J, end in ((X, dz_x, True), (S, dz_s, False)):
        num = np.zeros_like(J)
        for j in range(3):
            h = 1e-6 * np.maximum(1.0, np.abs(A[:, j]))
            Ap, Am = A.copy(), A.copy()
            Ap[:, j] += h
            Am[:, j] -= h
            zp = command_noise(S, Ap, *args)[0] if end else command_noise(Ap, X, *args)[0]
            zm = command_noise(S, Am, *args)[0] if end else command_noise(Am, X, *args)[0]
            num[:, :, j] = (zp - zm) / (2.0 * h[:, None])
        np.testing.assert_allclose(J, num, rtol=1e-5, atol=1e-7)
