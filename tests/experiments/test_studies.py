import json

import numpy as np
import pytest

from tetherswarm.experiments.monte_carlo import StudyOptions, run_study
from tetherswarm.experiments.studies import STUDIES
from tetherswarm.planning.types import PlannerParams

PAPER_STUDIES = ("fig8", "fig11", "fig16", "table1", "a1-length", "a1-landmark", "a1-nodes")
ROW_KEYS = {"strategy", "configuration", "metric", "mean", "std", "ci99", "n"}


def _run(name, tmp_path, runs, seed=3, **options):
    return run_study(name, StudyOptions(runs=runs, seed=seed, **options),
                     store=tmp_path / f"{name}.sqlite", jobs=1, progress=False).summary


def _rows(summary, strategy=None, metric=None, configuration="any"):
    return [
        r for r in summary["rows"]
        if (strategy is None or r["strategy"] == strategy)
        and (metric is None or r["metric"] == metric)
        and (configuration == "any" or r["configuration"] == configuration)
    ]


def test_every_paper_study_is_registered():
    assert set(PAPER_STUDIES) <= set(STUDIES)


@pytest.fixture(scope="module")
def table1(tmp_path_factory):
    return _run("table1", tmp_path_factory.mktemp("t1"), runs=3)


def test_table1_summary_has_the_paper_format_and_both_estimators(table1):
    assert {"experiment", "runs", "seed", "rows"} <= set(table1)
    assert (table1["experiment"], table1["runs"], table1["seed"]) == ("table1", 3, 3)
    assert all(ROW_KEYS <= set(r) for r in table1["rows"])
    p_m = {r["strategy"]: r for r in _rows(table1, metric="p_m", configuration=None)}
    assert set(p_m) == {"open_loop", "tether:paper", "tether:joint", "inchworm:paper",
                        "inchworm:joint"}  # fmt: skip
    for r in p_m.values():
        assert r["n"] == 3
        lo, hi = r["ci99"]
        assert lo < r["mean"] < hi
    rows = table1["table1"]
    assert rows["open_loop"]["paper"] == {"mean": 0.659, "std": 0.436, "ci99": [0.608, 0.709]}
    assert 0.0 <= rows["tether:paper"]["tether_connected_fraction"] <= 1.0
    assert "paper" not in rows["inchworm:paper"]  # the paper's Table I has no such row
    paired = {(d["a"], d["b"]): d for d in table1["paired"]}
    assert set(paired) == {("inchworm:paper", "tether:paper"), ("inchworm:joint", "tether:joint"),
                           ("inchworm:paper", "open_loop"), ("inchworm:joint", "open_loop")}
    d = paired[("inchworm:paper", "open_loop")]
    assert d["n"] == 3 and d["ci"][0] <= d["mean_difference"] <= d["ci"][1]


def test_closed_loop_beats_open_loop_on_every_path(tmp_path):
    from tetherswarm.experiments.store import Store

    _run("table1", tmp_path, runs=3)
    with Store.read(tmp_path / "table1.sqlite") as db:
        per_trial = {}
        for r in db.rows():
            if r.configuration is None:
                per_trial.setdefault(r.trial, {})[r.strategy] = r.metrics["p_m"]
    assert len(per_trial) == 3
    for pm in per_trial.values():
        assert pm["tether:paper"] < pm["open_loop"] and pm["tether:joint"] < pm["open_loop"]


def test_calibration_scores_exactly_the_table1_open_loop_runs(table1):
    from tetherswarm.experiments.calibration import open_loop_pm
    from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
    from tetherswarm.models.motion import MotionNoise

    scenario = load_scenario(builtin_scenario_path("table1"))
    noise = {k: getattr(MotionNoise(), k) for k in ("k_turn", "sigma_turn0", "k_dist", "k_drift")}
    pm = open_loop_pm(noise, runs=3, seed=3, scenario=scenario)
    row = _rows(table1, strategy="open_loop", metric="p_m", configuration=None)[0]
    assert row["mean"] == pytest.approx(pm.mean(), rel=1e-12)
    assert row["std"] == pytest.approx(pm.std(ddof=1), rel=1e-12)


def test_fig8_has_every_correction_step_and_the_error_drops(tmp_path):
    s = _run("fig8", tmp_path, runs=3)
    steps = [_rows(s, "tether", f"e_m_step{k}", 1)[0] for k in range(6)]
    assert all(r["n"] == 3 for r in steps)
    # Correcting from the tether's localization removes most of the open-loop error.
    assert steps[-1]["mean"] < 0.5 * steps[0]["mean"]
    assert _rows(s, "tether", "corrections", 1)[0]["mean"] == 5.0  # n_cormax, no e_mmax


def test_fig16_reports_static_and_mobile_per_configuration(tmp_path):
    s = _run("fig16", tmp_path, runs=2)
    for strategy in ("static", "tether"):
        configs = {r["configuration"] for r in _rows(s, strategy, "e_m") if r["configuration"]}
        assert configs == {1, 2, 3, 4, 5}
        used = _rows(s, strategy, "sensors_used", None)[0]["mean"]
        assert used >= 1
    # Static sensors are dropped along the travelled path and never reused: more of them.
    assert (_rows(s, "static", "sensors_used", None)[0]["mean"]
            > _rows(s, "tether", "sensors_used", None)[0]["mean"])


