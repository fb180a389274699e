import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from collections import Counter

import numpy as np
import pytest
from scipy import stats

from tetherswarm.experiments.monte_carlo import (
    Prepared,
    Study,
    StudyOptions,
    TrialFailed,
    replay_trial,
    rows_as_json,
    run_study,
    spawn_keys,
    summarize,
)
from tetherswarm.experiments.store import Row, Store, StoredRow
from tetherswarm.experiments.studies import STUDIES

# a1-length is the cheapest registered study (no planner, no controller): ~0.05 s a trial.
STUDY = "a1-length"


def test_summary_groups_by_strategy_configuration_metric_and_skips_undefined():
    rows = [
        StoredRow(0, "a", 1, {"e": 1.0, "f": None}),
        StoredRow(1, "a", 1, {"e": 3.0, "f": 2.0}),
        StoredRow(0, "b", None, {"e": 5.0}),
    ]
    out = summarize(rows)
    assert [(r["strategy"], r["configuration"], r["metric"], r["n"]) for r in out] == [
        ("a", 1, "e", 2),
        ("a", 1, "f", 1),
        ("b", None, "e", 1),
    ]
    assert out[0]["mean"] == 2.0 and out[0]["std"] == pytest.approx(np.sqrt(2.0))
    # A non-negative metric: Student t on the log scale, h = t * std / (mean sqrt(n)).
    h = stats.t.ppf(0.995, 1) * np.sqrt(2.0) / (2.0 * np.sqrt(2.0))
    assert out[0]["ci99"] == pytest.approx([2.0 * np.exp(-h), 2.0 * np.exp(h)])
    assert out[0]["interval"] == "log-t"
    assert out[1]["ci99"] is None and out[2]["std"] is None


def test_spawn_keys_do_not_depend_on_the_run_count():
    assert spawn_keys(5, 3) == spawn_keys(5, 10)[:3] == [(0,), (1,), (2,)]
    child = np.random.SeedSequence(5).spawn(3)[2]
    again = np.random.SeedSequence(5, spawn_key=(2,))
    assert np.array_equal(child.generate_state(4), again.generate_state(4))


def _summary(tmp_path, name, **kw):
    return run_study(STUDY, StudyOptions(runs=6, seed=9), store=tmp_path / name, progress=False,
                     **kw).summary


def test_jobs_and_dask_cluster_give_identical_summaries(tmp_path):
    from dask.distributed import LocalCluster

    serial = _summary(tmp_path, "j1.sqlite", jobs=1)
    pooled = _summary(tmp_path, "j2.sqlite", jobs=2)
    with LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, protocol="tcp", host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        dask = _summary(tmp_path, "dask.sqlite", cluster=cluster.scheduler_address)
    assert serial["trials"] == 6
    assert json.dumps(pooled) == json.dumps(serial)
    assert json.dumps(dask) == json.dumps(serial)


def test_growing_runs_extends_the_same_study(tmp_path):
    store = tmp_path / "grow.sqlite"
    first = run_study(STUDY, StudyOptions(runs=3, seed=2), store=store, jobs=1, progress=False)
    grown = run_study(STUDY, StudyOptions(runs=5, seed=2), store=store, jobs=1, progress=False)
    direct = run_study(STUDY, StudyOptions(runs=5, seed=2), store=tmp_path / "d.sqlite", jobs=1,
                       progress=False)
    assert (first.computed, grown.computed, grown.skipped) == (3, 2, 3)
    assert json.dumps(grown.summary) == json.dumps(direct.summary)
    again = run_study(STUDY, StudyOptions(runs=5, seed=2), store=store, jobs=1, progress=False)
    assert again.computed == 0 and json.dumps(again.summary) == json.dumps(direct.summary)


def test_a_trial_replays_alone_exactly(tmp_path):
    store = tmp_path / "r.sqlite"
    run_study(STUDY, StudyOptions(runs=4, seed=7), store=store, jobs=1, progress=False)
    with Store.read(store) as db:
        key = db.spawn_key(3)
        stored = db.rows_of(3)
        other = db.rows_of(2)
    assert key == [3]
    replayed = replay_trial(STUDY, 3, StudyOptions(seed=7), spawn_key=key)
    assert rows_as_json(replayed) == rows_as_json(stored)
    assert rows_as_json(replayed) != rows_as_json(other)


def _boom(index, ss, settings):
    if index == 2:
        raise RuntimeError("no luck")
    return [Row("x", None, {"v": float(np.random.default_rng(ss).random())})]


def _prepare_boom(options):
    return Prepared(options.runs or 4, options.seed or 0,
                    {"scenario": None, "scenario_hash": None, "settings": {}}, {})


def test_failed_trial_is_named_with_its_replay_and_finished_trials_are_kept(tmp_path):
    STUDIES["test-boom"] = Study("test-boom", "a failing study", _boom, _prepare_boom,
                                 module=__name__)
    try:
        store = tmp_path / "boom.sqlite"
        with pytest.raises(TrialFailed) as err:
            run_study("test-boom", StudyOptions(runs=4), store=store, jobs=1, progress=False)
        assert str(err.value).startswith(
            "trial 2 (spawn key [2]) of test-boom failed: RuntimeError: no luck; the 3 finished"
        )
        assert "`tetherswarm experiment test-boom --replay 2`" in str(err.value)
        with Store.read(store) as db:  # trial 3 finished beside the failing one: kept too
            assert db.finished() == {0, 1, 3}
    finally:
        del STUDIES["test-boom"]


def _cli(*args):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return [sys.executable, "-m", "tetherswarm", *args], env


def _committed(store):
    if not store.exists():
        return 0
    try:
        with sqlite3.connect(store, timeout=5) as db:
            return db.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
    except sqlite3.OperationalError:  # tables not created yet
        return 0


def test_study_killed_with_sigkill_resumes_to_the_uninterrupted_summary(tmp_path):
    runs = 80
    out = tmp_path / "killed"
    cmd, env = _cli("experiment", STUDY, "--runs", str(runs), "--seed", "4", "--jobs", "1",
                    "--out", str(out), "--no-progress", "--no-plot")
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    store = out / f"{STUDY}.sqlite"
    deadline = time.monotonic() + 120
    while _committed(store) < 3 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = _committed(store)
    assert 3 <= done < runs, "the kill must land mid-way"
    assert not (out / "summary.json").exists()

    resumed = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{runs - done} trials computed, {done} resumed" in resumed.stdout
    with Store.read(store) as db:
        per_strategy = Counter((r.strategy, r.configuration) for r in db.rows())
        trials = db.finished()
    assert trials == set(range(runs))
    assert set(per_strategy.values()) == {runs}
    uninterrupted = run_study(STUDY, StudyOptions(runs=runs, seed=4), store=tmp_path / "u.sqlite",
                              jobs=1, progress=False).summary
    assert json.loads((out / "summary.json").read_text()) == json.loads(json.dumps(uninterrupted))


def test_cli_refuses_a_store_of_another_study(tmp_path):
    store = tmp_path / "s.sqlite"
    run_study(STUDY, StudyOptions(runs=1, seed=0), store=store, jobs=1, progress=False)
    cmd, env = _cli("experiment", "a1-nodes", "--runs", "1", "--store", str(store),
                    "--out", str(tmp_path), "--no-progress", "--no-plot")
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr.strip() == (
        f'error: store {store} was created with study = "a1-length", but this run has '
        'study = "a1-nodes"; pass another --store (an existing store is never overwritten)'
    )
