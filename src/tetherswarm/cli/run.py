"""``tetherswarm run SCENARIO [--strategy ...] [--estimator ...] [--seed N] [--out DIR] ...``.

Runs one strategy on a scenario, prints a per-configuration table, and writes
``DIR/result.json``, ``DIR/final.png`` (desired vs. true final positions with the tethers,
like the paper's Figs. 14-15) and, with ``--animate``, ``DIR/run.gif``.
"""

from __future__ import annotations

import json
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from tetherswarm.cli import app
from tetherswarm.cli.checks import MAX_SEED, check_output_dir
from tetherswarm.errors import RunAborted
from tetherswarm.experiments.scenario import (
    load_scenario,
    resolve_scenario_path,
)
from tetherswarm.experiments.single_run import RunResult, run_scenario

#: Exit status of a run that completed with unresolved integrity events.
EXIT_INTEGRITY = 3


class Strategy(StrEnum):
    """Strategies of ``--strategy``."""

    tether = "tether"
    open_loop = "open-loop"
    static = "static"


class Estimator(StrEnum):
    """Estimators of ``--estimator``."""

    paper = "paper"
    joint = "joint"


class Backend(StrEnum):
    """Simulators of ``--backend``."""

    sim = "sim"
    irsim = "irsim"



def _mm(x: float | None) -> str:
    return "-" if x is None else f"{x:.2f}"


def result_table(result: RunResult) -> Table:
    """One row per configuration: errors (eqs. 6, 17, 18), bound, corrections, connectivity.

    ``b95`` is the mean of the robots' 95 % position bounds from the controller's covariance
    (each robot's is in ``result.json``).
    """
    t = Table(title=f"{result.scenario}: {result.strategy} (seed {result.seed}, "
                    f"estimator {result.estimator or '-'})")  # fmt: skip
    for name in ("C", "point", "e_m initial", "e_m final", "ê_m", "b95", "e_l", "corr.",
                 "connected", "tether"):  # fmt: skip
        t.add_column(name, justify="left" if name in ("C", "point") else "right", no_wrap=True)
    for c in result.configurations:
        frac = "-" if c.connectivity_fraction is None else f"{c.connectivity_fraction:.0%}"
        held = "-" if c.tether_connected is None else ("yes" if c.tether_connected else "NO")
        bound = _mm(float(c.bound95.mean())) if len(c.bound95) else "-"
        t.add_row(f"C{c.index}", c.connectivity_point or "-", _mm(c.e_m_initial),
                  _mm(c.e_m_final), _mm(c.e_m_hat_final), bound, _mm(c.e_l),
                  str(c.corrections), frac, held)  # fmt: skip
    return t


def events_table(result: RunResult) -> Table:
    """One row per event: when (configuration, stage), what, who, what was done, outcome."""
    t = Table(title="events (paper IV.C)")
    for name in ("C", "stage", "event", "members", "what was done", "outcome"):
        t.add_column(name, no_wrap=name not in ("what was done",))
    names = result.roster.name
    for e in result.events:
        outcome = "-" if e.recovered is None else ("recovered" if e.recovered else "NOT recovered")
        t.add_row(f"C{e.configuration}", e.stage, e.kind,
                  " ".join(names(m) for m in e.members) or "-", e.detail, outcome)  # fmt: skip
    return t


def write_outputs(result: RunResult, out: Path, *, animate: bool) -> list[Path]:
    """Write ``result.json``, ``final.png`` and (``animate``) ``run.gif`` into ``out``."""
    from tetherswarm.plotting.run import animate_run, plot_final, save_figure

    out.mkdir(parents=True, exist_ok=True)
    written = [out / "result.json"]
    written[0].write_text(json.dumps(result.to_dict(), indent=1))
    written.append(save_figure(plot_final(result), out / "final.png"))
    if animate:
        written.append(animate_run(result, out / "run.gif"))
    return written


@app.command()
def run(
    scenario: Annotated[str, typer.Argument(help="Scenario YAML file or built-in name.")],
    strategy: Annotated[
        Strategy, typer.Option("--strategy", help="Swarm-motion strategy.")
    ] = Strategy.tether,
    estimator: Annotated[
        Estimator | None,
        typer.Option("--estimator", help="Localization method (default: the scenario's)."),
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option("--seed", min=0, max=MAX_SEED, help="Noise seed (default: the scenario's)."),
    ] = None,
    out: Annotated[
        Path, typer.Option("--out", help="Output directory (created if missing).")
    ] = Path("tetherswarm-run"),
    animate: Annotated[bool, typer.Option("--animate", help="Also write run.gif.")] = False,
    backend: Annotated[
        Backend, typer.Option("--backend", help="Simulator: ours or IR-SIM.")
    ] = Backend.sim,
    overrides: Annotated[
        list[str] | None,
        typer.Option("--set", help="Override a scenario field, e.g. sensors.n_sensors=6."),
    ] = None,
    replan: Annotated[
        bool,
        typer.Option(
            "--replan/--no-replan",
            help="Re-plan online on obstacles, lost sensors and failed switches (IV.C).",
        ),
    ] = True,
    dry_run: Annotated[
        bool,
        typer.Option("--dry-run", help="Check the scenario and every option, then stop."),
    ] = False,
) -> None:
    """Run one strategy on a scenario and score it against the simulator's truth.

    A run that cannot continue writes everything done up to then, then exits with status 2.
    A run that completes with unresolved integrity events (a localization no solution of
    which was consistent, a lost robot not recovered) says so and exits with status
    :data:`EXIT_INTEGRITY` (3).
    """
    check_output_dir(out)
    sc = load_scenario(resolve_scenario_path(scenario), overrides or ())
    if backend is Backend.irsim:
        from tetherswarm.adapters.irsim import import_irsim

        import_irsim()  # a missing extra is reported before the run, not after planning
    setup = sc.setup()
    if dry_run:
        typer.echo(f"dry run: {sc.source} is valid and every option checked; nothing run")
        return
    stopped: RunAborted | None = None
    try:
        result = run_scenario(
            setup,
            strategy=strategy.value,
            estimator=estimator.value if estimator is not None else None,
            seed=seed,
            backend=backend.value,
            record_frames=animate,
            replanning=replan,
        )
    except RunAborted as exc:
        if not isinstance(exc.partial, RunResult):
            raise
        stopped, result = exc, exc.partial
    console = Console()
    console.print(result_table(result))
    console.print(
        f"p_m (eq. 19) = {result.p_m:.4f}; sensors used: {result.sensors_used}; "
        f"events: {len(result.events)}; {result.timings['total']:.2f} s"
    )
    if result.events:
        console.print(events_table(result))
    unresolved = result.unresolved
    if unresolved:
        names = result.roster.name
        who = sorted({names(m) for e in unresolved for m in e.members})
        console.print(
            f"[bold red]integrity: {len(unresolved)} unresolved event(s)[/] "
            f"({', '.join(sorted({e.kind for e in unresolved}))}; {' '.join(who)}): "
            "the controller does not know where these members are."
        )
    for path in write_outputs(result, out, animate=animate):
        console.print(f"wrote {path}")
    if stopped is not None:
        raise stopped
    if unresolved:
        raise typer.Exit(EXIT_INTEGRITY)
