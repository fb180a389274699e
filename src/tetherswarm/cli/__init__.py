"""Command-line interface: ``tetherswarm demo | validate | plan | run | plot | experiment | ...``.

Each command lives in its own module of this package and registers itself on :data:`app`.
Errors the user can fix (:class:`~tetherswarm.errors.TetherswarmError`, and the operating
system's refusals such as a full disk) are printed in one line without a traceback and exit
with status 2; SIGINT and SIGTERM end with a one-line message and status 128 + the signal
number (:data:`tetherswarm.cli.checks.EXIT_CODES`).
"""

from __future__ import annotations

import importlib
import importlib.util
import signal
import sys
import threading
from types import FrameType
from typing import Annotated, Any

import typer

from tetherswarm.cli.checks import EXIT_CODES
from tetherswarm.errors import TetherswarmError

#: The exit statuses, as printed at the end of every ``--help``.
EXIT_HELP = "Exit status: " + "; ".join(f"{code}: {text}" for code, text in EXIT_CODES) + "."

app = typer.Typer(
    name="tetherswarm",
    help="Closed-loop motion control of robotic swarms with tethers of mobile sensors.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    epilog=EXIT_HELP,
)

def _version(value: bool) -> None:
    if value:
        from tetherswarm import __version__

        typer.echo(f"tetherswarm {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Closed-loop motion control of robotic swarms with tethers of mobile sensors."""


#: Command modules, in the order their commands are listed in ``--help``.
COMMAND_MODULES = (
    "demo", "validate", "plan", "run", "plot", "experiment", "export", "export_plan", "schema"
)


def _register() -> None:
    for name in COMMAND_MODULES:
        qualified = f"{__name__}.{name}"
        if importlib.util.find_spec(qualified) is not None:
            importlib.import_module(qualified)
    for info in app.registered_commands:
        if info.epilog is None:
            info.epilog = EXIT_HELP


class Terminated(KeyboardInterrupt):
    """SIGTERM (or another terminating signal), delivered like Ctrl-C.

    So every ``finally`` and context manager runs: pools shut down, stores close, nothing
    half-written stays.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


#: The signal that interrupted the command (typer turns Ctrl-C into a bare status 130).
_received: list[int] = []


def _terminate(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)
    raise Terminated(signum)


def _interrupted(signum: int) -> int:
    """Print the one-line message of an interrupt; return its exit status ``128 + n``."""
    name = signal.Signals(signum).name
    typer.echo(
        f"interrupted by {name}: stopped; finished trials and files already written are kept "
        "(re-run the same command to resume a study)",
        err=True,
    )
    return 128 + int(signum)


def fail(message: str) -> typer.Exit:
    """Print ``message`` to stderr and return the exit-status-2 exception to raise."""
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code=2)


#: Commands that take long enough to announce themselves before the (seconds of) imports.
LONG_COMMANDS = ("run", "demo", "plot")


def _announce(argv: list[str]) -> None:
    """Print ``COMMAND: starting`` on stderr at once for a long command.

    Not with --quiet, --json, --no-progress or --help: those ask for no progress output.
    """
    words = [a for a in argv if not a.startswith("-")]
    quiet = {"--quiet", "-q", "--json", "--no-progress", "--help"}
    if words and words[0] in LONG_COMMANDS and not quiet & set(argv):
        print(f"{words[0]}: starting", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tetherswarm`` script."""
    _announce(sys.argv[1:] if argv is None else list(argv))
    handled = (signal.SIGINT, signal.SIGTERM)
    previous: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        previous = {s: signal.signal(s, _terminate) for s in handled}
    _received.clear()
    try:
        _register()
        # Without standalone mode click returns (not raises) the code of a ``typer.Exit``.
        result = app(args=argv, prog_name="tetherswarm", standalone_mode=False)
    except TetherswarmError as exc:
        if _received:  # a store or pool reporting the interrupt in its own words
            return _interrupted(_received[0])
        typer.echo(f"error: {exc}", err=True)
        return 2
    except typer.Exit as exc:
        return _interrupted(_received[0]) if _received else int(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt):  # click turns KeyboardInterrupt into Abort
        return _interrupted(_received[0] if _received else signal.SIGINT)
    except OSError as exc:  # the system refused: a full disk, a vanished folder, ...
        where = f"{exc.filename}: " if exc.filename else ""
        typer.echo(f"error: {where}{exc.strerror or exc}", err=True)
        return 2
    except MemoryError:
        typer.echo("error: out of memory; the scenario is too large for this machine", err=True)
        return 2
    except Exception as exc:  # click usage errors carry their own exit code
        # Recent typer vendors click (typer._click): its ClickException is not click's.
        show = getattr(exc, "show", None)
        if callable(show) and isinstance(getattr(exc, "exit_code", None), int):
            show()
            return 2
        raise
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if _received:
        return _interrupted(_received[0])
    return result if isinstance(result, int) and not isinstance(result, bool) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
