"""``tetherswarm schema [--markdown] [--out FILE]``: the scenario format, generated."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from tetherswarm.cli import app


@app.command()
def schema(
    as_markdown: Annotated[
        bool,
        typer.Option("--markdown", help="Print docs/SCENARIO_FORMAT.md instead of JSON Schema."),
    ] = False,
    out: Annotated[Path | None, typer.Option("--out", help="Write to this file.")] = None,
) -> None:
    """Print the scenario files' JSON Schema (generated from the scenario models).

    Point an editor's YAML support at it to check and complete scenario files; rules
    between fields stay with `tetherswarm validate`.
    """
    from tetherswarm.experiments.scenario_format import markdown, schema_text

    text = markdown() if as_markdown else schema_text()
    if out is None:
        typer.echo(text, nl=False)
    else:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
        typer.echo(f"wrote {out}", err=True)
