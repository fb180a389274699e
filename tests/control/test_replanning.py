"""Online re-planning (paper IV.C): remedies in order, the landmark search, and seeded runs.

Unknown wall (corridor_wall), lost sensor (Fig. 11 set-up), forced switch failure (Fig. 11
set-up at sf 1.8) and, in ``tests/experiments/test_faults.py``, measurement outliers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from tetherswarm.control.controller import run_tether_strategy
from tetherswarm.control.log import Event, RunLog
from tetherswarm.control.replanning import (
    REMEDIES,
    ReplanParams,
    TetherReplanner,
    back_off_targets,
    push_outside,
    replan_tethers,
    search_pattern,
)
from tetherswarm.control.stages import tether_chain
from tetherswarm.errors import InfeasibleError
from tetherswarm.estimation.metrics import motion_error
from tetherswarm.experiments.injectors import SwitchFailure
from tetherswarm.experiments.scenario import Setup
from tetherswarm.geometry.regions import Region
from tetherswarm.interface.observer import RunObserver
from tetherswarm.interface.swarm_io import Executed, Roster
from tetherswarm.models.swarm import SwarmConfiguration
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.planning.types import Plan, PlannerParams
from tetherswarm.world import Obstacle, World

from .helpers import make_sim, packaged

Z_MAX = 200.0


def _box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


# --- remedies of IV.C, in order (planning only) ----------------------------------------------
def _detour_world() -> tuple[World, tuple[SwarmConfiguration, ...]]:
    """L0 at the origin, the swarm 500 mm along +x, a revealed wall across the straight line."""
    world = World.create(
        (-300.0, -600.0, 900.0, 600.0),
        obstacles=(Obstacle(_box(200, -150, 260, 150), known=True, name="revealed1"),),
    )
    c0 = SwarmConfiguration(np.array([0.0, 0.0, 0.0]), np.array([[10.0, 0.0], [-10.0, 0.0]]))
    c1 = SwarmConfiguration(np.array([500.0, 0.0, 0.0]), np.array([[10.0, 0.0], [-10.0, 0.0]]))
    return world, (c0, c1)


def _check_chain(plan: Plan, world: World, available: set[int]) -> None:
    """Tether invariants: nodes within spacing along the path, in sight, sensors available."""
    region = world.region(known_only=False)
    for t in plan.tethers:
        pts = np.vstack([t.p_GL, t.p_GN])
        gaps = np.hypot(*np.diff(pts, axis=0).T)
        assert gaps.max() <= plan.params.spacing + 1e-6
        assert region.line_of_sight(pts[:-1], pts[1:]).all()
        assert set(t.sensors) <= available
        assert len(t.sensors) == t.n_nodes


@pytest.mark.parametrize(
    ("serving", "alive", "remedy"),
    [
        (range(8), range(8), "new_tethers"),
        (range(4), range(8), "redundant_sensors"),
        (range(4), range(5), "respaced"),
    ],
)
def test_remedies_are_tried_in_the_papers_order(serving: range, alive: range, remedy: str) -> None:
    world, configs = _detour_world()
    params = PlannerParams(n_sensors=8)
    # On the map without the wall the tether is straight: 5 nodes.
    straight = plan_tethers(World.create(world.bounds), configs, params)
    assert straight.tethers[0].n_nodes == 5
    r = replan_tethers(
        world, configs, params, first_configuration=1, initial_connectivity="L0",
        sensor_start=np.zeros((8, 2)), serving=list(serving), alive=list(alive),
    )  # fmt: skip
    assert r.remedy == remedy
    # Each earlier remedy was tried, in order, and failed, saying why.
    k = REMEDIES.index(remedy)
    tried = [a.split(" with ")[0] for a in r.attempts]
    assert tried[:k] == [x.replace("_", " ") for x in REMEDIES[:k]]
    assert all("configuration C1:" in a for a in r.attempts)
    _check_chain(r.plan, world, set(r.available))
    tether = r.plan.final_tether(1)
    # Round the wall, not through it: longer than the straight 500 mm.
    assert tether.length > 500.0 + 1.0
    if remedy == "redundant_sensors":
        assert set(tether.sensors) - set(serving)  # a redundant sensor was brought in
    if remedy == "respaced":
        assert r.safety_factor < params.safety_factor
        assert r.plan.params.spacing == pytest.approx(Z_MAX / r.safety_factor)
        assert tether.n_nodes <= len(alive)
    else:
        assert r.safety_factor == params.safety_factor


def test_no_remedy_raises_with_every_attempt_named() -> None:
    world, configs = _detour_world()
    params = PlannerParams(n_sensors=8)
    with pytest.raises(InfeasibleError) as info:
        replan_tethers(
            world, configs, params, first_configuration=1, initial_connectivity="L0",
            sensor_start=np.zeros((8, 2)), serving=[0, 1], alive=[0, 1, 2],
        )  # fmt: skip
    msg = str(info.value)
    assert msg.startswith("new tethers with 2 sensor(s) at sf 2: configuration C1:")
    assert "redundant sensors with 3 sensor(s) at sf 2: configuration C1:" in msg
    for sf in ReplanParams().safety_factors:
        assert f"respaced with 3 sensor(s) at sf {sf:g}: configuration C1:" in msg


def test_respacing_never_goes_below_the_smallest_safety_factor() -> None:
    world, configs = _detour_world()
    rp = ReplanParams(safety_factors=(1.9,))
    with pytest.raises(InfeasibleError, match=r"respaced with 5 sensor\(s\) at sf 1.9:"):
        replan_tethers(
            world, configs, PlannerParams(n_sensors=8), first_configuration=1,
            initial_connectivity="L0", sensor_start=np.zeros((8, 2)), serving=range(5),
            alive=range(5), replan_params=rp,
        )  # fmt: skip


# --- geometry helpers ---------------------------------------------------------------------------
def test_back_off_targets_keep_the_clearance_and_move_only_the_near() -> None:
    world = World.create((-500, -500, 500, 500), obstacles=(Obstacle(_box(0, 0, 100, 100)),))
    rng = np.random.default_rng(4)
    p = rng.uniform(-150, 250, (300, 2))
    q = back_off_targets(world, p, 30.0)
    geom = world.region(known_only=True).geometry
    import shapely

    d_before = shapely.distance(geom, shapely.points(p))
    d_after = shapely.distance(geom, shapely.points(q))
    near = d_before < 30.0
    assert near.any() and (~near).any()
    assert np.all(d_after[near] >= 30.0 - 1e-6)
    assert np.array_equal(q[~near], p[~near])
    inside = Region([_box(0, 0, 100, 100)]).contains_interior(p)
    assert inside.any()
    assert not world.region(known_only=True).contains_interior(push_outside(world, p)).any()


def test_search_pattern_is_an_expanding_spiral_of_bounded_chords() -> None:
    rp = ReplanParams()
    p_L = np.array([50.0, -20.0])
    node = p_L + np.array([0.0, 100.0])
    pts = search_pattern(p_L, node, Z_MAX, rp)
    r = np.hypot(*(pts - p_L).T)
    radii = np.array(rp.search_rings) * Z_MAX
    # Every point lies on a ring, innermost ring first, and the first toward the node.
    assert np.allclose(np.min(np.abs(r[:, None] - radii[None, :]), axis=1), 0.0, atol=1e-9)
    assert np.all(np.diff(r) >= -1e-9)
    assert np.allclose((pts[0] - p_L) / r[0], [0.0, 1.0])
    # One sense of rotation; no point further than the chord from the next on its ring.
    ang = np.unwrap(np.arctan2(*(pts - p_L).T[::-1]))
    assert np.all(np.diff(ang) > -1e-9)
    same = np.isclose(r[1:], r[:-1])
    chords = np.hypot(*np.diff(pts, axis=0).T)[same]
    assert chords.max() <= rp.search_chord * Z_MAX + 1e-9
    # Covering: some point of each ring is within z_max - 1 of any offset e with |e| < rho.
    for rho in radii:
        ring = pts[np.isclose(r, rho)] - p_L
        for phi in np.linspace(0, 2 * np.pi, 37):
            e = 0.9 * rho * np.array([np.cos(phi), np.sin(phi)])
            assert np.hypot(*(ring + e).T).min() < Z_MAX


def test_search_pattern_skips_points_in_obstacles_or_out_of_sight() -> None:
    world = World.create((-400, -400, 400, 400), obstacles=(Obstacle(_box(60, -400, 90, 400)),))
    pts = search_pattern([0.0, 0.0], [-100.0, 0.0], Z_MAX, None, world)
    assert len(pts) > 0
    region = world.region(known_only=True)
    assert not region.contains_interior(pts).any()
    assert region.line_of_sight(pts, np.zeros_like(pts)).all()
    assert np.all(pts[:, 0] < 60.0)  # beyond the wall nothing is in sight of the landmark


# --- seeded runs through the controller ----------------------------------------------------------
def _run(
    setup: Setup,
    plan: Plan,
    seed: int,
    *,
    replanning: bool,
    wrap: Callable[[Any, Plan], Any] | None = None,
) -> tuple[RunLog, dict[int, float], TetherReplanner | None, Any]:
    """The tether strategy through a simulator; truth read at the checkpoints only."""
    sim = make_sim(setup, seed)
    io = sim if wrap is None else wrap(sim, plan)
    err: dict[int, float] = {}
    held: dict[int, bool] = {}
    robots = setup.roster.robots

    def on_checkpoint(cp: Any) -> None:
        if cp.stage == "tether" and cp.tether_kind == "final" and cp.chain:
            held[cp.configuration] = bool(sim.chain_holds(cp.chain, cp.connectivity_point))
        if cp.stage in ("initial", "correction"):
            X = sim.truth_X_GM()
            err[cp.configuration] = motion_error(
                X[robots, :2], setup.configurations[cp.configuration].p_GR
            )

    rp = TetherReplanner(plan) if replanning else None
    log = run_tether_strategy(
        io,
        plan,
        motion=setup.motion,
        sensing=setup.sensing,
        params=setup.controller,
        on_checkpoint=on_checkpoint,
        replan=rp,
        observer=io if isinstance(io, RunObserver) else None,  # SwitchFailure: announcements
    )
    sim.held = held  # the chain condition (truth) at the end of each final placement
    return log, err, rp, sim


def _kinds(log: RunLog) -> list[str]:
    return [e.kind for e in log.events if e.kind != "contact"]


#: Corridor: behind the unknown wall (C3..C5) the corrected error with re-planning stays within
#: this factor of the error the same runs have without the wall (medians over the seeds of
#: each run's mean over C3..C5).
CORRIDOR_FACTOR = 2.0
CORRIDOR_SEEDS = range(8)
BEHIND = (3, 4, 5)


def test_unknown_wall_is_routed_around_and_the_error_stays_of_its_size() -> None:
    setup, plan = packaged("corridor_wall")
    world = setup.world
    fin = [k for k, o in enumerate(world.obstacles) if not o.known]
    assert len(fin) == 1
    true_region = world.region(known_only=False)
    # The plan (on the map) runs the C3 and C4 tethers straight through the unknown fin.
    fin_region = Region([world.obstacles[fin[0]].vertices])
    for i in (3, 4):
        t = plan.final_tether(i)
        pts = np.vstack([t.p_GL, t.p_GN])
        assert not fin_region.line_of_sight(pts[:-1], pts[1:]).all()
    kept = tuple(o for k, o in enumerate(world.obstacles) if k not in fin)
    no_wall = dataclasses.replace(setup, world=World(world.bounds, world.landmarks, kept))

    errors: dict[str, list[float]] = {"re-planning": [], "no re-planning": [], "no wall": []}
    held: dict[str, list[bool]] = {"re-planning": [], "no re-planning": []}
    for seed in CORRIDOR_SEEDS:
        log, err, rp, sim = _run(setup, plan, seed, replanning=True)
        kinds = _kinds(log)
        assert "obstacle_revealed" in kinds
        k = kinds.index("obstacle_revealed")
        assert kinds[k + 1 : k + 3] == ["replan", "replanned"]
        assert rp is not None and rp.replans
        for i in BEHIND:
            new = rp.plan.final_tether(i)
            pts = np.vstack([new.p_GL, new.p_GN])
            # The re-planned tethers go round the fin: every link in sight in the true world,
            assert true_region.line_of_sight(pts[:-1], pts[1:]).all()
            # ... and they are the tethers the controller used.
            assert log.configuration(i).chain == tether_chain(new, setup.roster)
        assert rp.plan.final_tether(3).length > plan.final_tether(3).length
        errors["re-planning"].append(float(np.mean([err[i] for i in BEHIND])))
        held["re-planning"] += [sim.held[i] for i in (3, 4)]
        log1, err1, _, sim1 = _run(setup, plan, seed, replanning=False)
        assert "obstacle_revealed" in _kinds(log1) and "replan" not in _kinds(log1)
        errors["no re-planning"].append(float(np.mean([err1[i] for i in BEHIND])))
        held["no re-planning"] += [sim1.held[i] for i in (3, 4)]
        log0, err0, _, _ = _run(no_wall, plan, seed, replanning=True)
        assert "obstacle_revealed" not in _kinds(log0)
        errors["no wall"].append(float(np.mean([err0[i] for i in BEHIND])))
    med = {k: float(np.median(v)) for k, v in errors.items()}
    ratio = med["re-planning"] / med["no wall"]
    frac = {k: float(np.mean(v)) for k, v in held.items()}
    print("corridor, corrected error behind the wall (median of the C3..C5 means) [mm]: "
          + ", ".join(f"{k} {v:.1f}" for k, v in med.items()) + f"; ratio {ratio:.2f}; "
          + "C3/C4 tethers holding (truth): "
          + ", ".join(f"{k} {v:.0%}" for k, v in frac.items()))  # fmt: skip
    assert ratio <= CORRIDOR_FACTOR
    # Re-planned, the C3 and C4 tethers mostly hold round the fin; without, the fin cuts them.
    assert frac["re-planning"] >= 0.5
    assert frac["no re-planning"] <= 0.25


def test_losing_a_sensor_mid_path_on_fig11_uses_a_feasible_re_plan() -> None:
    setup, plan = packaged("fig11")
    n_c = len(setup.configurations) - 1
    roster = setup.roster
    lost = roster.sensor_member(2)  # S3
    assert any(2 in t.sensors for t in plan.tethers if t.configuration >= 4)

    class FailAt:
        """Fails S3 at the first command of C4 (experiment-layer fault injection)."""

        def __init__(self, sim: Any, _plan: Plan) -> None:
            self.sim = sim

        @property
        def roster(self) -> Roster:
            return self.sim.roster

        def execute(self, commands: Any) -> Executed:
            if commands.configuration == 4 and self.sim.truth_alive()[lost]:
                self.sim.fail_member(lost)
            return self.sim.execute(commands)

        def sense(self) -> Any:
            return self.sim.sense()

    log, err, rp, _sim = _run(setup, plan, 0, replanning=True, wrap=FailAt)
    kinds = _kinds(log)
    assert kinds[:3] == ["member_lost", "replan", "replanned"]
    assert log.events[0].members == (lost,) and log.events[0].configuration == 4
    assert rp is not None and len(rp.replans) == 1
    new = rp.replans[0].plan
    # Feasible: every remaining tether holds the chain invariants with the sensors left.
    _check_chain(new, setup.world, set(range(roster.n_sensors)) - {2})
    assert {t.configuration for t in new.tethers if t.kind == "final"} == set(range(4, n_c + 1))
    # Used: C4..C8 ran on the re-plan's tethers, none with S3; all configurations completed.
    for i in range(4, n_c + 1):
        assert log.configuration(i).chain == tether_chain(new.final_tether(i), roster)
        assert lost not in log.configuration(i).chain
    assert sorted(err) == list(range(1, n_c + 1))
    # The five-node tethers (C5, C8) at sf 2 no longer fit four sensors.
    assert rp.replans[0].remedy == "respaced"
    print("Fig. 11 with S3 lost at C4, corrected errors [mm]:",
          {i: round(e, 1) for i, e in err.items()}, rp.replans[0].describe())  # fmt: skip
    assert max(err.values()) <= 0.25 * Z_MAX


def _switch_setup() -> tuple[Setup, Plan]:
    setup, _ = packaged("switch_failure")
    setup = dataclasses.replace(setup, configurations=setup.configurations[:4], events=())
    return setup, plan_tethers(setup.world.known(), setup.configurations, setup.planner)


def _slip(**kw: Any) -> tuple[Callable[[Any, Plan], SwitchFailure], list[SwitchFailure]]:
    made: list[SwitchFailure] = []

    def wrap(sim: Any, plan: Plan) -> SwitchFailure:
        w = SwitchFailure(sim, sim, plan, configuration=3, **kw)
        made.append(w)
        return w

    return wrap, made


def _switch_events(log: RunLog) -> list[Event]:
    return [e for e in log.events if e.kind in ("failed_switch", "landmark_search",
                                                "switch_failed")]  # fmt: skip


def test_switch_failure_along_the_tether_is_recovered_by_sensor_correction() -> None:
    setup, plan = _switch_setup()
    wrap, made = _slip(angle=0.0, offset=150.0)
    log, _err, rp, _ = _run(setup, plan, 0, replanning=True, wrap=wrap)
    assert len(made[0].fired) == 1
    events = _switch_events(log)
    assert [(e.kind, e.recovered) for e in events] == [("failed_switch", True)]
    assert events[0].configuration == 3 and events[0].stage == "tether"
    assert rp is not None and not rp.searches and not rp.replans


SWITCH_SEEDS = range(4)


def test_switch_failure_out_of_everyones_range_is_recovered_by_the_search() -> None:
    setup, plan = _switch_setup()
    recovered = 0
    for seed in SWITCH_SEEDS:
        wrap, made = _slip()
        log, err, rp, _ = _run(setup, plan, seed, replanning=True, wrap=wrap)
        assert len(made[0].fired) == 1
        events = _switch_events(log)
        # Counted: one failed switch that correction did not recover, then the search.
        assert events[0].kind == "failed_switch" and events[0].recovered is False
        assert events[1].kind in ("landmark_search", "switch_failed")
        assert rp is not None and len(rp.searches) == 1
        if events[1].kind == "landmark_search":
            assert events[1].recovered is True
            assert rp.searches[0].on_node
            recovered += 1
        else:  # a clear failure event, and the plan redone without the stranded sensor
            assert _kinds(log)[_kinds(log).index("switch_failed") + 1] == "replan"
        assert sorted(err) == [1, 2, 3]
    print(f"forced switch failures recovered by the search: {recovered}/{len(SWITCH_SEEDS)}")
    assert recovered >= len(SWITCH_SEEDS) - 1
    # Without re-planning the same failure stays unrecovered: no search.
    wrap, made = _slip()
    log0, _, _, _ = _run(setup, plan, SWITCH_SEEDS[0], replanning=False, wrap=wrap)
    assert len(made[0].fired) == 1
    ev0 = _switch_events(log0)
    assert [(e.kind, e.recovered) for e in ev0] == [("failed_switch", False)]
