"""``tetherswarm run SCENARIO [--strategy ...] [--estimator ...] [--seed N] [--out DIR] ...``.

Runs one strategy on a scenario, prints a per-configuration table, and writes
``DIR/result.json``, ``DIR/final.png`` (desired vs. true final positions with the tethers,
like the paper's Figs. 14-15) and, with ``--animate``, ``DIR/run.gif``.
"""

from __future__ import annotations

import json
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from tetherswarm import registry
from tetherswarm.cli import app, fail
from tetherswarm.cli.checks import MAX_SEED, check_output_dir, registered_choices
from tetherswarm.cli.progress import Status
from tetherswarm.errors import RunAborted
from tetherswarm.experiments.scenario import (
    load_scenario,
    resolve_scenario_path,
)
from tetherswarm.experiments.single_run import RunResult, run_scenario
from tetherswarm.planning.types import Plan

#: Exit status of a run that completed with unresolved integrity events.
EXIT_INTEGRITY = 3


if TYPE_CHECKING:  # the members are the registry's names, known when the module is imported

    class Strategy(StrEnum):
        """Strategies of ``--strategy``."""

    class Estimator(StrEnum):
        """Estimators of ``--estimator``."""

    class Backend(StrEnum):
        """Simulators of ``--backend``."""

else:
    Strategy = registered_choices("strategy", "Strategy")
    Estimator = registered_choices("estimator", "Estimator")
    Backend = registered_choices("backend", "Backend")

DEFAULT_STRATEGY = Strategy("tether")
DEFAULT_BACKEND = Backend("sim")


def _mm(x: float | None) -> str:
    return "-" if x is None else f"{x:.2f}"


def result_table(result: RunResult) -> Table:
    """One row per configuration: errors (eqs. 6, 17, 18), bound, corrections, connectivity.

    ``b95`` is the mean of the robots' 95 % position bounds from the controller's covariance
    (each robot's is in ``result.json``).
    """
    t = Table(title=f"{result.scenario}: {result.strategy} (seed {result.seed}, "
                    f"estimator {result.estimator or '-'})")  # fmt: skip
    # Short two-line headers keep the table inside 80 columns; a narrower terminal folds a cell
    # rather than cutting it to "…" (a number must never be shown truncated).
    for name in ("C", "point", "e_m\ninitial", "e_m\nfinal", "ê_m", "b95", "e_l", "corr.",
                 "conn.", "tether"):  # fmt: skip
        t.add_column(name, justify="left" if name in ("C", "point") else "right",
                     overflow="fold")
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


def write_outputs(
    result: RunResult, out: Path, *, animate: bool, status: Any = None
) -> list[Path]:
    """Write ``result.json`` (with its sidecars) and the pictures of :func:`write_pictures`."""
    from tetherswarm.experiments.result_files import write_result

    written = write_result(result, out / "result.json")
    return written + write_pictures(result, out, animate=animate, status=status)


def write_pictures(
    result: RunResult, out: Path, *, animate: bool, status: Any = None
) -> list[Path]:
    """Write ``final.png``, ``errors.png`` and (``animate``, with frames) ``run.gif``."""
    from tetherswarm.plotting.run import animate_run, plot_errors, plot_final, save_figure

    written = [save_figure(plot_final(result), out / "final.png")]
    written.append(save_figure(plot_errors({result.strategy: result}), out / "errors.png"))
    if animate:
        written.append(
            animate_run(result, out / "run.gif", progress=None if status is None else status.frames)
        )
    return written


def default_out(
    scenario: str,
    strategy: str,
    estimator: str | None,
    backend: str,
    seed: int,
    overrides: list[str],
    *,
    replan: bool = True,
    plan_text: str | None = None,
) -> Path:
    """``tetherswarm-run/<scenario>-<strategy>-<estimator>-<backend>-seed<N>[-set<hash>]...``.

    Named from everything that changes the result: two runs that differ in any of it never
    share a folder. ``--set`` overrides are hashed in their order (a later one wins).

    >>> default_out("fig11", "tether", "paper", "sim", 11, [])
    PosixPath('tetherswarm-run/fig11-tether-paper-sim-seed11')
    >>> default_out("fig11", "open-loop", None, "sim", 2, ["sensors.n_sensors=6"]).name
    'fig11-open-loop-sim-seed2-set76a157'
    """
    import hashlib

    parts = [scenario, strategy, *([estimator] if estimator else []), backend, f"seed{seed}"]
    if overrides:
        parts.append("set" + hashlib.sha256("\n".join(overrides).encode()).hexdigest()[:6])
    if not replan:
        parts.append("noreplan")
    if plan_text is not None:
        parts.append("plan" + hashlib.sha256(plan_text.encode()).hexdigest()[:6])
    safe = "-".join(parts).replace("/", "_").replace(" ", "_")
    return Path("tetherswarm-run") / safe


