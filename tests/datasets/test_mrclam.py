"""MRCLAM folder format: reader, writer, synthetic logs; recorded-data estimators on them.

Everything here runs on synthetic logs with known truth written in the data set's format, so
that a fresh clone passes without the real data set.
"""

from __future__ import annotations

import dataclasses
import gzip
import shutil
from pathlib import Path

import numpy as np
import pytest

from tetherswarm.datasets.mrclam import (
    MrclamFormatError,
    SyntheticParams,
    read_log,
    synthesize_log,
    write_log,
)
from tetherswarm.estimation.recorded import (
    NX,
    RecordedNoise,
    dead_reckoning,
    filter_causal,
    filter_paper,
    integrate_odometry,
    make_epochs,
    measurement_model,
    predict_motion,
    relative,
    smooth,
    solve_block_tridiagonal,
)
from tetherswarm.experiments.mrclam import (
    _calibrate_readings,
    calibrate,
    for_smoother,
    inputs_from_log,
    score,
    truth_at,
)

PARAMS = SyntheticParams(duration=150.0)


@pytest.fixture(scope="module")
def synthetic() -> tuple[object, Path]:
    """A 150 s synthetic run, written to and read back from a temporary folder."""
    import tempfile

    log = synthesize_log(PARAMS, rng=np.random.default_rng(7))
    folder = Path(tempfile.mkdtemp(prefix="mrclam-test-")) / "MRCLAM_Synthetic"
    write_log(log, folder)
    yield log, folder
    shutil.rmtree(folder.parent)


# --- reader and writer -----------------------------------------------------------------------
def test_round_trip_keeps_streams_and_drops_misread_barcodes(synthetic) -> None:
    log, folder = synthetic
    back = read_log(folder)
    assert back.barcodes == log.barcodes
    np.testing.assert_allclose(back.p_GL, log.p_GL, atol=1e-5)
    for a, b in zip(log.robots, back.robots, strict=True):
        np.testing.assert_allclose(b.odometry[:, 1:], a.odometry[:, 1:], atol=1e-3)
        np.testing.assert_allclose(b.groundtruth[:, 1:], a.groundtruth[:, 1:], atol=1e-5)
        np.testing.assert_allclose(b.odometry[:, 0], a.odometry[:, 0], atol=2e-3)
        misread = a.measurements[:, 1] < 1
        assert b.misread == int(misread.sum()) > 0
        np.testing.assert_array_equal(b.measurements[:, 1], a.measurements[~misread, 1])


def test_gzip_folder_reads_the_same(synthetic, tmp_path: Path) -> None:
    log, folder = synthetic
    gz = write_log(log, tmp_path / "gz", compress=True)
    assert not list(gz.glob("*.dat")) and len(list(gz.glob("*.dat.gz"))) == 17
    a, b = read_log(folder), read_log(gz)
    for ra, rb in zip(a.robots, b.robots, strict=True):
        np.testing.assert_array_equal(ra.measurements, rb.measurements)
        np.testing.assert_array_equal(ra.odometry, rb.odometry)


