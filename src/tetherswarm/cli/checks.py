"""Checks of command-line arguments, made before any work starts.

Every command validates its output paths, stores, seeds and addresses here first, so a
mistake is reported in one line (exit status 2) before a trial is computed or a file written,
never after a long run whose result would then be lost.
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Sequence
from enum import StrEnum
from pathlib import Path

from tetherswarm import registry
from tetherswarm.errors import TetherswarmError

#: Exit statuses of every command (also in ``tetherswarm --help`` and the README).
EXIT_CODES = (
    (0, "success"),
    (2, "bad input (file, option, path, store, environment, missing extra) or an "
     "infeasible scenario; the message names it"),
    (3, "completed, with unresolved integrity events (see the run's events)"),
    (130, "interrupted by Ctrl-C (SIGINT); 128 + n for signal n, e.g. 143 for SIGTERM; "
     "finished trials stay in the store"),
)  # fmt: skip

#: Largest seed accepted (numpy seeds are unbounded; 2**63 - 1 keeps them SQLite integers).
MAX_SEED = 2**63 - 1
#: Most trials of one study (as the scenario schema's ``runs``).
MAX_RUNS = 10_000_000
#: Pseudo file systems no output may go to.
PSEUDO_FS = (Path("/proc"), Path("/sys"), Path("/dev"))
#: Figure formats matplotlib writes (``--plot`` suffixes).
FIGURE_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg", "eps", "ps", "tif", "tiff", "webp")


class ArgumentError(TetherswarmError):
    """A command-line argument that cannot work (exit status 2)."""


def registered_choices(kind: str, name: str) -> type[StrEnum]:
    """Return the choices of an option: a ``StrEnum`` of the registry's names of ``kind``.

    Made when the command's module is imported, so a strategy, estimator or backend
    registered before (a built-in one, or one of a module the user imported) is a choice:
    ``--help``, shell completion and the refusal of an unknown name (exit status 2, naming
    the option) list the registered names.

    >>> [c.value for c in registered_choices("backend", "Backend")]
    ['irsim', 'sim']
    """
    members = {value: value for value in registry.names(kind)}
    return StrEnum(name, members)  # type: ignore[return-value]  # a class, made at run time


def _nearest_existing(p: Path) -> Path:
    q = p
    while not q.exists() and q != q.parent:
        q = q.parent
    return q


def _resolved(p: Path, option: str) -> Path:
    try:
        return p.expanduser().resolve()
    except (OSError, RuntimeError) as exc:
        raise ArgumentError(f"{option} {p}: cannot be resolved ({exc})") from None


def _check_writable_dir(folder: Path, option: str, shown: Path) -> None:
    """Probe that a file can be created in ``folder`` (honest for root and read-only mounts)."""
    if not folder.is_dir():
        raise ArgumentError(f"{option} {shown}: {folder} is not a directory")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".tetherswarm-probe-")
    except OSError as exc:
        raise ArgumentError(
            f"{option} {shown}: cannot write in {folder} ({exc.strerror or exc})"
        ) from None
    os.close(fd)
    os.unlink(probe)


def _refuse_pseudo(resolved: Path, option: str, shown: Path) -> None:
    for root in PSEUDO_FS:
        if resolved == root or root in resolved.parents:
            raise ArgumentError(f"{option} {shown}: {root} is not a place for output files")


def check_output_dir(path: Path, option: str = "--out") -> None:
    """Check an output folder: a directory (or creatable) in a writable place.

    Raises
    ------
    ArgumentError
        It exists and is not a directory, lies under ``/proc``, ``/sys`` or ``/dev``, or no
        file can be created in it (or in its nearest existing parent).
    """
    resolved = _resolved(path, option)
    _refuse_pseudo(resolved, option, path)
    if resolved.exists() and not resolved.is_dir():
        raise ArgumentError(f"{option} {path}: exists and is not a directory")
    _check_writable_dir(_nearest_existing(resolved), option, path)


def check_output_file(path: Path, option: str, *, formats: Sequence[str] | None = None) -> None:
    """Check an output file: not a directory, with a known format, in a writable place.

    Parameters
    ----------
    formats : sequence of str, optional
        Allowed suffixes (without the dot, lower case); None: any.
    """
    resolved = _resolved(path, option)
    _refuse_pseudo(resolved, option, path)
    if resolved.is_dir():
        raise ArgumentError(f"{option} {path}: is a directory; give a file name")
    if formats is not None:
        suffix = resolved.suffix.lower().removeprefix(".")
        if suffix not in formats:
            raise ArgumentError(
                f"{option} {path}: unknown format {suffix!r} (use one of: {', '.join(formats)})"
                if suffix
                else f"{option} {path}: no file format suffix (use one of: {', '.join(formats)})"
            )
    if resolved.exists():
        if not os.access(resolved, os.W_OK):
            raise ArgumentError(f"{option} {path}: exists and is not writable")
        return
    _check_writable_dir(_nearest_existing(resolved.parent), option, path)


#: Largest input file (``plan.json``, ``result.json``) read [bytes].
MAX_INPUT_BYTES = 200_000_000


def read_input_file(path: Path, option: str, max_bytes: int = MAX_INPUT_BYTES) -> bytes:
    """Read a regular file of at most ``max_bytes`` (never a device, FIFO or socket).

    Opened without blocking (a FIFO does not hang), checked on the open descriptor, and read
    only up to the cap plus one byte (``/dev/zero`` cannot fill memory).
    """
    import stat

    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise ArgumentError(f"{option} {path}: {exc.strerror or exc}") from None
    except ValueError:
        raise ArgumentError(f"{option}: a NUL byte in the file name") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ArgumentError(f"{option} {path}: not a regular file")
        chunks: list[bytes] = []
        size = 0
        while size <= max_bytes:
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > max_bytes:
            raise ArgumentError(f"{option} {path}: larger than {max_bytes} bytes")
        return b"".join(chunks)
    finally:
        os.close(fd)


#: ``scheme://host:port`` (or ``host:port``) of a Dask scheduler.
_ADDRESS = re.compile(
    r"(?:(?P<scheme>tcp|tls|ws|wss|inproc|ucx)://)?"
    r"(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]{0,251}[A-Za-z0-9])?)"
    r"(?::(?P<port>[0-9]{1,5}))?"
)


def check_cluster_address(address: str) -> None:
    """Check a Dask scheduler address ``tcp://host:port`` (syntax only; no connection)."""
    m = _ADDRESS.fullmatch(address.strip())
    if m is None or (m.group("port") is not None and not 0 < int(m.group("port")) < 65536):
        raise ArgumentError(f"--cluster {address!r}: not a scheduler address like tcp://host:8786")
    if m.group("scheme") is None and m.group("port") is None:
        raise ArgumentError(
            f"--cluster {address!r}: give the scheduler's port, e.g. tcp://{m.group('host')}:8786"
        )


#: Optional dependencies a scenario may need: (module, extra, what needs it).
EXTRAS = {
    "ompl": ("ompl", "planner.path_method=rrtstar"),
    "deap": ("ga", "planner.allocation=ga"),
    "dask.distributed": ("cluster", "--cluster"),
}


def check_extra(module: str) -> None:
    """Check an optional dependency is importable, else name the extra to install."""
    import importlib

    extra, needed_by = EXTRAS[module]
    try:
        importlib.import_module(module)
    except ImportError:
        raise ArgumentError(
            f"{needed_by} needs the '{extra}' extra: pip install 'tetherswarm[{extra}]'"
        ) from None
