"""plot_plan draws every tether with its sensor ids (matplotlib Agg, no pyplot)."""

from __future__ import annotations

import numpy as np

from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.planning.types import PlannerParams
from tetherswarm.plotting.plan import plot_plan


def test_plot_shows_each_tether_and_its_sensors(two_landmark_world, straight_path) -> None:
    plan = plan_tethers(two_landmark_world, straight_path(8, 250.0), PlannerParams(n_sensors=6))
    ax = plot_plan(plan)
    labels = [t.get_text() for t in ax.texts]
    expected = [f"S{s + 1}" for h in plan.tethers for s in h.sensors]
    assert sorted(x for x in labels if x.startswith("S")) == sorted(expected)
    assert {"L0", "L1", "L2"} <= set(labels)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len([x for x in legend if " → " in x]) == len(plan.tethers)
    one = plot_plan(plan, tethers=[2])
    assert sorted(t.get_text() for t in one.texts if t.get_text().startswith("S")) == sorted(
        f"S{s + 1}" for s in plan.tethers[2].sensors
    )
    assert len(ax.patches) == 1 + len(plan.world.obstacles)  # bounds + obstacles
    assert np.isfinite(ax.get_xlim()).all()
