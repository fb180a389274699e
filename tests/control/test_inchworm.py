"""The anchor-based ("inchworm") strategy: information barrier, determinism, anchors, growth."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tetherswarm.control.inchworm import (
    InchwormParams,
    Phase,
    PhasePlan,
    drift_cost,
    planned_moves,
    robot_readings,
    run_inchworm,
    selection_cost,
)
from tetherswarm.control.log import Checkpoint
from tetherswarm.errors import ScenarioError
from tetherswarm.experiments.monte_carlo import fresh_generator
from tetherswarm.experiments.single_run import run_scenario
from tetherswarm.interface.swarm_io import Commands, Executed, Measurements, Roster
from tetherswarm.models.motion import MotionModel
from tetherswarm.models.sensing import SensingModel

from .helpers import Recorder, make_sim, packaged
from .test_controller import Replay

#: Table I's set-up cut to two configurations and six robots: seconds per run.
SMALL = ("path.generator.n_configurations=2", "swarm.n_robots=6")


def _small():
    setup, _ = packaged("table1", SMALL)
    return setup, Roster(setup.roster.n_robots, 0)


def _run(io, setup, **kw):
    return run_inchworm(io, setup.configurations, setup.world.known(), motion=setup.motion,
                        sensing=setup.sensing, params=setup.controller, **kw)  # fmt: skip


# --- the information barrier -----------------------------------------------------------------
def test_replay_without_truth_gives_the_identical_run() -> None:
    setup, roster = _small()
    sim = Recorder(make_sim(setup, seed=3, roster=roster))
    checkpoints: list[Checkpoint] = []
    log = _run(sim, setup, on_checkpoint=checkpoints.append)
    assert sum(k == "sense" for k, _, _ in sim.calls) == log.n_sense > 10
    replay = Replay(roster, sim.calls)
    again: list[Checkpoint] = []
    log2 = _run(replay, setup, on_checkpoint=again.append)
    assert replay.exhausted
    assert log2.to_dict() == log.to_dict()
    assert [(c.configuration, c.stage, c.step, c.e_m_hat) for c in again] == [
        (c.configuration, c.stage, c.step, c.e_m_hat) for c in checkpoints
    ]
    # Not vacuous: the other selection rule asks for other moves.
    with pytest.raises(AssertionError):
        _run(Replay(roster, sim.calls), setup, inchworm=InchwormParams(selection="alternate"))


def test_only_readings_between_robots_are_used() -> None:
    m = Measurements.from_arrays([0, 1, 2, 3], [1, 0, 3, 2], [5, 5, 6, 6], [0, 0, 0, 0],
                                 [1], [0], [40.0], [0.1])  # fmt: skip
    r = robot_readings(m, np.array([1, 2]))
    assert len(r) == 0  # 0 is the home base, 3 is not a robot, landmark readings dropped
    r = robot_readings(m, np.array([1, 2, 3]))
    assert r.observer.tolist() == [2, 3] and r.target.tolist() == [3, 2] and len(r.lm_index) == 0


# --- determinism -----------------------------------------------------------------------------
def test_same_spawn_key_gives_the_same_log() -> None:
    setup, _ = _small()
    a, b, c = (np.random.SeedSequence(7).spawn(3)[k] for k in (1, 1, 2))
    runs = [run_scenario(setup, strategy="inchworm", rng=fresh_generator(s)) for s in (a, b, c)]
    dicts = [r.to_dict() for r in runs]
    for d in dicts:
        d.pop("timings")
    assert dicts[0] == dicts[1]
    assert dicts[0]["configurations"] != dicts[2]["configurations"]
    assert runs[0].roster.n_sensors == 0 and runs[0].sensors_used == 0


# --- anchors stay still ----------------------------------------------------------------------
class _Watch:
    """A SwarmIO in front of the simulator that checks, on the truth, that anchors stay."""

    def __init__(self, sim) -> None:
        self.sim = sim
        self.phase: Phase | None = None
        self.executes = 0

    @property
    def roster(self) -> Roster:
        return self.sim.roster

    def on_phase(self, phase: Phase) -> None:
        robots = set(self.roster.robots.tolist())
        assert set(phase.anchors) | set(phase.movers) == robots
        assert not set(phase.anchors) & set(phase.movers)
        assert phase.anchors, "every phase keeps at least one anchor"
        self.phase = phase

    def execute(self, commands: Commands) -> Executed:
        assert self.phase is not None
        assert not set(commands.members.tolist()) & set(self.phase.anchors)
        anchors = list(self.phase.anchors)
        before = self.sim.truth_X_GM()[anchors].copy()
        executed = self.sim.execute(commands)
        np.testing.assert_array_equal(self.sim.truth_X_GM()[anchors], before)
        self.executes += 1
        return executed

    def sense(self) -> Measurements:
        return self.sim.sense()


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16), selection=st.sampled_from(["optimal", "alternate"]),
       fraction=st.sampled_from([0.3, 0.5]))  # fmt: skip
def test_anchors_never_move_during_a_step(seed: int, selection: str, fraction: float) -> None:
    setup, roster = _small()
    watch = _Watch(make_sim(setup, seed=seed, roster=roster))
    iw = InchwormParams(selection=selection, anchor_fraction=fraction)  # type: ignore[arg-type]
    _run(watch, setup, inchworm=iw, on_phase=watch.on_phase)
    assert watch.executes > 2


def test_optimal_keeps_its_anchor_count_and_anchors_only_robots_that_just_moved() -> None:
    setup, roster = _small()
    phases: list[Phase] = []
    iw = InchwormParams(anchor_fraction=0.3)  # 2 of 6 anchors, 4 movers
    _run(make_sim(setup, seed=5, roster=roster), setup, inchworm=iw, on_phase=phases.append)
    approach = [p for p in phases if p.configuration == 1 and p.stage == "initial"]
    assert len(approach) > 3
    assert len(approach[0].anchors) == 2
    for prev, cur in itertools.pairwise(approach):
        # An anchor of this phase moved in the last one, or had nothing left to do.
        if len(cur.movers) == len(approach[0].movers):
            assert set(cur.anchors) <= set(prev.movers)


# --- the criterion ---------------------------------------------------------------------------
def _plan(p: list[list[float]], step: list[float], P_scale: list[float]) -> PhasePlan:
    n = len(p)
    direction = np.tile([1.0, 0.0], (n, 1))
    P = np.array([np.eye(2) * s for s in P_scale])
    return PhasePlan(np.array(p, dtype=float), P, np.full(n, 1e-4), np.zeros(n), direction,
                     np.array(step, dtype=float))  # fmt: skip


def test_criterion_prefers_well_known_anchors_and_more_readings() -> None:
    kw = dict(motion=MotionModel(), sensing=SensingModel(), radius=160.0)
    mover = np.array([[True, False, False]])  # robot 0 moves 100 mm along +x
    # Robot 2 far out of reach: one anchor reading, from an anchor known to 1 mm^2 or 100 mm^2.
    good = _plan([[0, 0], [100, 60], [2000, 0]], [100, 0, 0], [1.0, 1.0, 1.0])
    poor = _plan([[0, 0], [100, 60], [2000, 0]], [100, 0, 0], [1.0, 100.0, 1.0])
    # Robot 2 beside the goal: a second anchor reading.
    two = _plan([[0, 0], [100, 60], [100, -60]], [100, 0, 0], [1.0, 1.0, 1.0])
    c_good, c_poor, c_two = (selection_cost(p, mover, **kw)[0] for p in (good, poor, two))
    assert c_two < c_good < c_poor
    # No progress, no value: a phase whose only mover has nowhere to go.
    stuck = _plan([[0, 0], [100, 60]], [0, 0], [1.0, 1.0])
    assert np.isinf(selection_cost(stuck, np.array([[True, False]]), **kw)[0])


def test_drift_criterion_prefers_spread_anchors_and_movers_among_them() -> None:
    kw = dict(motion=MotionModel(), sensing=SensingModel(), radius=160.0)
    mover = np.array([[True, False, False]])  # robot 0 moves 100 mm along +x, to (100, 0)
    wide = _plan([[0, 0], [0, 60], [0, -60]], [100, 0, 0], [1.0, 1.0, 1.0])
    narrow = _plan([[0, 0], [0, 10], [0, -10]], [100, 0, 0], [1.0, 1.0, 1.0])
    among = _plan([[0, 0], [100, 60], [100, -60]], [100, 0, 0], [1.0, 1.0, 1.0])
    c_wide, c_narrow, c_among = (drift_cost(p, mover, **kw)[0] for p in (wide, narrow, among))
    # The anchors' frame turns less the wider they stand; its turn moves a mover by its
    # distance from them (100 mm ahead of both pairs, level with the last).
    assert c_among < c_wide < c_narrow
    # Their own (absolute) uncertainty is common to every choice: it does not enter.
    vague = _plan([[0, 0], [0, 60], [0, -60]], [100, 0, 0], [1.0, 100.0, 100.0])
    assert drift_cost(vague, mover, **kw)[0] == pytest.approx(c_wide)
    stuck = _plan([[0, 0], [100, 60]], [0, 0], [1.0, 1.0])
    assert np.isinf(drift_cost(stuck, np.array([[True, False]]), **kw)[0])


def test_moves_are_shortened_to_stay_within_reach_of_an_anchor() -> None:
    plan = _plan([[0, 0], [-50, 0], [150, 0]], [100, 0, 0], [1.0, 1.0, 1.0])
    s = planned_moves(plan, np.array([[True, False, True], [True, False, False]]), 80.0)
    assert s[0, 0] == pytest.approx(30.0)  # only the anchor behind: stop 80 mm from it
    assert s[1, 0] == pytest.approx(100.0)  # the robot ahead is an anchor too: full step


def test_bad_parameters_are_named() -> None:
    with pytest.raises(ValueError, match=r"^InchwormParams.selection: must be one of optimal, "
                                         r"alternate, got 'best'$"):  # fmt: skip
        InchwormParams(selection="best")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^InchwormParams.criterion: must be one of drift, "
                                         r"variance, got 'best'$"):  # fmt: skip
        InchwormParams(criterion="best")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^InchwormParams.anchor_fraction: must be in \(0, 1\)"):
        InchwormParams(anchor_fraction=1.0)
    setup, _ = _small()
    with pytest.raises(ValueError, match="inchworm: needs at least 2 robots, got 1"):
        _run(Replay(Roster(1, 0), []), setup)


# --- error growth ----------------------------------------------------------------------------
def test_error_grows_along_the_path_but_far_more_slowly_than_open_loop() -> None:
    # long_path: 2 m straight away from the start. The inchworm's references are all
    # estimated, so its error does grow with distance; open loop grows ~10x faster
    # (docs/INCHWORM.md: ~15 vs ~190 mm per metre). Wide band: half of open loop's slope.
    setup, _ = packaged("long_path")
    for seed in (0, 1):
        slopes = {}
        for strategy in ("open-loop", "inchworm"):
            r = run_scenario(setup, strategy=strategy, seed=seed)
            x = np.cumsum([c.mean_travel for c in r.configurations])
            y = [c.e_m_final for c in r.configurations]
            slopes[strategy] = float(np.polyfit(x, y, 1)[0])
        assert 0.0 < slopes["inchworm"] < 0.5 * slopes["open-loop"], slopes


def test_the_scenario_carries_the_settings_to_the_run() -> None:
    setup, _ = packaged("table1", (*SMALL, "controller.inchworm.selection=alternate",
                                   "controller.inchworm.max_step=60"))  # fmt: skip
    assert setup.inchworm == InchwormParams(selection="alternate", max_step=60.0)
    r = run_scenario(setup, strategy="inchworm", seed=4)
    # The run used the scenario's rule: the same run with the default rule is different.
    default = run_scenario(setup, strategy="inchworm", seed=4, inchworm=InchwormParams())
    assert r.log.to_dict() != default.log.to_dict()
    criterion, _ = packaged("table1", ("controller.inchworm.criterion=variance",))
    assert criterion.inchworm == InchwormParams(criterion="variance") != InchwormParams()
    # A bad value is named with its place in the scenario.
    with pytest.raises(ScenarioError, match=r"controller\.inchworm\.selection: must be"):
        packaged("table1", ("controller.inchworm.selection=best",))
    with pytest.raises(ScenarioError, match=r"controller\.inchworm\.criterion: "):
        packaged("table1", ("controller.inchworm.criterion=best",))


def test_paired_difference_is_the_paired_t_interval_over_common_trials() -> None:
    from scipy.stats import t as t_dist
    from scipy.stats import ttest_rel, wilcoxon

    from tetherswarm.experiments.store import StoredRow
    from tetherswarm.experiments.studies import paired_difference

    a = [0.10, 0.30, 0.20, 0.50]
    b = [0.20, 0.35, 0.40, 0.55, 9.0]  # trial 4 has no 'a': not paired
    stored = [StoredRow(k, "a", None, {"p_m": v}) for k, v in enumerate(a)]
    stored += [StoredRow(k, "b", None, {"p_m": v}) for k, v in enumerate(b)]
    stored += [StoredRow(0, "a", 1, {"p_m": 100.0})]  # per-configuration rows are ignored
    d = paired_difference(stored, "a", "b")
    assert d["n"] == 4 and d["a_lower_fraction"] == 1.0
    assert d["mean_difference"] == pytest.approx(-0.1)
    assert d["p_value"] == pytest.approx(ttest_rel(a, b[:4]).pvalue)
    assert d["wilcoxon_p"] == pytest.approx(wilcoxon(a, b[:4]).pvalue)
    assert (d["median_a"], d["median_b"]) == pytest.approx((0.25, 0.375))
    diff = np.subtract(a, b[:4])
    half = t_dist.ppf(0.995, 3) * diff.std(ddof=1) / 2.0
    assert d["ci"] == pytest.approx([-0.1 - half, -0.1 + half])


def test_the_table1_printout_shows_no_paper_values_for_the_inchworm_rows() -> None:
    from rich.console import Console

    from tetherswarm.cli.experiment import _print_table1

    entry = {"mean": 0.0158, "std": 0.008, "ci99": [0.014, 0.0176], "n": 140}
    rows = {"tether:paper": {**entry, "paper": {"mean": 0.074, "std": 0.037,
                                                "ci99": [0.070, 0.078]}},
            "inchworm:paper": entry}  # fmt: skip
    console = Console(record=True, width=200)
    _print_table1(console, rows)
    lines = {line.split("│")[1].strip(): line for line in console.export_text().splitlines()
             if "│" in line and ":paper" in line}  # fmt: skip
    assert "0.074" in lines["tether:paper"] and "0.074" not in lines["inchworm:paper"]


def test_a_negative_error_slope_is_summarized_with_a_t_interval() -> None:
    # The tether's error is bounded: its slope against distance is often slightly negative.
    from tetherswarm.experiments.monte_carlo import summarize
    from tetherswarm.experiments.store import StoredRow

    slopes = [-0.02, 0.01, -0.03]
    stored = [StoredRow(k, "tether", None, {"slope": v}) for k, v in enumerate(slopes)]
    (row,) = summarize(stored)
    assert row["metric"] == "slope" and row["interval"] == "t"
    assert row["mean"] == pytest.approx(-0.04 / 3)
    assert row["ci99"][0] < row["mean"] < row["ci99"][1] and row["ci99"][0] < -0.03


def test_the_study_is_found_by_name_in_a_fresh_process() -> None:
    # A study registered on import but missing from the registry's entry points was
    # "unknown" to `tetherswarm experiment inchworm` until something imported its module.
    import subprocess
    import sys

    code = ("from tetherswarm.experiments.monte_carlo import get_study; "
            "print(get_study('inchworm').name)")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True)  # fmt: skip
    assert out.stdout.strip() == "inchworm"
