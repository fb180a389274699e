"""The results store of a Monte Carlo study: one SQLite database per study run.

Layout (``PRAGMA user_version`` = :data:`STORE_VERSION`):

- ``meta(key, value)``: what the store was created for: ``study``, ``seed``, ``scenario``
  (name), ``scenario_hash`` (content hash of the resolved scenario, run count and seed
  excluded), ``settings`` (JSON of the study options that change results, e.g. the
  estimator), ``runs`` (the largest run count ever requested).
- ``trials(trial, spawn_key, seconds)``: one row per *finished* trial; ``spawn_key`` is the
  JSON list of the trial's :class:`numpy.random.SeedSequence` spawn key, so the trial can be
  replayed alone.
- ``rows(trial, strategy, configuration, metrics)``: what a trial produced, one row per
  strategy and configuration (``configuration`` NULL for per-run metrics such as ``p_m``);
  ``metrics`` is a JSON object of metric name to value (``null`` for undefined).

The store is written by a single process (the parent of the worker pool), in WAL mode, one
transaction per finished trial: a trial's rows and its ``trials`` entry land together or not
at all, so a study killed at any instant resumes without losing or duplicating a trial. A
writer holds an exclusive lock on ``<store>.lock`` from before the store is created until it
is closed: a second writer is refused with a message (it never computes the same trials
twice), and concurrent first use cannot race on creating the tables. The kernel releases the
lock when its process dies, however it dies.

Opening an existing store with other settings is refused (:class:`StoreMismatchError`) with a
message naming the first difference; a store is never overwritten.
"""

from __future__ import annotations

import csv
import fcntl
import json
import os
import sqlite3
import tempfile
import urllib.parse
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tetherswarm.errors import TetherswarmError

#: Schema version of the store (``PRAGMA user_version``).
STORE_VERSION = 1