def _copy(folder: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "run"
    shutil.copytree(folder, dst)
    return dst


def test_missing_file_is_named(synthetic, tmp_path: Path) -> None:
    dst = _copy(synthetic[1], tmp_path)
    (dst / "Robot3_Measurement.dat").unlink()
    with pytest.raises(MrclamFormatError, match=r"missing Robot3_Measurement\.dat"):
        read_log(dst)


def test_malformed_line_is_named_by_file_and_line(synthetic, tmp_path: Path) -> None:
    dst = _copy(synthetic[1], tmp_path)
    p = dst / "Robot2_Odometry.dat"
    lines = p.read_text().splitlines(keepends=True)
    lines[9] = "1000000001.000 \t 0.1\n"  # line 10: two columns
    p.write_text("".join(lines))
    with pytest.raises(MrclamFormatError, match=r"Robot2_Odometry\.dat, line 10: expected 3"):
        read_log(dst)


def test_text_in_a_number_and_times_going_back_are_named(synthetic, tmp_path: Path) -> None:
    dst = _copy(synthetic[1], tmp_path)
    p = dst / "Robot1_Groundtruth.dat"
    lines = p.read_text().splitlines(keepends=True)
    saved = lines[20]
    parts = lines[20].split()
    lines[20] = " \t ".join([parts[0], parts[1] + "x", *parts[2:]]) + "\n"
    p.write_text("".join(lines))
    with pytest.raises(MrclamFormatError, match=r"Robot1_Groundtruth\.dat, line 21: not a num"):
        read_log(dst)
    lines[20] = saved
    lines[30], lines[31] = lines[31], lines[30]
    p.write_text("".join(lines))
    with pytest.raises(MrclamFormatError, match=r"Robot1_Groundtruth\.dat, line 32: time"):
        read_log(dst)


def test_truncated_gzip_file_is_named(synthetic, tmp_path: Path) -> None:
    dst = _copy(synthetic[1], tmp_path)
    data = gzip.compress((dst / "Barcodes.dat").read_bytes())
    (dst / "Barcodes.dat").unlink()
    (dst / "Barcodes.dat.gz").write_bytes(data[: len(data) // 2])
    with pytest.raises(MrclamFormatError, match=r"Barcodes\.dat\.gz: cannot be read"):
        read_log(dst)


# --- odometry and factors --------------------------------------------------------------------
def test_integration_is_exact_on_an_arc_and_composes() -> None:
    v, w = 80.0, 0.3
    t = np.linspace(0.0, 10.0, 671)
    odo = np.column_stack([t, np.full_like(t, v), np.full_like(t, w)])
    tq = np.array([0.0, 2.5, 7.3, 10.0])  # between records too
    X, s, rho = integrate_odometry(odo, tq)
    radius = v / w
    expect = np.column_stack([radius * np.sin(w * tq), radius * (1 - np.cos(w * tq)), w * tq])
    np.testing.assert_allclose(X, expect, atol=1e-9)
    np.testing.assert_allclose(s, v * tq)
    np.testing.assert_allclose(rho, w * tq)
    # The relative pose between two instants does not depend on where integration started.
    late = odo[300:]
    Xa, _, _ = integrate_odometry(odo, np.array([t[300], 7.3]))
    X2, _, _ = integrate_odometry(late, np.array([7.3]))
    np.testing.assert_allclose(relative(Xa[0], Xa[1]), X2[0], atol=1e-9)


def test_jacobians_match_finite_differences(synthetic) -> None:
    log, _ = synthetic
    ep = make_epochs(inputs_from_log(log))
    noise = RecordedNoise(range_sigma_slope=0.0, robot_range_sigma_slope=0.0, range_scale=0.01,
                          bearing_bias=(0.01, 0.0, -0.02, 0.0, 0.0))
    rng = np.random.default_rng(3)
    x = np.zeros((ep.n_epochs, 5, NX))
    x[..., :3] = dead_reckoning(ep)
    x[..., 3] = rng.normal(0.0, 0.02, x.shape[:2])
    x[..., 4] = rng.normal(0.0, 0.05, x.shape[:2])
    rows = np.concatenate([np.flatnonzero(ep.subject_robot >= 0)[:10],
                           np.flatnonzero(ep.subject_robot < 0)[:10]])
    eps = 1e-6
    for row in rows:
        sel = np.array([row])
        r, Jo, Js, _ = measurement_model(ep, x, noise, sel)
        for who, J in ((ep.observer[row], Jo), (ep.subject_robot[row], Js)):
            if who < 0:
                assert not J.any()
                continue
            for a in range(NX):
                xp = x.copy()
                xp[ep.k[row], who, a] += eps
                rp, _, _, _ = measurement_model(ep, xp, noise, sel)
                np.testing.assert_allclose(-(rp - r) / eps, J[:, :, a], atol=1e-5, rtol=1e-4)
    xk = x[:-1]
    dts = np.diff(ep.t)[:, None]
    phi = np.array([0.99, 0.98])
    xn, F = predict_motion(xk, ep.delta, dts, phi)
    for a in range(NX):
        xp = xk.copy()
        xp[..., a] += eps
        xn2, _ = predict_motion(xp, ep.delta, dts, phi)
        np.testing.assert_allclose((xn2 - xn) / eps, F[..., :, a], atol=1e-4)


def test_block_tridiagonal_solver_equals_dense_inverse() -> None:
    rng = np.random.default_rng(0)
    N, n = 6, 3
    J = rng.normal(size=(3 * N * n, N * n))
    # Keep only the block band: a block-tridiagonal SPD matrix.
    H = J.T @ J
    for a in range(N):
        for b in range(N):
            if abs(a - b) > 1:
                H[a * n:(a + 1) * n, b * n:(b + 1) * n] = 0.0
    H += N * n * np.eye(N * n)
    D = np.stack([H[k * n:(k + 1) * n, k * n:(k + 1) * n] for k in range(N)])
    B = np.stack([H[k * n:(k + 1) * n, (k + 1) * n:(k + 2) * n] for k in range(N - 1)])
    g = rng.normal(size=(N, n))
    d, S = solve_block_tridiagonal(D, B, g, marginals=True)
    Hi = np.linalg.inv(H)
    np.testing.assert_allclose(d.ravel(), Hi @ g.ravel(), atol=1e-12)
    for k in range(N):
        np.testing.assert_allclose(S[k], Hi[k * n:(k + 1) * n, k * n:(k + 1) * n], atol=1e-12)


# --- estimators on a synthetic log with known truth ------------------------------------------
@pytest.fixture(scope="module")
def estimated(synthetic):
    log, folder = synthetic
    log = read_log(folder)
    noise, report = calibrate(log, calibration=60.0, motion_inflations=(1.0, 3.0),
                              reading_inflations=(1.0, 1.5))
    inputs = inputs_from_log(log, reading_delay=noise.reading_delay,
                             odometry_delay=noise.odometry_delay)
    ep = make_epochs(inputs)
    causal = filter_causal(ep, noise)
    smoothed = smooth(ep, for_smoother(noise), causal.x)
    return log, noise, report, ep, causal, smoothed


def test_calibration_recovers_the_synthetic_sensor(estimated) -> None:
    _, noise, report, _, _, _ = estimated
    # Bearing biases per robot within 3 mrad of the truth (a few hundred readings each).
    np.testing.assert_allclose(noise.bearing_bias, PARAMS.bearing_bias, atol=3e-3)
    assert noise.bearing_sigma == pytest.approx(PARAMS.bearing_sigma, rel=0.2)
    assert noise.range_sigma_slope == pytest.approx(PARAMS.range_sigma_slope, rel=0.3)
    assert abs(noise.odometry_delay) <= 0.02 and abs(noise.reading_delay) <= 0.02
    # Uniform-range outliers and misread subjects: a few percent flagged, not a quarter.
    assert 0.005 <= report["reading_outlier_fraction"] <= 0.1


def test_calibration_finds_bearing_and_observer_dependent_range_scales() -> None:
    # The real cameras' range is about 3 % long at the image centre and 9 % short at its
    # edges, and each robot's camera has its own scale; a synthetic log with such terms
    # (c2 = -0.4 per rad^2; observers 1 and 3 at +2 %, -2 %) has them recovered, and a log
    # without them gets none.
    for c2, obs in ((0.0, (0.0,) * 5), (-0.4, (0.02, 0.0, -0.02, 0.0, 0.0))):
        log = synthesize_log(dataclasses.replace(PARAMS, duration=60.0, range_scale_bearing=c2,
                                                 observer_range_scale=obs),
                             rng=np.random.default_rng(11))
        fields = _calibrate_readings(log, log.t_start + 60.0)["fields"]
        _, got_c2, _ = fields["range_scale_bearing"]
        assert got_c2 == pytest.approx(c2, abs=0.1)
        assert abs(fields["range_scale"]) < 0.02
        # Up to a common part (the global scale absorbs the observers' mean).
        got = np.array(fields["observer_range_scale"])
        np.testing.assert_allclose(got - got.mean(), np.array(obs) - np.mean(obs), atol=0.007)
        # The synthetic cameras share one noise model: every robot's sigma factor near 1.
        assert np.all(np.abs(np.log(fields["observer_range_sigma"])) < 0.2)
        assert np.all(np.abs(np.log(fields["observer_bearing_sigma"])) < 0.2)


def test_smoother_beats_filter_beats_dead_reckoning_with_honest_bounds(estimated) -> None:
    log, _, _, ep, causal, smoothed = estimated
    truth = truth_at(log, ep.t)
    t_eval = log.t_start + 60.0
    dr = score(ep.t, truth, dead_reckoning(ep), None, t_eval)
    c = score(ep.t, truth, causal.x, causal.P, t_eval)
    s = score(ep.t, truth, smoothed.x, smoothed.P, t_eval)
    for a, b, z in zip(dr, c, s, strict=True):
        assert max(z["rmse_position_mm"], b["rmse_position_mm"]) < 0.2 * a["rmse_position_mm"]
        # No robot's bound is grossly overconfident (an uncalibrated filter covers ~20 %) ...
        assert b["coverage95"] >= 0.6 and z["coverage95"] >= 0.6
    def team(rows, key):
        return np.mean([r[key] for r in rows])

    assert team(s, "rmse_position_mm") <= team(c, "rmse_position_mm")
    # ... and over the team the 95 % bound holds the truth about 95 % of the time.
    for rows in (c, s):
        assert 0.85 <= np.mean([r["coverage95"] for r in rows]) <= 1.0
    # Rejected readings are about the synthetic outlier and misread rate, not many more.
    assert 0.005 < np.mean(smoothed.weights < 0.5) < 0.08


def test_paper_estimator_on_the_epochs_localizes_the_team(estimated) -> None:
    # Appendix B per epoch, from its own propagated estimate: far better than dead reckoning,
    # not as good as the joint filter (it fuses each epoch's readings with a per-member
    # prior, without the cross-correlations and bias states the joint filter keeps).
    log, noise, _, ep, causal, _ = estimated
    truth = truth_at(log, ep.t)
    t_eval = log.t_start + 60.0
    paper = filter_paper(ep, noise)
    dr = score(ep.t, truth, dead_reckoning(ep), None, t_eval)
    pr = score(ep.t, truth, paper.x, paper.P, t_eval)
    c = score(ep.t, truth, causal.x, causal.P, t_eval)
    for a, b, j in zip(dr, pr, c, strict=True):
        assert b["rmse_position_mm"] < 0.15 * a["rmse_position_mm"]
        assert b["rmse_position_mm"] > j["rmse_position_mm"]
        assert 0.0 <= b["invalid_bound_fraction"] < 0.5
    # It has no bias states: those blocks stay zero; no gate: every reading is used.
    assert np.all(paper.x[..., 3:] == 0.0) and np.all(paper.P[..., 3:, :] == 0.0)
    assert np.all(paper.weights == 1.0)


def test_estimators_never_read_the_ground_truth(estimated) -> None:
    """Scrambling the ground truth after the start changes nothing the estimators return."""
    log, noise, _, _, causal, _ = estimated
    rng = np.random.default_rng(1)
    robots = []
    for r in log.robots:
        g = r.groundtruth.copy()
        late = g[:, 0] > log.t_start + 1.0
        g[late, 1:] += rng.normal(0.0, 500.0, (late.sum(), 3))
        robots.append(dataclasses.replace(r, groundtruth=g))
    scrambled = dataclasses.replace(log, robots=tuple(robots))
    ep2 = make_epochs(inputs_from_log(scrambled, reading_delay=noise.reading_delay,
                                      odometry_delay=noise.odometry_delay))
    again = filter_causal(ep2, noise)
    np.testing.assert_array_equal(again.x, causal.x)
    np.testing.assert_array_equal(again.P, causal.P)


def test_one_landmark_inputs_keep_only_that_landmark_and_the_robots(estimated) -> None:
    log, _, _, _, _, _ = estimated
    inputs = inputs_from_log(log, landmarks=[9])
    assert inputs.landmark_ids.tolist() == [9]
    for m in inputs.measurements:
        subj = m[:, 1]
        assert set(np.unique(subj[subj > 5]).tolist()) <= {9.0}
        assert (subj <= 5).any()
    ep = make_epochs(inputs)
    assert set(ep.subject[ep.landmark >= 0].tolist()) == {9}
    np.testing.assert_array_equal(ep.p_GL, log.p_GL[log.landmark_ids == 9])


def test_ground_truth_gaps_are_not_scored(estimated) -> None:
    log, _, _, ep, causal, _ = estimated
    g = log.robots[1].groundtruth
    cut = (g[:, 0] > 80.0) & (g[:, 0] < 90.0)
    robots = list(log.robots)
    robots[1] = dataclasses.replace(robots[1], groundtruth=g[~cut])
    gappy = dataclasses.replace(log, robots=tuple(robots))
    truth = truth_at(gappy, ep.t)
    inside = (ep.t > 80.5) & (ep.t < 89.5)
    assert np.isnan(truth[inside, 1]).all() and np.isfinite(truth[:, [0, 2, 3, 4]]).all()
    rows = score(ep.t, truth, causal.x, causal.P, log.t_start + 60.0)
    ev = (ep.t >= log.t_start + 60.0) & np.isfinite(truth[:, 1, 0])
    e = np.hypot(*(causal.x[ev, 1, :2] - truth[ev, 1, :2]).T)
    assert rows[1]["rmse_position_mm"] == pytest.approx(np.sqrt(np.mean(e**2)))
    assert np.isfinite([r["nees_position"] for r in rows]).all()


def test_score_counts_a_singular_or_indefinite_covariance_as_no_bound() -> None:
    # Four epochs, one robot, error (30, 40) mm: a 100 mm-sigma bound covers it, a singular
    # and an indefinite covariance are no bound, a 10 mm one does not cover it.
    t = np.arange(4.0)
    truth = np.zeros((4, 1, 3))
    X = np.zeros((4, 1, 3))
    X[:, 0, :2] = [30.0, 40.0]
    P = np.zeros((4, 1, 3, 3))
    P[0, 0, :2, :2] = np.eye(2) * 100.0**2
    P[1, 0, :2, :2] = [[1.0, 1.0], [1.0, 1.0]]
    P[2, 0, :2, :2] = np.diag([1.0, -1.0])
    P[3, 0, :2, :2] = np.eye(2) * 10.0**2
    (row,) = score(t, truth, X, P, 0.0)
    assert row["invalid_bound_fraction"] == pytest.approx(0.5)
    assert row["coverage95"] == pytest.approx(0.25)
    assert row["nees_position"] == pytest.approx((0.25 + 25.0) / 2)
