"""Fault injection and the ``faults`` study; measurement outliers against the robust estimator."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tetherswarm.cli import main
from tetherswarm.control.controller import initial_poses
from tetherswarm.errors import RunAborted
from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.localization import localize
from tetherswarm.estimation.metrics import localization_error
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.experiments.faults import (
    FAULT_KINDS,
    SwitchFailure,
    score_rows,
    trial_faults,
)
from tetherswarm.experiments.monte_carlo import StudyOptions, get_study
from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.interface.observer import Tags
from tetherswarm.interface.swarm_io import Commands, Roster
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.planning.types import Plan, Tether
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import Obstacle, World

SHORT_PATH = (
    "path.configurations=[{centroid: [0, 0]}, {centroid: [220, 0]}, {centroid: [440, 0]}, "
    "{centroid: [660, 0]}]"
)


# --- the simulator hook and the switch-failure injector ------------------------------------------
def test_displace_member_moves_the_truth_only_and_refuses_the_impossible() -> None:
    world = World.create(
        (-500, -500, 500, 500),
        obstacles=(Obstacle(np.array([[100.0, 100], [200, 100], [200, 200], [100, 200]])),),
    )
    roster = Roster(1, 1)
    from tetherswarm.models.motion import MotionModel
    from tetherswarm.models.sensing import SensingModel

    X0 = np.zeros((3, 3))
    X0[1] = [50.0, 0.0, 0.0]
    sim = SimulatedSwarm(world, roster, X0, motion=MotionModel(), sensing=SensingModel(),
                         rng=np.random.default_rng(0))  # fmt: skip
    sim.displace_member(2, np.array([30.0, -40.0]))
    assert sim.truth_X_GM()[2].tolist() == [30.0, -40.0, 0.0]
    m = sim.sense()
    k = np.flatnonzero((m.observer == 0) & (m.target == 2))
    assert len(k) == 1 and abs(m.distance[k[0]] - 50.0) < 8 * np.sqrt(2.0)
    with pytest.raises(ValueError, match="home-base sensor cannot be displaced"):
        sim.displace_member(0, np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="lies inside an obstacle"):
        sim.displace_member(1, np.array([100.0, 150.0]))
    assert sim.truth_X_GM()[1].tolist() == [50.0, 0.0, 0.0]


class _StubSim:
    """Truth of a sensor (member 2) and a log of the displacements asked for."""

    def __init__(self, p: np.ndarray) -> None:
        self.X = np.zeros((3, 3))
        self.X[2, :2] = p
        self.moved: list[np.ndarray] = []

        @dataclasses.dataclass
        class _S:
            sensing_range: float = 200.0

        self.sensing = _S()
        self.roster = Roster(1, 1)

    def truth_X_GM(self) -> np.ndarray:
        return self.X.copy()

    def displace_member(self, member: int, delta: np.ndarray) -> None:
        self.moved.append(np.asarray(delta))
        self.X[member, :2] += delta

    def execute(self, commands: Commands) -> Any:
        return None

    def sense(self) -> Any:
        return None


def _plan_with(tether: Tether) -> Plan:
    from tetherswarm.planning.types import PlannerParams

    return Plan(World.create((-1000, -1000, 1000, 1000)), PlannerParams(n_sensors=1), (),
                (tether,), np.zeros((1, 2, 2)), (), 0.0)  # fmt: skip


def test_switch_failure_slips_once_on_arrival_at_the_node() -> None:
    p_L = np.array([0.0, 0.0])
    node = np.array([100.0, 0.0])
    t = Tether(3, "intermediate", "L1", p_L, np.vstack([p_L, node]), node[None], (0,), 100.0)
    sim = _StubSim(np.array([300.0, 0.0]))
    w = SwitchFailure(sim, sim, _plan_with(t))  # default: sideways, 1.25 z_max
    # The stage and configuration are the announced ones; the commands claim the opposite.
    cmd = Commands(np.array([2]), np.zeros(1), np.ones(1), stage="initial", configuration=5)
    w.execute(cmd)
    assert not w.fired  # nothing announced yet
    w.announce(Tags("tether", 3))
    w.execute(cmd)
    assert not w.fired  # not at its node yet
    sim.X[2, :2] = node + np.array([10.0, 5.0])
    w.announce(Tags("initial", 3))
    w.execute(Commands(np.array([2]), np.zeros(1), np.ones(1), stage="tether", configuration=3))
    assert not w.fired  # not the tether-motion stage
    w.announce(Tags("tether", 3))
    w.execute(cmd)
    assert len(w.fired) == 1 and w.fired[0][:2] == (3, "S1")
    assert np.allclose(sim.X[2, :2], node + np.array([0.0, 250.0]))  # 1.25 z_max sideways
    sim.X[2, :2] = node
    w.execute(cmd)
    assert len(sim.moved) == 1  # once per run


# --- the faults study ----------------------------------------------------------------------------
def test_score_rows_success_and_aborted_runs() -> None:
    @dataclasses.dataclass
    class C:
        index: int
        e_m_final: float
        e_l: float = 1.0
        tether_connected: bool | None = True

    @dataclasses.dataclass
    class R:
        configurations: tuple[C, ...]
        events: tuple[Any, ...] = ()
        faults: tuple[Any, ...] = ()
        p_m: float = 0.1

    ok = score_rows("x:with", R((C(1, 10.0), C(2, 49.0))), success_error=50.0)
    run = ok[-1]
    assert run.configuration is None and run.metrics["success"] == 1.0
    assert run.metrics["e_m_mean"] == pytest.approx(29.5)
    bad = score_rows("x:with", R((C(1, 10.0), C(2, 51.0))), success_error=50.0)
    assert bad[-1].metrics["success"] == 0.0
    partial = R((C(1, 3.0),))
    aborted = score_rows("x:with", RunAborted("stop", partial=partial), success_error=50.0)
    assert [r.configuration for r in aborted] == [1, None]
    assert aborted[-1].metrics["success"] == 0.0 and aborted[-1].metrics["aborted"] == 1.0


def test_faults_study_is_registered_with_the_cli(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    study = get_study("faults", "tetherswarm.experiments.faults")
    assert study.module == "tetherswarm.experiments.faults"
    prepared = study.prepare(StudyOptions(runs=2, seed=3))
    assert set(prepared.settings["scenarios"]) == set(FAULT_KINDS)
    assert prepared.runs == 2 and prepared.seed == 3
    with pytest.raises(Exception, match="--scenario is not supported"):
        study.prepare(StudyOptions(scenario="x.yaml"))
    # The command line finds it and prepares it (a dry run: nothing computed).
    assert main(["experiment", "faults", "--runs", "2", "--dry-run", "--out", str(tmp_path)]) == 0
    assert "dry run: faults, 2 trials (seed 7)" in capsys.readouterr().out
    assert not list(tmp_path.iterdir())


def test_one_trial_compares_the_search_with_no_search_on_a_switch_failure() -> None:
    scenario = load_scenario(builtin_scenario_path("switch_failure"), (SHORT_PATH,))
    settings = {"kinds": ["switch_failure"], "scenarios": {"switch_failure": scenario}}
    rows = trial_faults(0, np.random.SeedSequence(5), settings)
    runs = {r.strategy: r.metrics for r in rows if r.configuration is None}
    assert set(runs) == {"switch_failure:with", "switch_failure:without"}
    w, wo = runs["switch_failure:with"], runs["switch_failure:without"]
    # The forced failure is counted the same way in both; only the remedy differs.
    assert w["faults_injected"] == wo["faults_injected"] == 1.0
    assert w["failed_switches"] >= 1.0 and wo["failed_switches"] >= 1.0
    assert wo["switch_recovered_by_search"] == 0.0
    assert w["switch_recovered_by_search"] + w["switch_failed"] == 1.0
    per_conf = [r for r in rows if r.configuration is not None]
    assert sorted({r.configuration for r in per_conf}) == [1, 2, 3]


# --- measurement faults: outliers ----------------------------------------------------------------
#: With 5 % outliers the robust estimator's mean localization error stays within this factor
#: of the error without outliers ...
ROBUST_FACTOR = 1.25
#: ... while plain least squares is worse than the robust estimator by at least this factor.
PLAIN_FACTOR = 1.15
OUTLIER_TRIALS = 24


def test_robust_estimator_keeps_outliers_from_corrupting_the_estimate() -> None:
    """Localize the Fig. 11 team on its longest tether (C5, 5 nodes to L1) from a noisy prior."""
    scenario = load_scenario(builtin_scenario_path("fig11"))
    s = scenario.setup()
    plan = plan_tethers(s.world.known(), s.configurations, s.planner)
    i = 5
    tether = plan.final_tether(i)
    assert tether.n_nodes == 5
    X = initial_poses(s.configurations[i], s.roster)
    for k, sensor in enumerate(tether.sensors):
        X[s.roster.sensor_member(sensor), :2] = tether.p_GN[k]
    robots = s.roster.robots
    errors: dict[str, float] = {}
    for label, fraction, robust in (("clean", 0.0, False), ("plain", 0.05, False),
                                    ("robust", 0.05, True)):  # fmt: skip
        sensing = dataclasses.replace(s.sensing, outlier_fraction=fraction)
        e = []
        for trial in range(OUTLIER_TRIALS):
            rng = np.random.default_rng([3, trial])
            sim = SimulatedSwarm(s.world, s.roster, X, motion=s.motion, sensing=sensing, rng=rng)
            readings = sim.sense()
            prior_X = X.copy()
            prior_X[1:, :2] += rng.normal(0.0, 15.0, (len(X) - 1, 2))
            prior_X[1:, 2] += rng.normal(0.0, 0.1, len(X) - 1)
            cov = np.zeros((len(X), 3, 3))
            cov[1:] = np.diag([15.0**2, 15.0**2, 0.1**2])
            prior = Belief(prior_X, cov, np.full(len(X), 100.0))
            est = localize(readings, prior, s.world, sensing, LocalizerParams(robust=robust))
            e.append(localization_error(X[robots, :2], est.X_GM[robots, :2]))
        errors[label] = float(np.mean(e))
    print(
        f"mean robot localization error [mm]: clean {errors['clean']:.2f}, 5 % outliers "
        f"robust {errors['robust']:.2f} ({errors['robust'] / errors['clean']:.2f}x), plain "
        f"{errors['plain']:.2f} ({errors['plain'] / errors['clean']:.2f}x)"
    )
    assert errors["robust"] <= ROBUST_FACTOR * errors["clean"]
    assert errors["plain"] >= PLAIN_FACTOR * errors["robust"]


# --- a run that cannot continue ---------------------------------------------------------------
def test_a_run_that_cannot_continue_writes_what_was_done_and_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = builtin_scenario_path("sensor_loss").read_text()
    text = text.replace(
        "events:\n  - {kind: sensor_failure, configuration: 4, member: S3}",
        "events:\n"
        + "".join(
            f"  - {{kind: sensor_failure, configuration: 2, member: S{k}}}\n"
            for k in (1, 2, 3, 4, 5)
        ),
    ).replace("sensor_failure_rate: 0.01", "sensor_failure_rate: 0.0")
    assert "configuration: 2, member: S5" in text
    path = tmp_path / "four_lost.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--set", SHORT_PATH]) == 2
    err = capsys.readouterr().err
    assert (
        "error: configuration C2: re-planning after member lost failed: 1 usable sensor(s)" in err
    )
    result = json.loads((out / "result.json").read_text())
    assert result["aborted"] is not None and result["aborted"] in err
    assert [c["index"] for c in result["configurations"]] == [1]  # C1 done, C2 not
    kinds = [e["kind"] for e in result["events"]]
    assert kinds[0] == "member_lost" and kinds[-1] == "replan_failed"
    assert {f["member"] for f in result["faults"]} == {"S1", "S2", "S3", "S4", "S5"}
    # Without re-planning the same run carries on to the end on its broken tethers.
    out2 = tmp_path / "out2"
    assert main(["run", str(path), "--out", str(out2), "--set", SHORT_PATH, "--no-replan"]) == 0
    result2 = json.loads((out2 / "result.json").read_text())
    assert result2["aborted"] is None and len(result2["configurations"]) == 3