@pytest.fixture(scope="module")
def landmark(tmp_path_factory):
    return _run("a1-landmark", tmp_path_factory.mktemp("a1"), runs=30)


def test_a1_landmark_delta_is_usable_by_the_planner(landmark):
    overrides = landmark["delta_overrides"]
    assert [k for k, _ in overrides] == ["L0", "L1", "L2", "L3"]
    assert all(v > 0 for _, v in overrides)
    params = PlannerParams(delta_overrides=tuple((k, float(v)) for k, v in overrides))
    assert dict(params.delta_overrides)["L0"] == overrides[0][1]
    by_scale = landmark["delta_by_variance_scale"]
    assert by_scale["home_base"] == overrides[0][1] and by_scale["3"] == overrides[3][1]


def test_a1_landmark_cases_share_their_noise(landmark):
    # Common random numbers: the four connectivity points see the same motion draws, so the
    # same chains break (the chain condition does not depend on the landmark's variance).
    connected = {r["strategy"]: r["mean"] for r in _rows(landmark, metric="connected")}
    assert len(connected) == 4 and len(set(connected.values())) == 1


def test_a1_errors_grow_along_the_tether_and_respect_the_bound(landmark):
    rms = {(r["strategy"], r["configuration"], r["metric"]): r["value"] for r in landmark["rms"]}
    for est in ("paper", "joint"):
        means = [_rows(landmark, f"{est}:L0", "e_l", j)[0]["mean"] for j in range(1, 6)]
        assert means[-1] > 2 * means[0]  # accumulates along the tether (Fig. A1a)
        for j in range(1, 6):
            bound = rms[("crlb:L0", j, "crlb_rms")]
            # Wide seeded band: no estimator beats the Cramér-Rao bound by much.
            assert rms[(f"{est}:L0", j, "e_l_rms")] >= 0.5 * bound
    # Landmark readings are noisier than the home base's: the bound at the first node grows.
    first = [rms[(f"crlb:{cp}", 1, "crlb_rms")] for cp in ("L0", "L1", "L2", "L3")]
    assert first[1] < first[2] < first[3]


def test_cli_runs_a_study_writes_summary_and_figure_and_replays_a_trial(tmp_path):
    from typer.testing import CliRunner

    from tetherswarm.cli import _register, app

    _register()
    runner = CliRunner()
    out = tmp_path / "out"
    res = runner.invoke(app, ["experiment", "a1-nodes", "--runs", "2", "--seed", "5", "--jobs",
                              "1", "--out", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["experiment"] == "a1-nodes" and summary["runs"] == 2
    assert {r["configuration"] for r in _rows(summary, "joint", "e_l_tip_all")} == set(range(3, 11))
    png = (out / "a1-nodes.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    res = runner.invoke(app, ["experiment", "a1-nodes", "--seed", "5", "--out", str(out),
                              "--replay", "1"])
    assert res.exit_code == 0, res.output
    assert "trial 1 (spawn key [1]) matches the stored trial" in res.output
    rows = json.loads(res.stdout)
    assert {r["configuration"] for r in rows} == set(range(3, 11))
    csv = tmp_path / "x.csv"
    res = runner.invoke(app, ["export", str(out / "a1-nodes.sqlite"), "--csv", str(csv)])
    assert res.exit_code == 0, res.output
    lines = csv.read_text().splitlines()
    assert len(lines) == 1 + sum(1 for r in rows) * 2  # header + rows of 2 trials


def test_fig8_figure_draws_the_summary_means():
    from tetherswarm.plotting.studies import plot_fig8

    rows = [
        {"strategy": "tether", "configuration": 1, "metric": f"e_m_step{k}", "mean": m,
         "std": 1.0, "ci99": [m - 1.0, m + 2.0], "n": 10}
        for k, m in enumerate([30.0, 9.0, 8.0])
    ]
    fig = plot_fig8({"experiment": "fig8", "title": "t", "trials": 10, "seed": 0, "rows": rows})
    (ax,) = fig.axes
    line = ax.lines[0]
    assert np.allclose(line.get_xdata(), [0, 1, 2])
    assert np.allclose(line.get_ydata(), [30.0, 9.0, 8.0])


def _assert_intervals_in_range(summary):
    from tetherswarm.experiments.statistics import metric_range

    checked = 0
    for r in summary["rows"]:
        assert r["interval"] in ("wilson", "log-t"), r
        if r["ci99"] is None:
            continue
        lo, hi = r["ci99"]
        low, high = (0.0, 1.0) if metric_range(r["metric"]) == "fraction" else (0.0, np.inf)
        assert low <= lo <= r["mean"] <= hi <= high, r
        checked += 1
    assert checked > 0


def test_no_interval_of_a_table1_or_a1_summary_leaves_its_metric_range(table1, landmark):
    # Student-t intervals gave p_m [-0.028, 0.067] and tether_connected [0.69, 1.15].
    _assert_intervals_in_range(table1)
    _assert_intervals_in_range(landmark)


def test_summary_records_its_format_and_the_software_versions(table1):
    import platform

    import scipy

    import tetherswarm

    assert table1["format"] == "tetherswarm.summary/2"
    v = table1["versions"]
    assert v["python"] == platform.python_version()
    assert (v["numpy"], v["scipy"]) == (np.__version__, scipy.__version__)
    assert v["tetherswarm"].startswith(tetherswarm.__version__)
