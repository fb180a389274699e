"""Acceptance: the paper's Fig. 11 scenario gives the paper's connectivity choice (V.B.1)."""

from __future__ import annotations

from pathlib import Path

from tetherswarm.experiments.scenario import load_scenario
from tetherswarm.planning.tether_plan import plan_tethers

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "fig11.yaml"


def test_fig11_connects_l0_then_l1_then_l2_with_two_intermediate_tethers() -> None:
    setup = load_scenario(SCENARIO).setup()
    assert setup.planner.n_sensors == 5
    plan = plan_tethers(setup.world.known(), setup.configurations, setup.planner)
    finals = [plan.final_tether(i).connectivity_point for i in range(1, 9)]
    assert finals == ["L0", "L0", "L1", "L1", "L1", "L2", "L2", "L2"]
    inter = [
        (h.configuration, h.connectivity_point) for h in plan.tethers if h.kind == "intermediate"
    ]
    assert inter == [(3, "L1"), (6, "L2")]
    assert max(h.n_nodes for h in plan.tethers) <= 5


def test_fig11_tabu_and_ga_agree_with_the_exact_methods() -> None:
    import dataclasses

    setup = load_scenario(SCENARIO).setup()
    world = setup.world.known()
    exact = plan_tethers(world, setup.configurations, setup.planner)
    other = plan_tethers(
        world,
        setup.configurations,
        dataclasses.replace(setup.planner, connectivity_search="tabu", allocation="ga"),
    )
    assert [h.connectivity_point for h in other.tethers] == [
        h.connectivity_point for h in exact.tethers
    ]
    assert other.formation_cost == exact.formation_cost
    # The default allocation is optimal over the GA's space: the GA cannot beat it.
    assert exact.allocation_method == "optimal"
    assert exact.allocation_objective <= other.allocation_objective + 1e-9
