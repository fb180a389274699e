"""``tetherswarm export STORE --csv FILE``: a results store as one CSV table."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from tetherswarm.cli import app, fail
from tetherswarm.cli.checks import check_output_file


@app.command()
def export(
    store: Annotated[Path, typer.Argument(help="SQLite results store of a study.")],
    csv: Annotated[
        Path,
        typer.Option(
            help="CSV file to write: one row per trial, strategy and configuration; one "
            "column per metric."
        ),
    ],
) -> None:
    """Export a results store to CSV."""
    from tetherswarm.experiments.store import Store

    if not store.exists():
        raise fail(f"store {store} does not exist")
    check_output_file(csv, "--csv")
    with Store.read(store) as db:
        meta = db.meta
        n = db.export_csv(csv)
    typer.echo(f"{n} rows of {meta.get('study')} (seed {meta.get('seed')}) written to {csv}")
