"""Seeded Monte Carlo runner: independent trial streams, any executor, a resumable store.

A *study* (:class:`Study`) is a named set of trials. Trial ``i`` of a study run with seed ``s``
draws all its randomness from ``numpy.random.SeedSequence(s).spawn(runs)[i]``, whose spawn
key ``(i,)`` is stored with its result, so any trial can be replayed alone
(:func:`replay_trial`). A trial is the picklable top-level function :func:`run_trial`
``(study name, trial index, spawn key, settings) -> rows``, executed on any
:class:`concurrent.futures.Executor`: in-process (``jobs=1``), a local process pool, or a Dask
distributed cluster (``client.get_executor()``). Local workers ignore Ctrl-C, are stopped by
the parent when it is interrupted, and exit by themselves when the parent dies, however it
dies (they watch its process). The parent process is the only writer of the
store and commits each trial as it finishes; the summary is computed from the store ordered by
trial index, so it does not depend on the executor, the number of workers or the order in
which trials complete, nor on whether the study was interrupted and resumed.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import select
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tetherswarm import registry
from tetherswarm.errors import TetherswarmError
from tetherswarm.experiments.statistics import CONFIDENCE, METHODS, metric_interval, metric_range
from tetherswarm.experiments.store import Row, Store, StoredRow, clean_value

#: Pending trials up to which a study runs in-process when ``--jobs`` is not given: starting
#: workers (each importing numpy, scipy and the package) costs more than it saves.
SMALL_STUDY = 4

#: Signature of a study's trial body: ``(trial index, its SeedSequence, settings) -> rows``.
TrialFunction = Callable[[int, np.random.SeedSequence, Mapping[str, Any]], list[Row]]


@dataclass(frozen=True)
class StudyOptions:
    """What the user chose on the command line for one study run.

    Parameters
    ----------
    runs : int or None
        Number of trials; None: the study's (or its scenario's) default.
    seed : int or None
        Seed of the trial streams; None: the study's (or its scenario's) default.
    estimator : str or None
        ``"paper"`` or ``"joint"``; None: the study's default (some studies run both).
    scenario : str or None
        Scenario file replacing the study's built-in scenario.
    overrides : tuple of str
        ``key=value`` overrides applied to the scenario.
    """

    runs: int | None = None
    seed: int | None = None
    estimator: str | None = None
    scenario: str | None = None
    overrides: tuple[str, ...] = ()


@dataclass(frozen=True)
class Prepared:
    """A study resolved for one run: its identity (for the store) and the trials' settings.

    Parameters
    ----------
    runs, seed : int
    identity : dict
        JSON-serialisable ``scenario``, ``scenario_hash`` and ``settings`` (the options that
        change results); with the study name and seed it identifies a store.
    settings : dict
        Passed to every trial; picklable (it may hold a scenario object).
    """

    runs: int
    seed: int
    identity: dict[str, Any]
    settings: dict[str, Any]


@dataclass(frozen=True)
class Study:
    """A named Monte Carlo study.

    Parameters
    ----------
    name : str
        Command-line name (``fig8``, ``table1`` ...).
    title : str
        One line describing the study (table and figure titles).
    trial : TrialFunction
        The body of one trial; a top-level function (pickled by reference).
    prepare : callable
        ``(StudyOptions) -> Prepared``.
    extras : callable or None
        ``(summary rows, stored rows, prepared) -> dict`` of study-specific additions to
        ``summary.json`` (fitted rates, formatted tables ...).
    module : str
        Module that defines and registers the study; workers import it before running a
        trial, so studies added by other modules work on every executor.
    """

    name: str
    title: str
    trial: TrialFunction
    prepare: Callable[[StudyOptions], Prepared]
    extras: Callable[[list[dict[str, Any]], list[StoredRow], Prepared], dict[str, Any]] | None = (
        None
    )
    module: str = "tetherswarm.experiments.studies"


class TrialFailed(TetherswarmError):
    """A trial raised; the message names it and how to replay it alone."""


# --- statistics ------------------------------------------------------------------------------
def summarize(rows: Iterable[StoredRow], level: float = CONFIDENCE) -> list[dict[str, Any]]:
    """Aggregate stored rows over trials: one summary row per strategy, configuration, metric.

    Rows appear in the order their (strategy, configuration, metric) first appears in the
    trial-ordered stream; undefined values (None) are left out of ``n``. Each row's interval
    respects its metric's range (:func:`~tetherswarm.experiments.statistics.metric_interval`):
    Wilson for fractions, Student t on the log scale for non-negative metrics; ``interval``
    names the method.
    """
    groups: dict[tuple[str, int | None, str], list[float]] = {}
    for r in rows:
        for metric, value in r.metrics.items():
            bucket = groups.setdefault((r.strategy, r.configuration, metric), [])
            if value is not None:
                bucket.append(float(value))
    out = []
    for (strategy, configuration, metric), values in groups.items():
        if values:
            mean, std, lo, hi, method = metric_interval(values, metric, level)
            ci = None if lo is None else [lo, hi]
        else:
            mean, std, ci, method = None, None, None, METHODS[metric_range(metric)]
        out.append(
            {
                "strategy": strategy,
                "configuration": configuration,
                "metric": metric,
                "mean": mean,
                "std": std,
                "ci99": ci,
                "interval": method,
                "n": len(values),
            }
        )
    return out


def find_rows(
    summary_rows: Sequence[Mapping[str, Any]],
    *,
    strategy: str | None = None,
    metric: str | None = None,
    configuration: int | str | None = "any",
) -> list[Mapping[str, Any]]:
    """Summary rows matching the given strategy, metric and configuration (``"any"``)."""
    return [
        r
        for r in summary_rows
        if (strategy is None or r["strategy"] == strategy)
        and (metric is None or r["metric"] == metric)
        and (configuration == "any" or r["configuration"] == configuration)
    ]


# --- executors -------------------------------------------------------------------------------
class SerialExecutor(Executor):
    """An executor that runs each call at submission, in this process (``--jobs 1``)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        """Run ``fn(*args, **kwargs)`` now; return a finished future."""
        future: Future[Any] = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # reported through the future, like any executor
            if isinstance(exc, KeyboardInterrupt | SystemExit):
                raise
            future.set_exception(exc)
        return future


