"""``tetherswarm plan SCENARIO [--out plan.json] [--plot plan.png] [--set K=V ...]``."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from tetherswarm.cli import app
from tetherswarm.cli.checks import FIGURE_FORMATS, check_output_file
from tetherswarm.experiments.scenario import (
    Setup,
    load_scenario,
    resolve_scenario_path,
)
from tetherswarm.errors import InfeasibleError
from tetherswarm.planning.serialize import plan_to_dict, sensor_id
from tetherswarm.planning.tether_plan import candidate_table, plan_tethers
from tetherswarm.planning.types import Plan


def plan_table(plan: Plan) -> Table:
    """One row per tether of ``H*`` in execution order."""
    table = Table(title=f"tether plan: {len(plan.tethers)} tethers")
    for name, justify in (
        ("#", "right"),
        ("config", "left"),
        ("kind", "left"),
        ("point", "left"),
        ("nodes", "right"),
        ("length mm", "right"),
        ("sensors", "left"),
    ):
        table.add_column(name, justify=justify, no_wrap=True)  # type: ignore[arg-type]
    for t, h in enumerate(plan.tethers, start=1):
        table.add_row(
            str(t),
            f"C{h.configuration}",
            h.kind,
            h.connectivity_point,
            str(h.n_nodes),
            f"{h.length:.1f}",
            " ".join(sensor_id(s) for s in h.sensors),
        )
    return table


def allocation_summary(plan: Plan) -> str:
    """Describe the allocation's method, lower bound and optimality gap in words."""
    gap = plan.allocation_gap
    if gap != gap:  # nan: no bound
        return f"method {plan.allocation_method}, gap unknown"
    return (
        f"method {plan.allocation_method}, lower bound {plan.allocation_lower_bound:.1f} mm, "
        f"optimality gap {100 * gap:.1f} %"
    )


@app.command()
def plan(
    scenario: Annotated[str, typer.Argument(help="Scenario YAML file or built-in name.")],
    out: Annotated[
        Path | None, typer.Option("--out", help="Write the plan as JSON (docs/PLAN_FORMAT.md).")
    ] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Draw the plan into a PNG.")] = None,
    overrides: Annotated[
        list[str] | None,
        typer.Option("--set", help="Override a scenario field, e.g. sensors.n_sensors=6."),
    ] = None,
    dry_run: Annotated[
        bool,
        typer.Option("--dry-run", help="Check the scenario and every option, then stop."),
    ] = False,
) -> None:
    """Plan the tethers, sensor allocation and sensor paths of a scenario (offline stage)."""
    if out is not None:
        check_output_file(out, "--out")
    if plot is not None:
        check_output_file(plot, "--plot", formats=FIGURE_FORMATS)
    sc = load_scenario(resolve_scenario_path(scenario), overrides or ())
    setup = sc.setup()
    if dry_run:
        typer.echo(f"dry run: {sc.source} is valid and every option checked; nothing planned")
        return
    try:
        result = plan_tethers(setup.world.known(), setup.configurations, setup.planner)
    except InfeasibleError as exc:
        if plot is not None:
            _plot_refusal(setup, plot, str(exc))
        raise
    console = Console()
    console.print(plan_table(result))
    console.print(
        f"max sensor travel (eq. 4): {result.allocation_objective:.1f} mm "
        f"({allocation_summary(result)}); "
        f"sum of e_l ~ delta(L) l (eq. 10): {result.formation_cost:.1f}"
    )
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(plan_to_dict(result), indent=1, allow_nan=False) + "\n")
        console.print(f"wrote {out}")
    if plot is not None:
        from tetherswarm.plotting.plan import save_plan_figure  # the CLI is a leaf

        save_plan_figure(result, plot, scenario=setup.name)
        console.print(f"wrote {plot}")


def _plot_refusal(setup: Setup, plot: Path, reason: str) -> None:
    """Draw what could be planned (the best tether per configuration), the refused one marked."""
    from tetherswarm.geometry.shortest_path import VisibilityGraph
    from tetherswarm.plotting.plan import save_refusal_figure  # the CLI is a leaf

    world = setup.world.known()
    params = setup.planner
    graph = VisibilityGraph(world.region(known_only=True), clearance=params.clearance,
                            bounds=world.bounds)  # fmt: skip
    centroids = np.array([c.centroid for c in setup.configurations[1:]])
    table = candidate_table(world, centroids, params, path_function=graph.path)
    named = re.search(r"configuration C(\d+)", reason)
    refused = int(named.group(1)) if named else None
    save_refusal_figure(world, setup.configurations, table, refused, reason, plot,
                        scenario=setup.name)  # fmt: skip
    Console(stderr=True).print(f"wrote {plot} (what could be planned; C{refused} refused)"
                               if refused is not None else f"wrote {plot}")  # fmt: skip