def refuse_overwrite(out: Path, force: bool) -> None:
    """Raise exit status 2 if ``out`` already holds a run and ``force`` is not given."""
    if not force and (out / "result.json").exists():
        raise fail(
            f"--out {out}: already holds a run (result.json); pass --force to replace it "
            "or choose another --out"
        )


def check_plan(plan: Plan, setup: Any, path: Path) -> None:
    """Exit 2 unless ``plan`` was made for ``setup``: configurations, sensors and known world."""
    from tetherswarm.planning.serialize import world_to_dict

    name = f"--plan {path}"
    want, got = setup.configurations, plan.configurations
    if len(got) != len(want):
        raise fail(f"{name}: {len(got) - 1} configurations, scenario {setup.name} has "
                   f"{len(want) - 1}")  # fmt: skip
    for i, (a, b) in enumerate(zip(got, want, strict=True)):
        if a.p_GR.shape != b.p_GR.shape or not np.allclose(a.p_GR, b.p_GR, atol=1e-6):
            raise fail(f"{name}: configuration C{i} differs from scenario {setup.name}'s "
                       "(robot positions)")  # fmt: skip
    if plan.params.n_sensors != setup.roster.n_sensors:
        raise fail(f"{name}: planned for {plan.params.n_sensors} sensors, scenario "
                   f"{setup.name} has {setup.roster.n_sensors}")  # fmt: skip
    if world_to_dict(plan.world) != world_to_dict(setup.world.known()):
        raise fail(f"{name}: planned for another world (obstacles, landmarks or bounds) than "
                   f"scenario {setup.name}'s known world")  # fmt: skip


def load_plan(path: Path) -> tuple[Plan, str]:
    """Read a ``plan.json`` (exit 2 with the reason if it is not one)."""
    from tetherswarm.cli.checks import read_input_file
    from tetherswarm.planning.serialize import plan_from_dict

    raw = read_input_file(path, "--plan")
    try:
        text = raw.decode("utf-8")
        return plan_from_dict(json.loads(text)), text
    except OSError as exc:
        raise fail(f"--plan {path}: {exc.strerror or exc}") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise fail(f"--plan {path}: not a plan.json ({type(exc).__name__}: {exc})") from None


def run_summary(result: RunResult, written: list[Path]) -> dict[str, Any]:
    """Return the machine-readable summary ``--json`` prints (docs/RESULT_FORMAT.md)."""

    def num(x: float | None) -> float | None:
        return None if x is None or not np.isfinite(x) else float(x)

    return {
        "format": "tetherswarm.run-summary/1",
        "scenario": result.scenario,
        "strategy": result.strategy,
        "estimator": result.estimator,
        "backend": result.backend,
        "seed": result.seed,
        "p_m": num(result.p_m),
        "aborted": result.aborted,
        "sensors_used": result.sensors_used,
        "events": len(result.events),
        "configurations": [
            {
                "index": c.index,
                "connectivity_point": c.connectivity_point,
                "e_m_initial": num(c.e_m_initial),
                "e_m_final": num(c.e_m_final),
                "e_m_hat_final": num(c.e_m_hat_final),
                "e_l": num(c.e_l),
                "corrections": c.corrections,
                "tether_connected": c.tether_connected,
            }
            for c in result.configurations
        ],
        "seconds": result.timings.get("total"),
        "files": [str(p) for p in written],
    }