@dataclass
class ExecutorInfo:
    """An open executor and how many trials to keep in flight on it."""

    executor: Executor
    workers: int
    description: str


def _watch_parent(pid: int) -> None:
    """Exit this worker as soon as process ``pid`` (the study's parent) has ended."""
    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError):  # not Linux >= 5.3: poll
        fd = None
    if fd is not None:
        select.select([fd], [], [])
        os._exit(1)
    while True:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            os._exit(1)
        except PermissionError:  # pragma: no cover - pid reused by another user's process
            os._exit(1)
        time.sleep(0.5)


def _worker_init(parent: int) -> None:
    """Set up a local worker: Ctrl-C is the parent's to handle; die with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def local_workers(jobs: int | None, trials: int | None = None) -> int:
    """Local worker processes for ``trials`` pending trials: ``min(jobs, cores, trials)``.

    Without ``jobs``, ``min(cores, trials)``, and 1 (in-process) for small studies of at most
    :data:`SMALL_STUDY` trials.
    """
    cores = os.cpu_count() or 1
    limit = cores if trials is None else max(1, min(cores, trials))
    if jobs is None:
        return 1 if trials is not None and trials <= SMALL_STUDY else limit
    if jobs < 1:
        raise TetherswarmError(f"--jobs: must be >= 1, got {jobs}")
    return min(int(jobs), limit)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's workers now (their trials are abandoned, never half-stored)."""
    processes = getattr(pool, "_processes", None) or {}
    for process in list(processes.values()):
        if process.is_alive():
            process.terminate()


