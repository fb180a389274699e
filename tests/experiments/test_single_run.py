"""run_scenario: scoring against the truth, result.json, connectivity, determinism."""

from __future__ import annotations

import json
from functools import cache

import numpy as np
import pytest

from tetherswarm.control.baselines import static_drop_points
from tetherswarm.estimation.metrics import motion_performance
from tetherswarm.experiments.scenario import Setup, builtin_scenario_path, load_scenario
from tetherswarm.experiments.single_run import RunResult, run_scenario
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.planning.types import Plan

REQUIRED = {"strategy", "seed", "p_m", "configurations", "events"}
PER_CONFIGURATION = {"index", "connectivity_point", "e_m_initial", "e_m_final", "e_m_hat_final",
                     "e_l", "corrections", "connectivity_fraction"}  # fmt: skip


@cache
def packaged(name: str, overrides: tuple[str, ...] = ()) -> tuple[Setup, Plan]:
    setup = load_scenario(builtin_scenario_path(name), overrides).setup()
    return setup, plan_tethers(setup.world.known(), setup.configurations, setup.planner)


@cache
def fig8_result(strategy: str, seed: int) -> RunResult:
    setup, plan = packaged("fig8")
    return run_scenario(setup, strategy=strategy, seed=seed, plan=plan if strategy == "tether"
                        else None)  # fmt: skip


@pytest.mark.parametrize("strategy", ["tether", "open-loop", "static"])
def test_result_json_has_the_required_keys_and_is_json(strategy: str) -> None:
    d = fig8_result(strategy, 0).to_dict()
    assert REQUIRED <= set(d)
    assert d["strategy"] == strategy and d["seed"] == 0
    assert len(d["configurations"]) == 1
    assert PER_CONFIGURATION <= set(d["configurations"][0])
    assert json.loads(json.dumps(d)) == d
    assert (d["plan"] is not None) == (strategy == "tether")


def test_scores_are_consistent_with_their_definitions() -> None:
    r = fig8_result("tether", 1)
    c = r.configurations[0]
    # eq. (17) from the stored positions; the steps start at the initial error.
    e = np.mean(np.hypot(*(c.p_GR_true - c.p_GR_des).T))
    assert c.e_m_final == pytest.approx(e)
    assert c.e_m_steps[0] == c.e_m_initial and c.e_m_steps[-1] == c.e_m_final
    assert len(c.e_m_steps) == c.corrections + 1
    # eq. (6) and (18) from the estimate.
    assert c.e_l == pytest.approx(np.mean(np.hypot(*(c.p_GR_true - c.p_GR_est).T)))
    assert c.e_m_hat_final == pytest.approx(np.mean(np.hypot(*(c.p_GR_est - c.p_GR_des).T)))
    # eqs. (19)-(20).
    assert r.p_m == pytest.approx(motion_performance([c.e_m_final], [c.mean_travel]))
    # Closed loop corrects: the final error is below the initial one.
    assert c.e_m_final < c.e_m_initial


def test_open_loop_is_dead_reckoning_and_static_uses_its_drop_points() -> None:
    o = fig8_result("open-loop", 2).configurations[0]
    assert o.corrections == 0 and o.e_m_initial == o.e_m_final and o.e_m_hat_final is None
    assert o.connectivity_fraction is None and o.tether_connected is None
    setup, _ = packaged("fig8")
    s = fig8_result("static", 2)
    assert s.sensors_used == len(static_drop_points(setup.configurations,
                                                    setup.planner.spacing)[0])  # fmt: skip


def test_same_seed_same_result_different_seed_different() -> None:
    setup, plan = packaged("fig11")

    def result(seed: int) -> dict:
        d = run_scenario(setup, seed=seed, plan=plan).to_dict()
        d.pop("timings")  # wall-clock, the only part that is not reproducible
        return d

    a, b = result(21), result(21)
    assert a == b
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    c = result(22)
    assert c["configurations"] != a["configurations"]
    assert c["plan"] == a["plan"]  # the plan does not depend on the noise


def test_the_trial_stream_is_the_callers() -> None:
    setup, plan = packaged("fig8")
    a = run_scenario(setup, rng=np.random.default_rng(5), plan=plan).to_dict()
    b = run_scenario(setup, rng=np.random.default_rng(5), plan=plan).to_dict()
    c = run_scenario(setup, rng=np.random.default_rng(6), plan=plan).to_dict()
    for d in (a, b, c):
        d.pop("timings")
    assert a == b and a["seed"] is None
    assert c != a


@pytest.mark.parametrize(("name", "seeds"), [("fig8", (0, 1, 2)), ("fig11", (0, 1, 2)),
                                             ("default", (3, 4))])  # fmt: skip
def test_connectivity_fraction_is_one_on_the_shipped_scenarios(name: str, seeds) -> None:
    setup, plan = packaged(name)
    for seed in seeds:
        r = run_scenario(setup, seed=seed, plan=plan)
        assert [c.connectivity_fraction for c in r.configurations] == [1.0] * len(
            r.configurations
        ), (name, seed)
        assert all(c.tether_connected for c in r.configurations)


def test_too_coarse_spacing_breaks_the_chain() -> None:
    # Nodes a full sensing range apart (sf = 1): the chain is at the range limit.
    setup, plan = packaged("fig11", ("planner.safety_factor=1.0",))
    fractions = [
        c.connectivity_fraction
        for seed in range(3)
        for c in run_scenario(setup, seed=seed, plan=plan).configurations
    ]
    assert min(fractions) < 1.0


def test_bad_arguments_are_rejected() -> None:
    setup, _ = packaged("fig8")
    with pytest.raises(ValueError, match="strategy"):
        run_scenario(setup, strategy="teleport")
    with pytest.raises(ValueError, match="backend"):
        run_scenario(setup, backend="gazebo")
    with pytest.raises(ValueError, match="estimator"):
        run_scenario(setup, estimator="magic")


def test_estimator_override_is_used() -> None:
    setup, plan = packaged("fig8")
    r = run_scenario(setup, seed=0, plan=plan, estimator="joint")
    assert r.estimator == "joint"
    assert r.to_dict()["estimator"] == "joint"
