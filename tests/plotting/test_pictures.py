"""Pictures a reader understands alone: what each figure promises is in it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.colors import to_rgba

from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.plotting.plan import plot_plan
from tetherswarm.plotting.studies import plot_faults

REPRODUCTION = Path(__file__).resolve().parents[2] / "docs" / "reproduction"


def test_plan_tethers_share_a_colour_exactly_when_they_serve_one_configuration() -> None:
    setup = load_scenario(builtin_scenario_path("fig11")).setup()
    plan = plan_tethers(setup.world.known(), setup.configurations, setup.planner)
    ax = plot_plan(plan)
    tethers = [line for line in ax.lines if " → " in str(line.get_label())]
    assert len(tethers) == len(plan.tethers) == 10
    config = [int(str(line.get_label()).split()[0][1:]) for line in tethers]
    colour = [to_rgba(line.get_color()) for line in tethers]
    for a in range(len(tethers)):
        for b in range(len(tethers)):
            assert (colour[a] == colour[b]) == (config[a] == config[b])
    labels = {str(h.get_label()) for h in ax.get_legend().legend_handles}
    assert {"L0 (home base)", "landmarks", "robots (desired)"} <= labels


def test_plan_legend_names_the_obstacles() -> None:
    setup = load_scenario(builtin_scenario_path("corridor_wall")).setup()
    plan = plan_tethers(setup.world.known(), setup.configurations, setup.planner)
    labels = [t.get_text() for t in plot_plan(plan).get_legend().get_texts()]
    assert "obstacle (known)" in labels


def test_faults_figure_plots_the_success_rate_it_promises_with_its_axes_named() -> None:
    summary = json.loads((REPRODUCTION / "faults.summary.json").read_text())
    fig = plot_faults(summary)
    left, right = fig.axes[:2]
    assert left.get_ylabel() == "success rate (fraction of runs)"
    assert right.get_ylabel().startswith("corrected motion error")
    success = {r["strategy"]: r["mean"] for r in summary["rows"]
               if r["metric"] == "success" and r["configuration"] is None}  # fmt: skip
    heights = sorted(round(p.get_height(), 12) for p in left.patches)
    assert heights == sorted(round(v, 12) for v in success.values())
    assert len(heights) == 8


def test_final_picture_links_each_robots_desired_and_true_position() -> None:
    from tetherswarm.experiments.single_run import run_scenario
    from tetherswarm.plotting.run import plot_final

    result = run_scenario(load_scenario(builtin_scenario_path("fig8")).setup(), seed=1)
    ax = plot_final(result)
    (links,) = [line for line in ax.lines if line.get_label() == "desired → true"]
    xy = np.asarray(links.get_xydata())
    c = result.configurations[0]
    assert np.array_equal(xy[0::3], c.p_GR_des) and np.array_equal(xy[1::3], c.p_GR_true)
    assert result.scenario in ax.get_title()