@contextmanager
def open_executor(
    jobs: int | None = None, cluster: str | None = None, *, trials: int | None = None
) -> Iterator[ExecutorInfo]:
    """Open the executor that trials run on.

    Parameters
    ----------
    jobs : int or None
        Local worker processes; None: :func:`local_workers`; 1: in this process. Never
        more than the cores or the trials.
    cluster : str or None
        Address of a Dask distributed scheduler (``tcp://host:8786``); overrides ``jobs``.
        Needs the ``cluster`` extra.
    trials : int or None
        Trials to run (caps the workers).
    """
    if cluster:
        try:
            from dask.distributed import Client
        except ImportError:  # pragma: no cover - the extra is installed in CI
            raise TetherswarmError(
                "--cluster needs the 'cluster' extra: pip install 'tetherswarm[cluster]'"
            ) from None
        try:
            client = Client(cluster, set_as_default=False, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise TetherswarmError(
                f"cannot reach the Dask scheduler at {cluster}: {exc}"
            ) from None
        try:
            workers = max(1, sum(client.nthreads().values()))
            yield ExecutorInfo(client.get_executor(), workers, f"dask cluster {cluster}")
        finally:
            client.close()
        return
    n = local_workers(jobs, trials)
    if n == 1:
        yield ExecutorInfo(SerialExecutor(), 1, "1 process (serial)")
        return
    import multiprocessing

    # forkserver: workers never inherit the progress bar's thread (fork with threads can hang).
    ctx = multiprocessing.get_context("forkserver")
    pool = ProcessPoolExecutor(
        max_workers=n, mp_context=ctx, initializer=_worker_init, initargs=(os.getpid(),)
    )
    try:
        yield ExecutorInfo(pool, n, f"{n} local processes")
    except BaseException:  # interrupted or a trial failed: do not wait for running trials
        _stop_workers(pool)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


# --- trials ----------------------------------------------------------------------------------
#: Modules of the built-in studies (``studies`` registers the paper's, ``faults`` its own).
BUILTIN_STUDY_MODULES = ("tetherswarm.experiments.studies", "tetherswarm.experiments.faults")


def get_study(name: str, module: str | None = None) -> Study:
    """Return the registered study ``name`` (importing ``module``, which registers it).

    Without ``module``, an unknown ``name`` is looked for in the module of the same name,
    ``tetherswarm.experiments.<name>`` (dashes as underscores), which registers it on import:
    a study added in its own module needs no other edit to be runnable by name.
    """
    if name not in registry.names("study"):
        candidate = module or f"tetherswarm.experiments.{name.replace('-', '_')}"
        try:
            found = importlib.util.find_spec(candidate) is not None
        except (ImportError, ValueError):
            found = False
        if found:
            importlib.import_module(candidate)
    try:
        study: Study = registry.make("study", name)
    except KeyError:
        for module_name in BUILTIN_STUDY_MODULES:  # list the studies of every built-in module
            importlib.import_module(module_name)
        known = ", ".join(registry.names("study"))
        raise TetherswarmError(
            f"unknown experiment {name!r}; known: {known}, and calibrate (the motion-noise "
            "calibration)"
        ) from None
    return study


def run_trial(
    study: str, index: int, spawn_key: Sequence[int], settings: Mapping[str, Any]
) -> list[Row]:
    """Run trial ``index`` of ``study``: the unit of work sent to executors.

    The trial's randomness is ``SeedSequence(settings["seed"], spawn_key=spawn_key)``, which
    equals ``SeedSequence(seed).spawn(runs)[index]`` for ``spawn_key == (index,)``.
    """
    s = get_study(study, settings.get("module"))
    ss = np.random.SeedSequence(int(settings["seed"]), spawn_key=tuple(int(k) for k in spawn_key))
    return list(s.trial(int(index), ss, settings))


def code_version() -> str:
    """Return the package version and, in a git checkout, ``git describe --always --dirty``."""
    import subprocess

    import tetherswarm

    here = Path(tetherswarm.__file__).resolve().parent
    try:
        rev = subprocess.run(
            ["git", "-C", str(here), "describe", "--always", "--dirty"],
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        rev = ""
    return f"{tetherswarm.__version__}+{rev}" if rev else tetherswarm.__version__


def fresh_generator(ss: np.random.SeedSequence) -> np.random.Generator:
    """Return a generator on a *copy* of ``ss``: the same stream at every call.

    ``Generator.spawn`` advances the spawn counter of the generator's seed sequence, so two
    generators built on one ``SeedSequence`` object would give different children; common
    random numbers across the strategies of a trial need a fresh copy each time.
    """
    copy = np.random.SeedSequence(ss.entropy, spawn_key=ss.spawn_key, pool_size=ss.pool_size)
    return np.random.default_rng(copy)


def spawn_keys(seed: int, runs: int) -> list[tuple[int, ...]]:
    """Spawn keys of the ``runs`` trial streams of ``SeedSequence(seed)``."""
    return [tuple(c.spawn_key) for c in np.random.SeedSequence(seed).spawn(runs)]


@dataclass
class StudyRun:
    """What :func:`run_study` did."""

    summary: dict[str, Any]
    computed: int
    skipped: int
    seconds: float
    store: Path
    executor: str
    stored_rows: list[StoredRow] = field(default_factory=list)
    code: str = ""
    store_code: str = ""

    @property
    def rate(self) -> float:
        """Trials computed per second (0 if none)."""
        return self.computed / self.seconds if self.computed and self.seconds > 0 else 0.0


#: Identifies the format of ``summary.json`` and its version (1: no ``format`` key, Student-t
#: intervals for every metric, no ``versions``).
SUMMARY_FORMAT = "tetherswarm.summary/2"


def software_versions(code: str = "") -> dict[str, str]:
    """Versions of what computed a summary: tetherswarm (``code``), Python, numpy, scipy."""
    import platform

    import scipy

    return {
        "tetherswarm": code or code_version(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }


def build_summary(
    study: Study, prepared: Prepared, rows: list[StoredRow], code: str = ""
) -> dict[str, Any]:
    """Build the ``summary.json`` content of a study from its stored rows."""
    summary_rows = summarize(rows)
    summary: dict[str, Any] = {
        "format": SUMMARY_FORMAT,
        "experiment": study.name,
        "title": study.title,
        "runs": prepared.runs,
        "seed": prepared.seed,
        "trials": len({r.trial for r in rows}),
        **{k: prepared.identity[k] for k in ("scenario", "scenario_hash", "settings")},
        "confidence": CONFIDENCE,
        "versions": software_versions(code),
        "rows": summary_rows,
    }
    if study.extras is not None:
        summary.update(study.extras(summary_rows, rows, prepared))
    return summary


def _progress(enabled: bool, title: str) -> Any:
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.text import Text

    class RateColumn(ProgressColumn):
        def render(self, task: Any) -> Text:
            speed = task.finished_speed or task.speed
            return Text("  -.-- trials/s" if speed is None else f"{speed:6.2f} trials/s")

    return Progress(
        TextColumn(f"[bold]{title}"),
        BarColumn(),
        MofNCompleteColumn(),
        RateColumn(),
        TimeElapsedColumn(),
        TextColumn("left"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        disable=not enabled,
        transient=False,
    )


def run_study(
    name: str,
    options: StudyOptions | None = None,
    *,
    store: str | os.PathLike[str],
    jobs: int | None = None,
    cluster: str | None = None,
    progress: bool = True,
    max_trials: int | None = None,
) -> StudyRun:
    """Run (or resume) a study into ``store`` and summarise it.

    Parameters
    ----------
    name : str
        A registered study.
    options : StudyOptions
    store : path-like
        SQLite results store; created, or resumed if it holds the same study and settings.
    jobs, cluster :
        See :func:`open_executor`.
    progress : bool
        Show a progress bar (trials done, rate, time left) on stderr.
    max_trials : int or None
        Compute at most this many new trials, then summarise what is stored (for tests
        and benchmarks; None: all).

    Raises
    ------
    StoreMismatchError
        ``store`` was created for another study or with other settings.
    TrialFailed
        A trial raised; trials finished before it stay in the store.
    """
    study = get_study(name)
    prepared = study.prepare(options or StudyOptions())
    identity = {"study": study.name, "seed": prepared.seed, **prepared.identity}
    settings = {**prepared.settings, "seed": prepared.seed, "module": study.module}
    keys = spawn_keys(prepared.seed, prepared.runs)
    t0 = time.perf_counter()
    computed = 0
    code = code_version()
    with Store.open(store, identity, prepared.runs, code=code) as db:
        store_code = str(db.meta.get("code", ""))
        done = db.finished()
        pending = [i for i in range(prepared.runs) if i not in done]
        if max_trials is not None:
            pending = pending[: max(0, max_trials)]
        skipped = sum(1 for i in range(prepared.runs) if i in done)
        description = "nothing to do"
        if pending:
            with open_executor(jobs, cluster, trials=len(pending)) as info:
                description = info.description
                window = max(2, 2 * info.workers)
                todo = iter(pending)
                in_flight: dict[Future[list[Row]], tuple[int, float]] = {}
                bar = _progress(progress, study.name)
                with bar:
                    task = bar.add_task(study.name, total=prepared.runs, completed=skipped)

                    def top_up() -> None:
                        while len(in_flight) < window:
                            i = next(todo, None)
                            if i is None:
                                return
                            fut = info.executor.submit(run_trial, study.name, i, keys[i], settings)
                            in_flight[fut] = (i, time.perf_counter())

                    top_up()
                    while in_flight:
                        finished, _ = wait(list(in_flight), return_when=FIRST_COMPLETED)
                        failed: tuple[int, BaseException] | None = None
                        # Every trial that succeeded is stored before a failure is reported.
                        for fut in sorted(finished, key=lambda f: in_flight[f][0]):
                            i, started = in_flight.pop(fut)
                            exc = fut.exception()
                            if exc is not None:
                                failed = failed or (i, exc)
                                continue
                            db.add_trial(i, keys[i], fut.result(), time.perf_counter() - started)
                            computed += 1
                            bar.advance(task)
                        if failed is not None:
                            i, exc = failed
                            for other in in_flight:
                                other.cancel()
                            raise TrialFailed(
                                f"trial {i} (spawn key {list(keys[i])}) of {study.name} "
                                f"failed: {type(exc).__name__}: {exc}; the "
                                f"{len(db.finished())} finished trials are kept in "
                                f"{db.path}; replay it alone with "
                                f"`tetherswarm experiment {study.name} --replay {i}`"
                            ) from exc
                        top_up()
        rows = list(db.rows(prepared.runs))
        summary = build_summary(study, prepared, rows, code)
        path = db.path
    return StudyRun(
        summary=summary,
        computed=computed,
        skipped=skipped,
        seconds=time.perf_counter() - t0,
        store=path,
        executor=description,
        stored_rows=rows,
        code=code,
        store_code=store_code,
    )


def replay_trial(
    name: str,
    index: int,
    options: StudyOptions | None = None,
    *,
    spawn_key: Sequence[int] | None = None,
) -> list[Row]:
    """Re-run one trial alone, in this process, exactly as the study ran it.

    Parameters
    ----------
    name : str
        The study.
    index : int
        Trial index.
    options : StudyOptions
        The same options as the study run (seed, estimator, scenario ...).
    spawn_key : sequence of int, optional
        The stored spawn key (default ``(index,)``, what :func:`run_study` uses).
    """
    study = get_study(name)
    prepared = study.prepare(options or StudyOptions())
    settings = {**prepared.settings, "seed": prepared.seed, "module": study.module}
    key = tuple(spawn_key) if spawn_key is not None else (int(index),)
    return run_trial(study.name, index, key, settings)


def rows_as_json(rows: Iterable[Row | StoredRow]) -> str:
    """Rows as a JSON list (for ``--replay`` output and comparisons)."""
    return json.dumps(
        [
            {
                "strategy": r.strategy,
                "configuration": r.configuration,
                "metrics": {k: clean_value(v) for k, v in r.metrics.items()},
            }
            for r in rows
        ],
        indent=1,
        sort_keys=True,
    )


def write_summary(summary: Mapping[str, Any], out: str | os.PathLike[str]) -> Path:
    """Write ``summary.json`` into directory ``out`` (created); return its path."""
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    p = d / "summary.json"
    p.write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n")
    return p