#: Identity keys of a store, in the order they are compared.
IDENTITY_KEYS = ("study", "seed", "scenario", "scenario_hash", "settings")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS trials (
    trial INTEGER PRIMARY KEY,
    spawn_key TEXT NOT NULL,
    seconds REAL
);
CREATE TABLE IF NOT EXISTS rows (
    trial INTEGER NOT NULL REFERENCES trials(trial),
    strategy TEXT NOT NULL,
    configuration INTEGER,
    metrics TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS rows_trial ON rows(trial);
"""


class StoreError(TetherswarmError):
    """A store that cannot be used: corrupted, read-only, in use by another writer."""


class StoreMismatchError(StoreError):
    """A store that was created for another study or with other settings."""


def _lock_path(p: Path) -> Path:
    return p.with_name(p.name + ".lock")


def _check_writable_folder(p: Path) -> None:
    """Check a file can be created next to ``p`` (its ``-wal``, ``-shm``, ``.lock``)."""
    folder = p.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise StoreError(f"store {p}: {folder} is not a directory")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".tetherswarm-probe-")
    except OSError as exc:
        raise StoreError(
            f"store {p}: cannot write in the folder {folder} ({exc.strerror or exc}); "
            "pass another --store"
        ) from None
    os.close(fd)
    os.unlink(probe)


def _blank(p: Path) -> bool:
    """Whether ``p`` is empty, or a store whose creation was cut short.

    (Before creation was atomic): version 0, only our tables, all of them empty.
    """
    if p.stat().st_size == 0:
        return True
    try:
        uri = "file:" + urllib.parse.quote(str(p.resolve())) + "?mode=ro"
        db = sqlite3.connect(uri, uri=True, isolation_level=None)
        try:
            version = db.execute("PRAGMA user_version").fetchone()[0]
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            if version != 0 or not tables <= {"meta", "trials", "rows"}:
                return False
            return all(
                db.execute(f"SELECT COUNT(*) FROM {t}").fetchone()[0] == 0 for t in sorted(tables)
            )
        finally:
            db.close()
    except sqlite3.DatabaseError:
        return False


def _create(p: Path, meta: Sequence[tuple[str, str]]) -> None:
    """Create a complete store at ``p`` atomically: built aside, then renamed into place.

    A process killed at any instant leaves either no store or a complete one (with its
    identity), never a file without tables. The caller holds the writer's lock.
    """
    tmp = p.with_name(f".{p.name}.{os.getpid()}.creating")
    for leftover in (tmp, Path(f"{tmp}-wal"), Path(f"{tmp}-shm")):
        leftover.unlink(missing_ok=True)
    db = sqlite3.connect(tmp, isolation_level=None)
    try:
        db.execute("PRAGMA journal_mode=WAL")
        db.executescript(_SCHEMA)
        db.execute(f"PRAGMA user_version = {STORE_VERSION}")
        db.execute("BEGIN IMMEDIATE")
        db.executemany("INSERT INTO meta(key, value) VALUES (?, ?)", meta)
        db.execute("COMMIT")
    finally:
        db.close()  # checkpoints: the WAL is folded into the file and removed
    for stale in (Path(f"{p}-wal"), Path(f"{p}-shm")):  # of a blank file being replaced
        stale.unlink(missing_ok=True)
    os.replace(tmp, p)


def _acquire_lock(p: Path) -> int:
    """Take the writer's lock of store ``p``; return its file descriptor."""
    lock = _lock_path(p)
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise StoreError(f"store {p}: cannot create its lock {lock} ({exc.strerror})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.read(fd, 64).decode("ascii", "replace").strip() or "?"
        os.close(fd)
        raise StoreError(
            f"store {p} is being written by another tetherswarm process (pid {holder}); "
            "wait for it to finish and re-run to resume, or pass another --store"
        ) from None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    return fd


@dataclass(frozen=True)
class Row:
    """One result row of a trial.

    Parameters
    ----------
    strategy : str
        ``"tether"``, ``"open_loop"``, ``"static"``, an estimator name, ...
    configuration : int or None
        Configuration index ``i`` (or node index, node count: whatever the study's x axis
        is); ``None`` for per-run metrics.
    metrics : mapping of str to float or None
        Metric values; ``None`` when undefined in this trial.
    """

    strategy: str
    configuration: int | None
    metrics: Mapping[str, float | None]


@dataclass(frozen=True)
class StoredRow:
    """A :class:`Row` read back from a store, with its trial index."""

    trial: int
    strategy: str
    configuration: int | None
    metrics: dict[str, float | None]


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no whitespace: equal settings give equal strings."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def clean_value(value: float | None) -> float | None:
    """Return a metric value as stored: a finite float or None (JSON has no NaN)."""
    if value is None:
        return None
    v = float(value)
    return v if v == v and v not in (float("inf"), float("-inf")) else None


class Store:
    """An open results store; use :meth:`open` to create or resume one.

    Only the parent process writes; workers return rows to it.
    """

    def __init__(self, path: Path, connection: sqlite3.Connection, lock: int | None = None) -> None:
        self.path = path
        self._db = connection
        self._lock = lock

    # --- opening -------------------------------------------------------------------------
    @classmethod
    def open(
        cls,
        path: str | os.PathLike[str],
        identity: Mapping[str, Any],
        runs: int,
        code: str = "",
    ) -> Store:
        """Create the store at ``path``, or resume it if it was made with the same identity.

        Parameters
        ----------
        path : path-like
            The SQLite file; its directory is created if missing.
        identity : mapping
            Values for :data:`IDENTITY_KEYS` (JSON-serialisable). ``runs`` is not part of
            the identity: a store may be extended with more runs (trial ``i`` has the same
            random stream whatever the run count, so the first ``N`` trials of a longer
            study are the ``N``-run study).
        runs : int
            Runs requested now; the store remembers the largest.
        code : str
            Version of the code computing the trials, recorded when the store is created
            (``meta["code"]``); not part of the identity: the caller compares it to warn.

        Raises
        ------
        StoreMismatchError
            The file exists and is not a tetherswarm store, or was created with another
            study, seed, scenario or settings.
        StoreError
            The store or its folder is not writable, it is corrupted, or another process is
            writing it.
        """
        p = Path(path)
        missing = [k for k in IDENTITY_KEYS if k not in identity]
        if missing:
            raise ValueError(f"Store.open: identity lacks {missing}")
        wanted = {k: canonical_json(identity[k]) for k in IDENTITY_KEYS}
        cls.check(p, write=True)
        p.parent.mkdir(parents=True, exist_ok=True)
        lock = _acquire_lock(p)
        try:
            return cls._open_locked(p, wanted, runs, code, lock)
        except BaseException:
            os.close(lock)
            raise

    @classmethod
    def _open_locked(
        cls, p: Path, wanted: dict[str, str], runs: int, code: str, lock: int
    ) -> Store:
        try:
            if not p.exists() or _blank(p):
                _create(p, [*wanted.items(), ("runs", str(runs)), ("code", canonical_json(code))])
            db = cls._connect_existing(p)
            stored = dict(db.execute("SELECT key, value FROM meta").fetchall())
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"store {p}: cannot be opened ({exc}); pass another --store") from None
        if not stored:  # new, or killed between creating the tables and writing the identity
            n_trials = db.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
            if n_trials:
                db.close()
                raise StoreMismatchError(
                    f"store {p} holds trials but no identity; pass another --store"
                )
            db.execute("BEGIN IMMEDIATE")
            db.executemany(
                "INSERT INTO meta(key, value) VALUES (?, ?)",
                [*wanted.items(), ("runs", str(runs)), ("code", canonical_json(code))],
            )
            db.execute("COMMIT")
            return cls(p, db, lock)
        for key in IDENTITY_KEYS:
            if stored.get(key) != wanted[key]:
                db.close()
                raise StoreMismatchError(
                    f"store {p} was created with {key} = {stored.get(key, 'null')}, "
                    f"but this run has {key} = {wanted[key]}; "
                    "pass another --store (an existing store is never overwritten)"
                )
        if runs > int(stored.get("runs", "0")):
            db.execute("UPDATE meta SET value = ? WHERE key = 'runs'", (str(runs),))
        return cls(p, db, lock)

    @classmethod
    def check(cls, path: str | os.PathLike[str], *, write: bool = True) -> set[int] | None:
        """Check, before any work, that a store can be used; nothing is created.

        Returns
        -------
        set of int or None
            The finished trials of an existing store; None if there is none yet.

        Raises
        ------
        StoreError
            Not a regular file, not a tetherswarm store or corrupted; with ``write``: the
            store or its folder is read-only.
        """
        p = Path(path)
        if not p.exists() or (p.is_file() and _blank(p)):
            if write:
                _check_writable_folder(p)
            return None
        if not p.is_file():
            raise StoreError(f"store {p}: is not a regular file; pass a file name to --store")
        if write and not os.access(p, os.W_OK):
            raise StoreError(f"store {p}: is read-only; pass another --store to write a new one")
        if write:
            _check_writable_folder(p)
        db = cls._connect_existing(p, read_only=not write)
        try:
            return {r[0] for r in db.execute("SELECT trial FROM trials")}
        except sqlite3.DatabaseError as exc:  # pragma: no cover - quick_check saw the damage
            raise StoreError(f"store {p}: is damaged ({exc}); pass another --store") from None
        finally:
            db.close()

    @staticmethod
    def _connect_existing(p: Path, *, read_only: bool = False) -> sqlite3.Connection:
        try:
            if read_only:
                uri = "file:" + urllib.parse.quote(str(p.resolve()))
                try:
                    db = sqlite3.connect(uri + "?mode=ro", uri=True, isolation_level=None)
                    db.execute("PRAGMA user_version").fetchone()
                except sqlite3.OperationalError:  # a WAL store in a read-only folder
                    db = sqlite3.connect(uri + "?immutable=1", uri=True, isolation_level=None)
            else:
                db = sqlite3.connect(p, isolation_level=None, timeout=30.0)
            version = db.execute("PRAGMA user_version").fetchone()[0]
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master")}
        except sqlite3.DatabaseError as exc:
            raise StoreMismatchError(
                f"store {p} exists and is not a tetherswarm store ({exc}); "
                "pass another --store (an existing file is never overwritten)"
            ) from None
        if not {"meta", "trials", "rows"} <= tables:
            db.close()
            raise StoreMismatchError(
                f"store {p} exists and is not a tetherswarm store (version {version}); "
                "pass another --store (an existing file is never overwritten)"
            )
        if version != STORE_VERSION:
            db.close()
            if version > STORE_VERSION:
                raise StoreMismatchError(
                    f"store {p} has store format {version}, newer than this tetherswarm's "
                    f"({STORE_VERSION}): upgrade tetherswarm to read it"
                )
            raise StoreMismatchError(
                f"store {p} has store format {version}, older than this tetherswarm's "
                f"({STORE_VERSION}): its trials are reproducible from the seed, so run the "
                "study again into a new --store (or export the old one to CSV with the "
                "tetherswarm release that wrote it); the old file is left as it is"
            )
        try:
            problems = [r[0] for r in db.execute("PRAGMA quick_check")]
            if not read_only:
                db.execute("PRAGMA journal_mode=WAL")
                db.execute("PRAGMA synchronous=NORMAL")
        except sqlite3.DatabaseError as exc:
            db.close()
            raise StoreError(f"store {p}: is damaged ({exc}); pass another --store") from None
        if problems != ["ok"]:
            db.close()
            raise StoreError(f"store {p}: is damaged ({problems[0]}); pass another --store")
        return db

    @classmethod
    def read(cls, path: str | os.PathLike[str]) -> Store:
        """Open an existing store for reading (export, inspection); it may be read-only."""
        p = Path(path)
        if not p.exists():
            raise StoreError(f"store {p} does not exist")
        if not p.is_file():
            raise StoreError(f"store {p}: is not a regular file")
        return cls(p, cls._connect_existing(p, read_only=True))

    def close(self) -> None:
        """Close the database (checkpointing the WAL) and release the writer's lock."""
        self._db.close()
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- metadata ------------------------------------------------------------------------
    @property
    def meta(self) -> dict[str, Any]:
        """The identity and run count the store was made with (values decoded)."""
        out: dict[str, Any] = {}
        for key, value in self._db.execute("SELECT key, value FROM meta"):
            out[key] = json.loads(value)
        return out

    # --- trials --------------------------------------------------------------------------
    def finished(self) -> set[int]:
        """Return the indices of the trials already stored."""
        return {r[0] for r in self._db.execute("SELECT trial FROM trials")}

    def add_trial(
        self,
        trial: int,
        spawn_key: Sequence[int],
        rows: Iterable[Row],
        seconds: float | None = None,
    ) -> bool:
        """Store a finished trial and its rows in one transaction.

        Returns ``False`` (and stores nothing) if the trial was already stored.
        """
        db = self._db
        db.execute("BEGIN IMMEDIATE")
        try:
            db.execute(
                "INSERT INTO trials(trial, spawn_key, seconds) VALUES (?, ?, ?)",
                (int(trial), canonical_json([int(k) for k in spawn_key]), seconds),
            )
        except sqlite3.IntegrityError:
            db.execute("ROLLBACK")
            return False
        try:
            db.executemany(
                "INSERT INTO rows(trial, strategy, configuration, metrics) VALUES (?, ?, ?, ?)",
                [
                    (
                        int(trial),
                        r.strategy,
                        None if r.configuration is None else int(r.configuration),
                        canonical_json({k: clean_value(v) for k, v in r.metrics.items()}),
                    )
                    for r in rows
                ],
            )
        except BaseException:
            db.execute("ROLLBACK")
            raise
        db.execute("COMMIT")
        return True

    def spawn_key(self, trial: int) -> list[int] | None:
        """Return the stored spawn key of a trial (None if not stored)."""
        r = self._db.execute("SELECT spawn_key FROM trials WHERE trial = ?", (trial,)).fetchone()
        return None if r is None else list(json.loads(r[0]))

    def rows(self, trials: int | None = None) -> Iterator[StoredRow]:
        """Yield the rows of trials ``0..trials-1`` (all if None) by trial, then insertion."""
        limit = -1 if trials is None else int(trials)
        q = (
            "SELECT trial, strategy, configuration, metrics FROM rows "
            "WHERE (? < 0 OR trial < ?) ORDER BY trial, rowid"
        )
        for trial, strategy, configuration, metrics in self._db.execute(q, (limit, limit)):
            yield StoredRow(trial, strategy, configuration, json.loads(metrics))

    def rows_of(self, trial: int) -> list[StoredRow]:
        """Return the rows of one trial, in insertion order."""
        q = (
            "SELECT trial, strategy, configuration, metrics FROM rows WHERE trial = ? "
            "ORDER BY rowid"
        )
        return [StoredRow(t, s, c, json.loads(m)) for t, s, c, m in self._db.execute(q, (trial,))]

    # --- export --------------------------------------------------------------------------
    def export_csv(self, path: str | os.PathLike[str]) -> int:
        """Write all rows as CSV; return the number of rows written.

        Columns: trial, spawn_key, strategy, configuration, then one per metric (the union
        over rows, in order of first appearance).
        """
        keys = dict(self._db.execute("SELECT trial, spawn_key FROM trials").fetchall())
        rows = list(self.rows())
        metric_names: dict[str, None] = {}
        for r in rows:
            for k in r.metrics:
                metric_names.setdefault(k)
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        with out.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["trial", "spawn_key", "strategy", "configuration", *metric_names])
            for r in rows:
                w.writerow(
                    [
                        r.trial,
                        " ".join(str(k) for k in json.loads(keys[r.trial])),
                        r.strategy,
                        "" if r.configuration is None else r.configuration,
                        *(
                            "" if r.metrics.get(k) is None else repr(r.metrics[k])
                            for k in metric_names
                        ),
                    ]
                )
        return len(rows)
