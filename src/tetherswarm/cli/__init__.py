"""Command-line interface: ``tetherswarm demo | validate | plan | run | plot | experiment | ...``.

Each command lives in its own module of this package and registers itself on :data:`app`.
Errors the user can fix (:class:`~tetherswarm.errors.TetherswarmError`) are printed without a
traceback and exit with status 2.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from typing import Annotated

import typer

from tetherswarm.errors import TetherswarmError

app = typer.Typer(
    name="tetherswarm",
    help="Closed-loop motion control of robotic swarms with tethers of mobile sensors.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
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


def fail(message: str) -> typer.Exit:
    """Print ``message`` to stderr and return the exit-status-2 exception to raise."""
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code=2)


#: Commands that take long enough to announce themselves before the (seconds of) imports.
LONG_COMMANDS = ("run", "demo", "plot", "experiment")


def _announce(argv: list[str]) -> None:
    """Print ``COMMAND: starting`` on stderr at once for a long command (not --quiet/--json)."""
    words = [a for a in argv if not a.startswith("-")]
    if words and words[0] in LONG_COMMANDS and not {"--quiet", "-q", "--json", "--help"} & set(
        argv
    ):
        print(f"{words[0]}: starting", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tetherswarm`` script."""
    _announce(sys.argv[1:] if argv is None else list(argv))
    _register()
    try:
        # Without standalone mode click returns (not raises) the code of a ``typer.Exit``.
        result = app(args=argv, prog_name="tetherswarm", standalone_mode=False)
    except TetherswarmError as exc:
        typer.echo(f"error: {exc}", err=True)
        return 2
    except typer.Exit as exc:
        return int(exc.exit_code)
    except typer.Abort:
        typer.echo("aborted", err=True)
        return 130
    except Exception as exc:  # click usage errors carry their own exit code
        # Recent typer vendors click (typer._click): its ClickException is not click's.
        show = getattr(exc, "show", None)
        if callable(show) and isinstance(getattr(exc, "exit_code", None), int):
            show()
            return 2
        raise
    return result if isinstance(result, int) and not isinstance(result, bool) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
