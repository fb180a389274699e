"""Processes and stores under signals and concurrency: nothing left running, nothing duplicated."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tetherswarm.experiments.monte_carlo import (
    Prepared,
    Study,
    StudyOptions,
    run_study,
)
from tetherswarm.experiments.store import Row, Store, StoreError
from tetherswarm.experiments.studies import STUDIES

SRC = Path(__file__).resolve().parents[2] / "src"
HANG_GUARD = 600.0  # seconds; not a timing assertion
IDENTITY = {"study": "s", "seed": 0, "scenario": None, "scenario_hash": None, "settings": {}}


def _session_alive(session: int) -> list[str]:
    """Processes of a session that are still running (zombies are dead and excluded)."""
    alive = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        state, sid = fields[0], int(fields[3])
        if sid == session and state != "Z":
            alive.append(f"{entry} {stat[: stat.rindex(')') + 1]}")
    return alive


def _start_study(out: Path) -> subprocess.Popen[str]:
    """A local-pool study in its own session; returns once a trial is stored."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "tetherswarm", "experiment", "fig8", "--runs", "60",
         "--jobs", "2", "--out", str(out), "--no-progress", "--no-plot"],
        env={**os.environ, "PYTHONPATH": str(SRC), "MPLBACKEND": "Agg"},
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    store = out / "fig8.sqlite"
    deadline = time.monotonic() + HANG_GUARD
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            with Store.read(store) as db:
                if db.finished():
                    return proc
        except Exception:  # not created yet
            pass
        time.sleep(0.2)
    proc.kill()
    raise AssertionError(f"the study never stored a trial: {proc.communicate()[1][-2000:]}")


def test_sigkill_of_a_study_leaves_no_process_alive(tmp_path: Path) -> None:
    proc = _start_study(tmp_path / "k")
    assert len(_session_alive(proc.pid)) >= 3  # the parent and its two workers at least
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=HANG_GUARD)
    time.sleep(5.0)
    assert _session_alive(proc.pid) == []
    with Store.read(tmp_path / "k" / "fig8.sqlite") as db:  # intact (quick_check on open)
        assert db.finished()


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_and_sigint_end_with_a_message_and_128_plus_n(
    tmp_path: Path, signum: signal.Signals
) -> None:
    proc = _start_study(tmp_path / "t")
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=HANG_GUARD)
    assert proc.returncode == 128 + signum
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines[-1].startswith(f"interrupted by {signum.name}: stopped;")
    assert "Traceback" not in err and "leaked" not in err
    time.sleep(1.0)
    assert _session_alive(proc.pid) == []
    with Store.read(tmp_path / "t" / "fig8.sqlite") as db:
        finished = db.finished()
        assert finished and len(finished) < 60
        assert {r.trial for r in db.rows()} == finished  # no trial half-stored


def test_a_second_writer_is_refused_with_a_message(tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    with Store.open(path, IDENTITY, runs=3):
        with pytest.raises(StoreError, match=rf"being written by another tetherswarm process "
                           rf"\(pid {os.getpid()}\); wait for it"):  # fmt: skip
            Store.open(path, IDENTITY, runs=3)
    with Store.open(path, IDENTITY, runs=3) as db:  # released on close
        assert db.meta["study"] == "s"


def test_concurrent_first_opens_never_fail_or_half_create(tmp_path: Path) -> None:
    for round_ in range(20):
        path = tmp_path / f"r{round_}.sqlite"
        barrier = threading.Barrier(3)
        outcomes: list[object] = []

        def opener(
            path: Path = path, barrier: threading.Barrier = barrier, outcomes: list = outcomes
        ) -> None:
            barrier.wait()
            try:
                store = Store.open(path, IDENTITY, runs=3)
            except StoreError as exc:
                outcomes.append(exc)
                return
            outcomes.append(store)
            time.sleep(0.05)
            store.close()

        threads = [threading.Thread(target=opener) for _ in range(3)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        opened = [o for o in outcomes if isinstance(o, Store)]
        refused = [o for o in outcomes if isinstance(o, StoreError)]
        assert len(opened) >= 1 and len(opened) + len(refused) == 3
        assert all("being written by another" in str(e) for e in refused)
        with Store.read(path) as db:
            assert db.meta["study"] == "s" and db.meta["runs"] == 3


def _slow_trial(index, ss, settings):
    time.sleep(0.02)
    return [Row("x", None, {"v": float(np.random.default_rng(ss).random())})]


def _prepare_slow(options):
    return Prepared(options.runs or 20, options.seed or 0,
                    {"scenario": None, "scenario_hash": None, "settings": {}}, {})  # fmt: skip


def test_concurrent_studies_on_one_store_never_duplicate_trials(tmp_path: Path) -> None:
    STUDIES["test-slow"] = Study("test-slow", "slow", _slow_trial, _prepare_slow, module=__name__)
    try:
        store = tmp_path / "c.sqlite"
        computed: list[int] = []
        refused: list[StoreError] = []

        def one() -> None:
            try:
                r = run_study("test-slow", StudyOptions(runs=20), store=store, jobs=1,
                              progress=False)  # fmt: skip
                computed.append(r.computed)
            except StoreError as exc:
                refused.append(exc)

        threads = [threading.Thread(target=one) for _ in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert sum(computed) == 20 and len(computed) + len(refused) == 2
        with Store.read(store) as db:
            assert db.finished() == set(range(20))
            assert len(list(db.rows())) == 20
    finally:
        del STUDIES["test-slow"]
