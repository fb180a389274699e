import csv
import sqlite3

import pytest

from tetherswarm.experiments.store import Row, Store, StoreMismatchError

IDENTITY = {
    "study": "fig8",
    "seed": 3,
    "scenario": "fig8",
    "scenario_hash": "abc",
    "settings": {"estimator": "paper"},
}


def test_trial_is_stored_once_with_its_rows_and_key(tmp_path):
    path = tmp_path / "s.sqlite"
    with Store.open(path, IDENTITY, runs=4) as db:
        rows = [Row("tether", 1, {"e_m": 1.5}), Row("tether", None, {"p_m": float("nan")})]
        assert db.add_trial(2, (2,), rows, seconds=0.1)
        assert not db.add_trial(2, (2,), [Row("tether", 1, {"e_m": 99.0})])
        assert db.finished() == {2}
        stored = db.rows_of(2)
    assert [(r.strategy, r.configuration, r.metrics) for r in stored] == [
        ("tether", 1, {"e_m": 1.5}),
        ("tether", None, {"p_m": None}),  # NaN is stored as null (JSON has no NaN)
    ]
    with Store.open(path, IDENTITY, runs=4) as db:  # resumed
        assert db.spawn_key(2) == [2]
        assert db.finished() == {2}


def test_store_uses_wal(tmp_path):
    path = tmp_path / "s.sqlite"
    Store.open(path, IDENTITY, runs=1).close()
    mode = sqlite3.connect(path).execute("PRAGMA journal_mode").fetchone()[0]
    assert mode == "wal"


@pytest.mark.parametrize(
    ("key", "value", "shown_old", "shown_new"),
    [
        ("study", "fig11", '"fig8"', '"fig11"'),
        ("seed", 4, "3", "4"),
        ("scenario_hash", "abd", '"abc"', '"abd"'),
        ("settings", {"estimator": "joint"}, '{"estimator":"paper"}', '{"estimator":"joint"}'),
    ],
)
def test_store_with_other_settings_is_refused_with_the_exact_message(
    tmp_path, key, value, shown_old, shown_new
):
    path = tmp_path / "s.sqlite"
    with Store.open(path, IDENTITY, runs=2) as db:
        db.add_trial(0, (0,), [Row("tether", 1, {"e_m": 1.0})])
    with pytest.raises(StoreMismatchError) as err:
        Store.open(path, {**IDENTITY, key: value}, runs=2)
    assert str(err.value) == (
        f"store {path} was created with {key} = {shown_old}, but this run has "
        f"{key} = {shown_new}; pass another --store (an existing store is never overwritten)"
    )
    with Store.open(path, IDENTITY, runs=2) as db:  # untouched
        assert db.finished() == {0}


def test_foreign_file_is_never_overwritten(tmp_path):
    path = tmp_path / "notes.sqlite"
    path.write_text("my notes\n" * 100)
    with pytest.raises(StoreMismatchError, match="is not a tetherswarm store"):
        Store.open(path, IDENTITY, runs=1)
    assert path.read_text() == "my notes\n" * 100
    other = tmp_path / "other.sqlite"
    sqlite3.connect(other).execute("CREATE TABLE t (x)").connection.commit()
    with pytest.raises(StoreMismatchError, match="is not a tetherswarm store"):
        Store.open(other, IDENTITY, runs=1)


def test_runs_may_grow_and_are_remembered(tmp_path):
    path = tmp_path / "s.sqlite"
    Store.open(path, IDENTITY, runs=2).close()
    with Store.open(path, IDENTITY, runs=5) as db:
        assert db.meta["runs"] == 5
    with Store.open(path, IDENTITY, runs=3) as db:
        assert db.meta["runs"] == 5


def test_export_csv_has_one_row_per_trial_strategy_and_configuration(tmp_path):
    path = tmp_path / "s.sqlite"
    with Store.open(path, IDENTITY, runs=2) as db:
        db.add_trial(1, (1,), [Row("a", 1, {"x": 2.0}), Row("b", None, {"y": 0.25})])
        db.add_trial(0, (0,), [Row("a", 1, {"x": 1.0})])
        n = db.export_csv(tmp_path / "out" / "s.csv")
    with open(tmp_path / "out" / "s.csv") as fh:
        table = list(csv.DictReader(fh))
    assert n == 3
    assert [(r["trial"], r["strategy"], r["configuration"]) for r in table] == [
        ("0", "a", "1"),
        ("1", "a", "1"),
        ("1", "b", ""),
    ]
    assert float(table[2]["y"]) == 0.25 and table[2]["x"] == ""
    assert table[1]["spawn_key"] == "1"


@pytest.mark.parametrize(("version", "says"), [(0, "older"), (7, "newer")])
def test_a_store_of_another_format_is_refused_with_how_to_proceed(tmp_path, version, says):
    path = tmp_path / "s.sqlite"
    Store.open(path, IDENTITY, runs=1).close()
    with sqlite3.connect(path) as db:
        db.execute(f"PRAGMA user_version = {version}")
    before = path.read_bytes()
    with pytest.raises(StoreMismatchError, match=f"store format {version}, {says}") as err:
        Store.open(path, IDENTITY, runs=1)
    assert ("run the study again into a new --store" if version == 0 else "upgrade") in str(
        err.value
    )
    assert path.read_bytes() == before
