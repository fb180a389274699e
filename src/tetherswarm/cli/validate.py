"""``tetherswarm validate FILE...``: check scenario files and summarise the valid ones."""

from __future__ import annotations

import numpy as np
import typer

from tetherswarm.cli import app
from tetherswarm.errors import ScenarioError
from tetherswarm.experiments.scenario import (
    Scenario,
    load_scenario,
    resolve_scenario_path,
)


def _g(x: float) -> str:
    return f"{x:g}"


def _summary_rows(s: Scenario) -> list[tuple[str, str]]:
    """Summarise a valid scenario on one screen, as (label, text) rows."""
    w = s.world
    xmin, ymin, xmax, ymax = w.bounds
    landmarks = (
        ", ".join(
            f"{lm.id} ({_g(lm.position[0])}, {_g(lm.position[1])}) ×{_g(lm.variance_scale)}"
            for lm in w.landmarks
        )
        or "none"
    )
    known = sum(o.known for o in w.obstacles)
    sw = s.swarm
    path = s.path
    if path.generator is not None:
        g = path.generator
        path_text = (
            f"random generator: {g.n_configurations} configurations after C_0 at "
            f"({_g(g.start[0])}, {_g(g.start[1])}), steps {_g(g.step_min)}–{_g(g.step_max)} mm "
            f"within {_g(g.bound_radius)} mm of the origin"
        )
    else:
        assert path.configurations is not None
        cs = path.configurations
        explicit = sum(c.robots is not None for c in cs)
        far = max(np.hypot(*c.centroid) for c in cs)
        path_text = (
            f"{len(cs)} configurations C_0..C_{len(cs) - 1}; {explicit} with explicit "
            f"topologies, {len(cs) - explicit} random; farthest centroid {far:.0f} mm from L0"
        )
    m = s.noise.motion
    z = s.noise.sensing
    c = s.controller
    p = s.planner
    spacing = z.sensing_range / p.safety_factor
    events = "; ".join(
        f"{e.member} {'fails' if e.kind == 'sensor_failure' else 'slips off its node'} at "
        f"C_{e.configuration}"
        for e in s.events
    ) or "none"
    rows = [
        ("description", s.description or "-"),
        ("seed / runs", f"{s.seed} / {s.runs}"),
        ("world bounds", f"[{_g(xmin)}, {_g(ymin)}, {_g(xmax)}, {_g(ymax)}] mm"),
        ("landmarks", f"{len(w.landmarks)}: {landmarks}" if w.landmarks else "none"),
        (
            "obstacles",
            f"{len(w.obstacles)} ({known} known, {len(w.obstacles) - known} unknown)",
        ),
        (
            "robots",
            f"{sw.n_robots} (random topologies: radius {_g(sw.topology_radius)} mm, "
            f"spacing ≥ {_g(sw.min_spacing)} mm)",
        ),
        ("sensors", f"{s.sensors.n_sensors} mobile + the home-base static sensor"),
        ("path", path_text),
        (
            "motion noise",
            f"k_turn {_g(m.k_turn)}, σ_turn0 {_g(m.sigma_turn0_deg)}°, k_dist {_g(m.k_dist)}, "
            f"k_drift {_g(m.k_drift_deg_per_m)}°/m",
        ),
        (
            "sensing",
            f"z_max {_g(z.sensing_range)} mm, σ²_d {_g(z.var_distance)} mm², σ²_b "
            f"{_g(z.var_bearing_deg2)} deg², dropout {_g(z.dropout)}, outliers "
            f"{_g(z.outlier_fraction)}",
        ),
        (
            "controller",
            f"e_mmax {_g(c.max_error)} mm, n_cormax {c.max_corrections}, estimator "
            f"{c.estimator}{' (robust)' if c.robust else ''}, sensor feedback "
            f"{'on' if c.sensor_feedback else 'off'}",
        ),
        (
            "planner",
            f"sf {_g(p.safety_factor)} (nodes {_g(spacing)} mm apart), clearance "
            f"{_g(p.clearance)} mm, paths {p.path_method}, search {p.connectivity_search}, "
            f"allocation {p.allocation}",
        ),
        (
            "faults",
            f"events: {events}; sensor failure rate {_g(s.faults.sensor_failure_rate)}",
        ),
    ]
    transfers = _transfers(s)
    if transfers is not None:
        rows.insert(rows.index(("path", path_text)) + 1, ("transfers", transfers))
    return rows


def _transfers(s: Scenario) -> str | None:
    """Per transfer C_{i-1} -> C_i, the centroid's routed length against the straight one.

    Routed: the shortest path around the known obstacles with the planner's clearance (what
    routed motion drives where the straight leg is blocked). None without known obstacles or
    with a random path.
    """
    if s.path.configurations is None or not any(o.known for o in s.world.obstacles):
        return None
    from tetherswarm.geometry.shortest_path import VisibilityGraph

    world = s.world.build()
    graph = VisibilityGraph(
        world.region(known_only=True), clearance=s.planner.clearance, bounds=world.bounds
    )
    c = np.array([cs.centroid for cs in s.path.configurations], dtype=float)
    parts = []
    for i in range(1, len(c)):
        straight = float(np.hypot(*(c[i] - c[i - 1])))
        _, routed = graph.path(c[i - 1], c[i])
        if not np.isfinite(routed):
            parts.append(f"C{i - 1}→C{i}: {straight:.0f} mm straight, no route")
        elif routed > straight + 0.5:
            parts.append(f"C{i - 1}→C{i}: {straight:.0f} mm straight, {routed:.0f} mm routed")
    if not parts:
        return f"all {len(c) - 1} straight (centroid legs clear of the known obstacles)"
    return "; ".join(parts) + "; the others straight"


def _print_summary(s: Scenario) -> None:
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    table = Table(
        title=Text(f"{s.name}  ({s.source}): valid", style="bold green"),
        title_justify="left",
        show_header=False,
        box=None,
        padding=(0, 1),
    )
    table.add_column(style="bold", no_wrap=True)
    table.add_column(overflow="fold")
    for label, text in _summary_rows(s):
        table.add_row(Text(label), Text(text))
    Console(highlight=False).print(table)


@app.command()
def validate(
    files: list[str] = typer.Argument(  # noqa: B008 - typer's declaration style
        ...,
        metavar="FILE",
        help="Scenario files, or names of packaged scenarios (default, fig8, fig11, ...).",
    ),
    overrides: list[str] = typer.Option(  # noqa: B008
        [],
        "--set",
        metavar="KEY=VALUE",
        help="Overlay applied before validation, e.g. --set runs=10 --set sensors.n_sensors=6.",
    ),
) -> None:
    """Check scenario files: a summary of each valid one, every error of an invalid one."""
    invalid = 0
    for file in files:
        try:
            scenario = load_scenario(resolve_scenario_path(file), overrides)
        except ScenarioError as exc:
            invalid += 1
            typer.echo(f"error: {exc}", err=True)
            continue
        _print_summary(scenario)
    if invalid:
        typer.echo(f"{invalid} of {len(files)} scenario files invalid", err=True)
        raise typer.Exit(code=2)
