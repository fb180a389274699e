"""The random-world generator and the ``generalization`` study built on it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from tetherswarm import registry
from tetherswarm.cli import main
from tetherswarm.errors import InfeasibleError
from tetherswarm.experiments.generalization import (
    PAIRS,
    STRATEGIES,
    export_world,
    label,
    trial_generalization,
)
from tetherswarm.experiments.monte_carlo import StudyOptions, get_study
from tetherswarm.experiments.scenario import load_scenario, scenario_from_data
from tetherswarm.experiments.store import Store
from tetherswarm.experiments.worlds import (
    OBSTACLE_KINDS,
    WorldRanges,
    draw_geometry,
    generate_world,
    world_seed_sequence,
)
from tetherswarm.planning.tether_plan import plan_tethers

#: Small worlds for the study's mechanics (a run of a full-size world takes minutes).
TINY = WorldRanges(
    n_obstacles=(5, 5),
    n_landmarks=(1, 1),
    n_robots=(4, 4),
    n_configurations=(2, 2),
    reach=(450.0, 450.0),
)


def _polygons(data: dict) -> list[Polygon]:
    return [Polygon(o["vertices"]) for o in data["world"]["obstacles"]]


@pytest.mark.parametrize("index", [0, 1, 2, 3, 4, 5])
def test_a_world_lies_within_the_documented_ranges(index: int) -> None:
    data, u, kinds = draw_geometry(index, seed=3)
    r = WorldRanges()
    obstacles = _polygons(data)
    centroids = np.array([c["centroid"] for c in data["path"]["configurations"]])
    assert r.n_obstacles[0] <= len(obstacles) <= r.n_obstacles[1]
    assert r.n_landmarks[0] <= len(data["world"]["landmarks"]) <= r.n_landmarks[1]
    assert r.n_robots[0] <= data["swarm"]["n_robots"] <= r.n_robots[1]
    assert r.n_configurations[0] <= len(centroids) - 1 <= r.n_configurations[1]
    reach = np.hypot(*centroids.T).max()
    assert r.reach[0] - 1.0 <= reach <= r.reach[1] + 1.0
    assert centroids[0].tolist() == [0.0, 0.0] and 0.0 <= u <= 1.0
    assert set(kinds) <= set(OBSTACLE_KINDS) and len(kinds) == len(obstacles)
    # Independent geometry: every configuration's disc is free, obstacles keep their gap.
    keep = data["swarm"]["topology_radius"] + r.clear_margin
    for c in centroids:
        assert min(p.distance(Point(c)) for p in obstacles) >= keep - 0.5
    for i, a in enumerate(obstacles):
        assert a.is_valid
        for b in obstacles[i + 1 :]:
            assert a.distance(b) >= r.gap - 0.5
    # The scenario validates.
    assert scenario_from_data(data).n_configurations == len(centroids) - 1


def test_the_same_index_and_seed_give_the_same_world_and_others_differ() -> None:
    a, _, _ = draw_geometry(7, seed=11)
    b, _, _ = draw_geometry(7, seed=11)
    c, _, _ = draw_geometry(8, seed=11)
    d, _, _ = draw_geometry(7, seed=12)
    assert a == b
    assert a != c and a != d
    assert world_seed_sequence(11, 7).spawn_key == np.random.SeedSequence(11).spawn(8)[
        7
    ].spawn(1)[0].spawn_key


def test_unknown_obstacles_appear_only_in_the_chosen_share_of_worlds() -> None:
    always = dataclasses.replace(TINY, unknown_fraction=1.0)
    never = dataclasses.replace(TINY, unknown_fraction=0.0)
    for k in range(3):
        data, _, _ = draw_geometry(k, seed=5, ranges=always)
        hidden = [o for o in data["world"]["obstacles"] if o.get("known") is False]
        assert always.n_unknown[0] <= len(hidden) <= always.n_unknown[1]
        data, _, _ = draw_geometry(k, seed=5, ranges=never)
        assert all(o.get("known", True) for o in data["world"]["obstacles"])


def test_the_budget_lies_between_the_planners_minimum_and_twice_it() -> None:
    world = generate_world(2, seed=3, ranges=TINY)
    assert world.refused is None and world.n_min is not None
    n_min = world.n_min
    n = world.data["sensors"]["n_sensors"]
    assert n_min <= n <= 2 * n_min
    assert n == n_min + round(world.budget_fraction * n_min)
    setup = world.scenario().setup()
    known = setup.world.known()
    plan_tethers(known, setup.configurations, dataclasses.replace(setup.planner, n_sensors=n_min))
    with pytest.raises(InfeasibleError):
        plan_tethers(
            known, setup.configurations, dataclasses.replace(setup.planner, n_sensors=n_min - 1)
        )


def test_a_world_no_budget_serves_is_refused_with_the_planners_reason() -> None:
    world = generate_world(0, seed=2, ranges=dataclasses.replace(TINY, max_sensors=1))
    assert world.n_min is None
    assert world.refused is not None and "sensors" in world.refused
    settings = {"seed": 2, "ranges": dataclasses.replace(TINY, max_sensors=1), "overrides": []}
    rows = trial_generalization(0, np.random.SeedSequence(2, spawn_key=(0,)), settings)
    assert [r.strategy for r in rows] == ["world"]
    assert rows[0].metrics["refused"] == 1.0


def test_an_exported_world_replays_as_the_same_scenario(tmp_path: Path) -> None:
    path = export_world(StudyOptions(seed=4), 1, tmp_path)
    assert path.name == "world-4-1.yaml"
    loaded = load_scenario(path).setup()
    direct = generate_world(1, seed=4).scenario().setup()
    assert len(loaded.configurations) == len(direct.configurations)
    for a, b in zip(loaded.configurations, direct.configurations, strict=True):
        assert np.array_equal(a.X_GC, b.X_GC) and np.array_equal(a.p_CR, b.p_CR)
    assert loaded.roster.n_sensors == direct.roster.n_sensors
    assert [o.known for o in loaded.world.obstacles] == [o.known for o in direct.world.obstacles]


def test_a_trial_runs_every_strategy_and_counts_contacts() -> None:
    ss = np.random.SeedSequence(6, spawn_key=(0,))
    rows = trial_generalization(0, ss, {"seed": 6, "ranges": TINY, "overrides": []})
    by = {(r.strategy, r.configuration): r.metrics for r in rows}
    assert by[("world", None)]["refused"] == 0.0
    assert STRATEGIES == ("tether", "open-loop", "inchworm")
    assert set(STRATEGIES) <= set(registry.names("strategy"))  # run by their registry names
    for name in STRATEGIES:
        run = by[(label(name), None)]
        assert run["failed"] in (0.0, 1.0)
        assert run["contacts_known"] is not None and run["contacts_known"] >= 0
        assert run["no_known_contact"] == float(run["contacts_known"] == 0)
        per_configuration = [m for (s, c), m in by.items() if s == label(name) and c is not None]
        assert len(per_configuration) == 2  # TINY: two configurations
        assert sum(m["contacts_known"] for m in per_configuration) <= run["contacts_known"]
    assert "all_connected" in by[("tether", None)]
    # The inchworm has no tether, but it localizes: integrity scores, no connectivity.
    inchworm = by[("inchworm", None)]
    assert "tether_connected" not in inchworm and "all_connected" not in inchworm
    assert inchworm["silent_failures"] >= 0.0 and inchworm["clean"] in (0.0, 1.0)
    # Integrity scores: open loop raises no integrity event (it is clean by design).
    assert by[("open_loop", None)]["clean"] == 1.0
    assert by[("tether", None)]["silent_failures"] >= 0.0
    for a, b in PAIRS:
        ratio = by[(f"{a}_vs_{b}", None)]
        assert ratio["ratio"] == pytest.approx(by[(a, None)]["p_m"] / by[(b, None)]["p_m"])
        assert ratio["below"] == float(ratio["ratio"] < 1.0)


def test_a_store_made_before_the_inchworm_rows_is_refused_by_name(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = tmp_path / "old.sqlite"
    prepared = get_study("generalization").prepare(StudyOptions(runs=1, seed=1))
    old = {"study": "generalization", "seed": 1, **prepared.identity,
           "scenario": "generated worlds"}  # what the study wrote before the inchworm rows
    Store.open(store, old, 1).close()
    code = main(["experiment", "generalization", "--runs", "1", "--store", str(store),
                 "--out", str(tmp_path), "--no-progress", "--no-plot"])  # fmt: skip
    assert code == 2
    assert capsys.readouterr().err.strip() == (
        f'error: store {store} was created with scenario = "generated worlds", but this run '
        'has scenario = "generated worlds; strategies tether, open-loop, inchworm"; pass '
        "another --store (an existing store is never overwritten)"
    )


def test_export_world_on_a_study_without_worlds_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["experiment", "fig11", "--export-world", "0", "--out", str(tmp_path)])
    assert code == 2
    assert "--export-world: the fig11 study has no generated worlds" in capsys.readouterr().err
