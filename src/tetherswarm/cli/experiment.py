"""``tetherswarm experiment NAME``: run (or resume) one of the paper's Monte Carlo studies."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from tetherswarm import registry
from tetherswarm.cli import app, fail
from tetherswarm.cli.checks import (
    MAX_RUNS,
    MAX_SEED,
    ArgumentError,
    check_cluster_address,
    check_extra,
    check_output_dir,
)


def _print_table(summary: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{summary['experiment']}: {summary.get('title', '')}")
    for col in ("strategy", "conf.", "metric", "mean", "std", "99% CI of the mean", "n"):
        table.add_column(
            col, justify="left" if col in ("strategy", "metric") else "right", no_wrap=True
        )

    def fmt(v: Any) -> str:
        return "-" if v is None else f"{v:.4g}"

    for r in summary["rows"]:
        ci = r["ci99"]
        table.add_row(
            r["strategy"],
            "-" if r["configuration"] is None else str(r["configuration"]),
            r["metric"],
            fmt(r["mean"]),
            fmt(r["std"]),
            "-" if ci is None else f"[{ci[0]:.4g}, {ci[1]:.4g}]",
            str(r["n"]),
        )
    console = Console()
    if not console.is_terminal:
        console = Console(width=140)  # files and pipes: no wrapping of the table
    console.print(table)
    if "table1" in summary:
        _print_table1(console, summary["table1"])
    for key in ("delta_overrides", "tip_error_slope_per_node", "connected_fraction",
                "generalization"):
        if key in summary:
            console.print(f"{key}: {json.dumps(summary[key])}")


def _print_table1(console: Any, rows: dict[str, Any]) -> None:
    from rich.table import Table

    table = Table(title="Table I: swarm-motion performance p_m (19), ours beside the paper's")
    for col in ("strategy", "mean", "std", "99% CI of the mean", "n", "paper mean",
                "paper std", "paper 99% CI", "tether connected", "failed runs"):
        table.add_column(col, justify="left" if col == "strategy" else "right", no_wrap=True)

    def ci(v: Any) -> str:
        return "-" if v is None else f"\\[{v[0]:.3f}, {v[1]:.3f}]"

    def num(v: Any) -> str:
        return "-" if v is None else f"{v:.3f}"

    for name, r in rows.items():
        p = r.get("paper") or {"mean": None, "std": None, "ci99": None}  # inchworm: none
        connected = r.get("tether_connected_fraction")
        table.add_row(
            name, num(r["mean"]), num(r["std"]), ci(r["ci99"]), str(r["n"]), num(p["mean"]),
            num(p["std"]), ci(p["ci99"]), "-" if connected is None else f"{connected:.1%}",
            str(r.get("failed_runs", 0)),
        )
    console.print(table)


@app.command()
def experiment(
    name: Annotated[
        str,
        typer.Argument(
            help="fig8, fig11, fig16, table1, a1-length, a1-landmark, a1-nodes, faults, "
            "calibrate, mrclam (--data DIR), or a study another module registered."
        ),
    ],
    runs: Annotated[
        int | None, typer.Option(min=1, max=MAX_RUNS, help="Trials (default: the paper's).")
    ] = None,
    seed: Annotated[
        int | None, typer.Option(min=0, max=MAX_SEED, help="Seed of the trial streams.")
    ] = None,
    jobs: Annotated[
        int | None,
        typer.Option(
            min=1,
            help="Local worker processes (default and at most: min(cores, trials); "
            "1: in-process).",
        ),
    ] = None,
    cluster: Annotated[
        str | None,
        typer.Option(help="Dask scheduler address, e.g. tcp://host:8786 (cluster extra)."),
    ] = None,
    store: Annotated[
        Path | None,
        typer.Option(help="SQLite results store (default: OUT/NAME.sqlite); re-running resumes."),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(help="Directory for summary.json and NAME.png (default: results/NAME)."),
    ] = None,
    estimator: Annotated[
        str | None,
        typer.Option(
            help=" or ".join(registry.names("estimator"))
            + " (default: the study's; table1 and A1 run paper and joint)."
        ),
    ] = None,
    scenario: Annotated[
        str | None, typer.Option(help="Scenario file replacing the study's built-in one.")
    ] = None,
    overrides: Annotated[
        list[str] | None,
        typer.Option("--set", help="Scenario override key=value (repeatable)."),
    ] = None,
    replay: Annotated[
        int | None,
        typer.Option(
            min=0,
            max=MAX_RUNS - 1,
            help="Re-run trial K alone (no store written) and print its rows.",
        ),
    ] = None,
    export_world: Annotated[
        int | None,
        typer.Option(
            help="Write generated world K of the study (generalization) as a scenario file "
            "into OUT and stop."
        ),
    ] = None,
    progress: Annotated[bool, typer.Option(help="Show a progress bar.")] = True,
    plot: Annotated[bool, typer.Option(help="Write OUT/NAME.png.")] = True,
    as_json: Annotated[
        bool,
        typer.Option(
            "--json", help="Print summary.json on stdout instead of the table (no progress)."
        ),
    ] = False,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="Print nothing but warnings and errors.")
    ] = False,
    dry_run: Annotated[
        bool,
        typer.Option(
            "--dry-run",
            help="Check the study, its scenario, the store and every option, then stop.",
        ),
    ] = False,
    data: Annotated[
        Path | None,
        typer.Option(help="Folder of a recorded run (mrclam: one MRCLAM data set run)."),
    ] = None,
) -> None:
    """Run or resume a study; print its table, write OUT/summary.json and OUT/NAME.png."""
    from tetherswarm.experiments.monte_carlo import (
        StudyOptions,
        get_study,
        replay_trial,
        rows_as_json,
        run_study,
        write_summary,
    )
    from tetherswarm.experiments.store import Store

    options = StudyOptions(
        runs=runs,
        seed=seed,
        estimator=estimator,
        scenario=scenario,
        overrides=tuple(overrides or ()),
    )
    out_dir = Path("results") / name if out is None else out
    if data is not None and name != "mrclam":
        raise ArgumentError(f"--data: only the mrclam experiment reads a data folder, not {name!r}")
    if cluster is not None:
        check_cluster_address(cluster)
        check_extra("dask.distributed")
    if replay is None:
        check_output_dir(out_dir, "--out")
    if name == "mrclam":
        from tetherswarm.experiments.mrclam import run_command

        run_command(data, out_dir, plot=plot, dry_run=dry_run)
        return
    if name == "calibrate":
        from tetherswarm.experiments.calibration import run_calibration

        if dry_run:
            typer.echo("dry run: calibrate: every option checked; nothing computed")
            return
        run_calibration(options, jobs=jobs, cluster=cluster, out=out_dir, progress=progress)
        return
    study = get_study(name)
    if export_world is not None:
        import importlib

        exporter = getattr(importlib.import_module(study.module), "export_world", None)
        if exporter is None:
            raise fail(f"--export-world: the {study.name} study has no generated worlds")
        typer.echo(f"world {export_world}: {exporter(options, export_world, out_dir)}")
        return
    store_path = out_dir / f"{study.name}.sqlite" if store is None else store
    prepared = study.prepare(options)  # the scenario is checked before anything is opened
    finished = Store.check(store_path, write=replay is None)
    if dry_run:
        typer.echo(
            f"dry run: {study.name}, {prepared.runs} trials (seed {prepared.seed}); store "
            f"{store_path}: "
            + ("new" if finished is None else f"{len(finished & set(range(prepared.runs)))} "
               "of them stored")
            + "; every option checked; nothing computed"
        )  # fmt: skip
        return
    if replay is not None:
        key = None
        stored_rows = None
        if store_path.exists():
            with Store.read(store_path) as db:
                key = db.spawn_key(replay)
                stored_rows = db.rows_of(replay) if key is not None else None
        rows = replay_trial(study.name, replay, options, spawn_key=key)
        text = rows_as_json(rows)
        typer.echo(text)
        if stored_rows is not None:
            same = text == rows_as_json(stored_rows)
            typer.echo(
                f"trial {replay} (spawn key {key}) "
                + ("matches the stored trial" if same else "DIFFERS from the stored trial"),
                err=True,
            )
            if not same:
                raise typer.Exit(code=1)
        return
    result = run_study(
        study.name,
        options,
        store=store_path,
        jobs=jobs,
        cluster=cluster,
        progress=progress and not (as_json or quiet),
    )
    if result.store_code != result.code and result.skipped:
        typer.echo(
            f"warning: {result.store} was created by code {result.store_code or '?'}, this is "
            f"{result.code}; its {result.skipped} earlier trials were not recomputed",
            err=True,
        )
    if not (as_json or quiet):
        _print_table(result.summary)
    path = write_summary(result.summary, out_dir)
    report = (
        f"{result.computed} trials computed, {result.skipped} resumed from {result.store} "
        f"({result.executor}, code {result.code}, {result.seconds:.1f} s"
        + (f", {result.rate:.2f} trials/s" if result.computed else "")
        + f"); summary: {path}"
    )
    if not quiet:
        typer.echo(report, err=as_json)  # with --json, stdout holds the summary only
    if plot:
        from tetherswarm.plotting.studies import plot_summary

        png = plot_summary(result.summary, out_dir / f"{study.name}.png")
        if not quiet:
            typer.echo(f"figure: {png}", err=as_json)
    if as_json:
        typer.echo(path.read_text(), nl=False)