@app.command()
def run(
    scenario: Annotated[str, typer.Argument(help="Scenario YAML file or built-in name.")],
    strategy: Annotated[
        Strategy, typer.Option("--strategy", help="Swarm-motion strategy.")
    ] = DEFAULT_STRATEGY,
    estimator: Annotated[
        Estimator | None,
        typer.Option("--estimator", help="Localization method (default: the scenario's)."),
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option("--seed", min=0, max=MAX_SEED, help="Noise seed (default: the scenario's)."),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Output directory (created if missing; default: tetherswarm-run/ and a name "
            "made of scenario, strategy, estimator, backend, seed and a hash of --set).",
        ),
    ] = None,
    animate: Annotated[bool, typer.Option("--animate", help="Also write run.gif.")] = False,
    backend: Annotated[
        Backend, typer.Option("--backend", help="Simulator: ours or IR-SIM.")
    ] = DEFAULT_BACKEND,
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
    plan_file: Annotated[
        Path | None,
        typer.Option(
            "--plan",
            help="Execute this plan.json (tetherswarm plan --out) instead of planning; it must "
            "have been made for this scenario.",
        ),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Replace a run already in the output directory.")
    ] = False,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")
    ] = False,
    as_json: Annotated[
        bool,
        typer.Option("--json", help="Print a machine-readable summary on stdout (no tables)."),
    ] = False,
    dry_run: Annotated[
        bool,
        typer.Option("--dry-run", help="Check the scenario and every option, then stop."),
    ] = False,
) -> None:
    """Run one strategy on a scenario and score it against the simulator's truth.

    Writes result.json (with result.npz and result.plan.json beside it, docs/RESULT_FORMAT.md),
    final.png, errors.png and, with --animate, run.gif. A run that cannot continue writes
    everything done up to then, then exits with status 2.
    A run that completes with unresolved integrity events (a localization no solution of
    which was consistent, a lost robot not recovered) says so and exits with status
    :data:`EXIT_INTEGRITY` (3).
    """
    if out is not None:
        check_output_dir(out)
    with Status("run", enabled=not (quiet or as_json or dry_run)) as status:
        status.update("loading the scenario")
        sc = load_scenario(resolve_scenario_path(scenario), overrides or ())
        backend_class = registry.make("backend", backend.value)
        preflight = getattr(backend_class, "preflight", None)
        if preflight is not None:
            preflight()  # a missing extra is reported before the run, not after planning
        setup = sc.setup()
        status.n = len(setup.configurations) - 1
        spec = registry.make("strategy", strategy.value)
        plan = plan_text = None
        if plan_file is not None:
            if not spec.plans:
                planners = [n for n in registry.names("strategy")
                            if registry.make("strategy", n).plans]  # fmt: skip
                raise fail(f"--plan: only the {' or '.join(planners)} strategy executes a plan, "
                           f"not {strategy}")  # fmt: skip
            plan, plan_text = load_plan(plan_file)
            check_plan(plan, setup, plan_file)
        resolved_estimator = (
            None if not spec.localizes
            else (estimator.value if estimator is not None else setup.controller.localizer.method)
        )  # fmt: skip
        resolved_seed = setup.seed if seed is None else seed
        if out is None:
            out = default_out(setup.name, strategy.value, resolved_estimator, backend.value,
                              resolved_seed, list(overrides or ()), replan=replan,
                              plan_text=plan_text)  # fmt: skip
        check_output_dir(out)
        refuse_overwrite(out, force)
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
                plan=plan,
                progress=status,
            )
        except RunAborted as exc:
            if not isinstance(exc.partial, RunResult):
                raise
            stopped, result = exc, exc.partial
        status.update("writing result.json and the pictures")
        written = write_outputs(result, out, animate=animate, status=status)
    if as_json:
        typer.echo(json.dumps(run_summary(result, written), indent=1))
    elif not quiet:
        console = Console()
        console.print(result_table(result))
        console.print(
            f"p_m (eq. 19) = {result.p_m:.4f}; sensors used: {result.sensors_used}; "
            f"events: {len(result.events)}; {result.timings['total']:.2f} s"
        )
        if result.events:
            console.print(events_table(result))
        if result.unresolved:
            names = result.roster.name
            who = sorted({names(m) for e in result.unresolved for m in e.members})
            kinds = ", ".join(sorted({e.kind for e in result.unresolved}))
            console.print(
                f"[bold red]integrity: {len(result.unresolved)} unresolved event(s)[/] "
                f"({kinds}; {' '.join(who)}): the controller does not know where these "
                "members are."
            )
        for path in written:
            console.print(f"wrote {path}")
    if stopped is not None:
        raise stopped
    if result.unresolved:
        raise typer.Exit(EXIT_INTEGRITY)
