"""``tetherswarm demo [--out DIR] [--seed N]``: the main job on the built-in default scenario.

Plans the tethers of the default scenario (the paper's Fig. 11 set-up), runs the tether
strategy and every other registered strategy (the baselines) on the same seed, prints the
comparison and writes, under
``DIR`` (default ``./tetherswarm-demo/``, never replaced without ``--force``): ``plan.png``,
``errors.png`` (motion error per configuration, all strategies), ``final-<strategy>.png``,
``result-<strategy>.json`` (with its ``.npz`` and ``.plan.json`` sidecars) and ``run.gif``
(the tether strategy's execution).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from tetherswarm import registry
from tetherswarm.cli import app, fail
from tetherswarm.cli.checks import MAX_SEED, check_output_dir
from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.experiments.single_run import STRATEGIES, RunResult, run_scenario
from tetherswarm.planning.tether_plan import plan_tethers


def comparison_table(results: dict[str, RunResult]) -> Table:
    """One row per strategy: p_m, mean and last corrected error, sensors, connectivity."""
    t = Table(title="strategies on the same noise seed")
    # "\\[" : a bare "[mm]" is rich markup and would vanish from the header.
    for name in ("strategy", "p_m (eq. 19)", "mean e_m \\[mm]", "last e_m \\[mm]", "sensors",
                 "tethers held"):  # fmt: skip
        t.add_column(name, justify="left" if name == "strategy" else "right")
    for name, r in results.items():
        e = [c.e_m_final for c in r.configurations]
        held = [c.tether_connected for c in r.configurations if c.tether_connected is not None]
        t.add_row(name, f"{r.p_m:.4f}", f"{sum(e) / len(e):.2f}", f"{e[-1]:.2f}",
                  str(r.sensors_used), f"{sum(held)}/{len(held)}" if held else "-")  # fmt: skip
    return t


@app.command()
def demo(
    out: Annotated[
        Path, typer.Option("--out", help="Output directory (created if missing).")
    ] = Path("tetherswarm-demo"),
    seed: Annotated[
        int | None,
        typer.Option("--seed", min=0, max=MAX_SEED, help="Noise seed (default: the scenario's)."),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Replace a demo already in the output directory.")
    ] = False,
) -> None:
    """Plan and run the default scenario with every strategy; write pictures."""
    check_output_dir(out)
    from tetherswarm.experiments.result_files import write_result
    from tetherswarm.plotting.plan import save_plan_figure
    from tetherswarm.plotting.run import animate_run, plot_errors, plot_final, save_figure

    if not force and (out / "result-tether.json").exists():
        raise fail(f"--out {out}: already holds a demo; pass --force to replace it or choose "
                   "another --out")  # fmt: skip
    console = Console()
    setup = load_scenario(builtin_scenario_path("default")).setup()
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, RunResult] = {}
    written: list[Path] = []
    names = sorted(registry.names("strategy"), key=lambda name: name != "tether")  # tether first
    with Progress(console=console, transient=True) as progress:
        task = progress.add_task("planning", total=2 + 2 * len(names))
        plan = plan_tethers(setup.world.known(), setup.configurations, setup.planner)
        written.append(save_plan_figure(plan, out / "plan.png", scenario=setup.name))
        progress.advance(task)
        for name in names:
            progress.update(task, description=f"running {name}")
            results[name] = run_scenario(setup, strategy=name, seed=seed,
                                         plan=plan if STRATEGIES[name].plans else None,
                                         record_frames=name == "tether")  # fmt: skip
            progress.advance(task)
            progress.update(task, description=f"drawing {name}")
            written += write_result(results[name], out / f"result-{name}.json")
            written.append(save_figure(plot_final(results[name]), out / f"final-{name}.png"))
            progress.advance(task)
        progress.update(task, description="animating")
        written.append(save_figure(plot_errors(results), out / "errors.png"))
        written.append(animate_run(results["tether"], out / "run.gif", max_frames=100))
        progress.advance(task)
    tether = results["tether"]
    console.print(f"scenario {setup.name}: {len(setup.configurations) - 1} configurations, "
                  f"{setup.roster.n_robots} robots, {setup.roster.n_sensors} sensors, "
                  f"seed {tether.seed}")  # fmt: skip
    console.print(comparison_table(results))
    for path in written:
        console.print(f"wrote {path}")
