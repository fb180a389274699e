"""Picture of a tether plan, like the paper's Fig. 10.

Obstacles, landmarks, home base, the tethers with their sensor ids, and the swarm at every
configuration.
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as PolygonPatch

from tetherswarm.models.swarm import SwarmConfiguration
from tetherswarm.planning.tether_formation import TetherCandidate
from tetherswarm.planning.types import Plan
from tetherswarm.world import World


def configuration_colours(n: int) -> list[Any]:
    """Return ``n`` distinct colours, one per configuration.

    tab20 without its blues and oranges (the swarm's and the landmarks' colours), strong hues
    before their tints; for more
    than 16 configurations, evenly spaced hues of turbo.

    >>> len(set(map(tuple, configuration_colours(30))))
    30
    """
    from matplotlib import colormaps

    order = [*range(4, 20, 2), *range(5, 20, 2)]  # the 8 strong hues first, then their tints
    tab20 = [colormaps["tab20"](k) for k in order]
    if n <= len(tab20):
        return tab20[:n]
    return [colormaps["turbo"](x) for x in np.linspace(0.05, 0.95, n)]


def plot_plan(plan: Plan, ax: Axes | None = None, *, tethers: Sequence[int] | None = None) -> Axes:
    """Draw a plan.

    Parameters
    ----------
    plan : Plan
    ax : matplotlib Axes, optional
        Where to draw; default: a new figure (no pyplot, no display needed).
    tethers : sequence of int, optional
        Indices into ``plan.tethers`` to draw (default: all), e.g. one per panel as in Fig. 10.

    Returns
    -------
    Axes
    """
    if ax is None:
        fig = Figure(figsize=(10, 6))
        ax = fig.subplots()
    world = plan.world
    xmin, ymin, xmax, ymax = world.bounds
    _draw_world(ax, world, plan.configurations)
    chosen = range(len(plan.tethers)) if tethers is None else tethers
    colour = configuration_colours(max(1, len(plan.configurations) - 1))
    for t in chosen:
        h = plan.tethers[t]
        color = colour[max(0, h.configuration - 1)]  # C_0 has no tether
        style = "--" if h.kind == "intermediate" else "-"
        if len(h.path):
            ax.plot(
                h.path[:, 0],
                h.path[:, 1],
                style,
                color=color,
                linewidth=1.0,
                label=f"C{h.configuration} {h.kind} → {h.connectivity_point}",
            )
        ax.plot(h.p_GN[:, 0], h.p_GN[:, 1], "o", color=color, markersize=5)
        for p, s in zip(h.p_GN, h.sensors, strict=False):
            ax.annotate(
                f"S{s + 1}",
                tuple(p),
                textcoords="offset points",
                xytext=(3, -10),
                fontsize=7,
                color=color,
            )
    ax.set_aspect("equal")
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    if len(chosen) <= 16:
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return ax


def save_plan_figure(
    plan: Plan, path: str | os.PathLike[str], scenario: str | None = None
) -> Path:
    """Draw :func:`plot_plan` into a PNG (parents created); return the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(12, 6))
    ax = fig.subplots()
    plot_plan(plan, ax)
    prefix = f"{scenario}: " if scenario else ""
    ax.set_title(f"{prefix}tether plan, {len(plan.tethers)} tethers (dashed: intermediate), "
                 f"{plan.params.n_sensors} sensors")  # fmt: skip
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    return out

def _draw_world(ax: Axes, world: World, configurations: Sequence[SwarmConfiguration]) -> None:
    """Bounds, obstacles, home base, landmarks and the desired configurations."""
    xmin, ymin, xmax, ymax = world.bounds
    ax.add_patch(
        PolygonPatch(
            [(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)],
            closed=True,
            fill=False,
            edgecolor="0.6",
            linewidth=0.8,
        )
    )
    labelled: set[bool] = set()
    for obs in world.obstacles:
        label = None
        if obs.known not in labelled:
            labelled.add(obs.known)
            label = "obstacle (known)" if obs.known else "obstacle (unknown to the planner)"
        ax.add_patch(
            PolygonPatch(
                np.asarray(obs.vertices),
                closed=True,
                facecolor="0.55" if obs.known else "none",
                edgecolor="0.3",
                hatch=None if obs.known else "//",
                linewidth=0.8,
                label=label,
            )
        )
    ax.plot(0.0, 0.0, marker="s", color="black", markersize=9, linestyle="none",
            label="L0 (home base)")  # fmt: skip
    ax.annotate("L0", (0.0, 0.0), textcoords="offset points", xytext=(6, -12))
    for k, lm in enumerate(world.landmarks):
        ax.plot(*lm.p_GL, marker="^", color="tab:orange", markersize=10, linestyle="none",
                label="landmarks" if k == 0 else None)  # fmt: skip
        ax.annotate(lm.id, tuple(lm.p_GL), textcoords="offset points", xytext=(6, 6))
    for i, c in enumerate(configurations):
        p = c.p_GR
        ax.plot(p[:, 0], p[:, 1], ".", color="tab:blue", markersize=4,
                label="robots (desired)" if i == 0 else None)  # fmt: skip
        ax.annotate(
            f"C{i}",
            tuple(c.centroid),
            textcoords="offset points",
            xytext=(0, 10),
            ha="center",
            fontsize=8,
            color="tab:blue",
        )


def save_refusal_figure(
    world: World,
    configurations: Sequence[SwarmConfiguration],
    table: Sequence[Sequence[TetherCandidate]],
    refused: int | None,
    reason: str,
    path: str | os.PathLike[str],
    scenario: str | None = None,
) -> Path:
    """Draw what the planner could plan when it refused a scenario (``plan --plot``).

    ``table[r]`` holds the candidate tethers to the centroid of ``C_{r+1}`` (one per
    connectivity point, :func:`~tetherswarm.planning.tether_plan.candidate_table`); each
    configuration gets its candidate with the fewest nodes among those whose chain holds,
    labelled with its node count; a configuration with none is crossed out, and the
    configuration ``refused`` (the one the refusal names) is circled in red.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(12, 6))
    ax = fig.subplots()
    _draw_world(ax, world, configurations)
    colour = configuration_colours(max(1, len(table)))
    for r, row in enumerate(table):
        i = r + 1
        ok = [c for c in row if c.geometric_ok]
        centroid = configurations[i].centroid
        if not ok:
            ax.plot(*centroid, marker="x", color="tab:red", markersize=12, linestyle="none")
            continue
        best = min(ok, key=lambda c: (c.n_nodes, c.cost))
        ax.plot(best.path[:, 0], best.path[:, 1], "-", color=colour[r], linewidth=1.0,
                label=f"C{i} → {best.connectivity_point}: {best.n_nodes} nodes")  # fmt: skip
        ax.plot(best.p_GN[:, 0], best.p_GN[:, 1], "o", color=colour[r], markersize=5)
    if refused is not None and 0 <= refused < len(configurations):
        c = configurations[refused].centroid
        ax.plot(*c, marker="o", markersize=28, markerfacecolor="none", markeredgecolor="tab:red",
                markeredgewidth=2.0, linestyle="none", label=f"C{refused}: refused")  # fmt: skip
    xmin, ymin, xmax, ymax = world.bounds
    ax.set_aspect("equal")
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    prefix = f"{scenario}: " if scenario else ""
    title = f"{prefix}no plan: {reason}"
    ax.set_title("\n".join(textwrap.wrap(title, 110)), fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    return out
