"""``tetherswarm plot RESULT.json [--out DIR]``: redraw a saved run's pictures.

Reads ``result.json`` and its sidecars (``result.npz``, ``result.plan.json``) and draws
``final.png``, ``errors.png`` and, when the run recorded frames (``run --animate``),
``run.gif``: the same functions on the same data as ``tetherswarm run``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from tetherswarm.cli import app, fail
from tetherswarm.cli.progress import Status


@app.command()
def plot(
    result: Annotated[Path, typer.Argument(help="result.json written by tetherswarm run.")],
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Directory for the pictures (default: plots/ beside RESULT)."),
    ] = None,
    animate: Annotated[
        bool,
        typer.Option("--animate/--no-animate", help="Write run.gif (when frames were recorded)."),
    ] = True,
    force: Annotated[bool, typer.Option("--force", help="Replace existing pictures.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")] = False,
) -> None:
    """Redraw final.png, errors.png and run.gif from a saved result.json."""
    from tetherswarm.cli.run import write_pictures
    from tetherswarm.experiments.result_files import read_result

    if not result.is_file():
        raise fail(f"{result}: no such file")
    target = result.parent / "plots" if out is None else out
    loaded = read_result(result)
    animate = animate and bool(loaded.frames)
    names = ["final.png", "errors.png", *(["run.gif"] if animate else [])]
    existing = [n for n in names if (target / n).exists()]
    if existing and not force:
        raise fail(f"--out {target}: {', '.join(existing)} exist; pass --force to replace them")
    with Status("plot", enabled=not quiet) as status:
        status.update("drawing")
        written = write_pictures(loaded, target, animate=animate, status=status)
    if not quiet:
        for path in written:
            typer.echo(f"wrote {path}")
