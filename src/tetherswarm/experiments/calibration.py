"""Motion-noise calibration, the one choice fitted to the paper (``experiment calibrate``).

The paper gives no motion-noise values. We fix their form (docs/ARCHITECTURE.md, "Noise
values": turn error ``k_turn |turn| + sigma_turn0``, distance error ``k_dist d``, heading drift
``k_drift d``) and choose the defaults so that the *open-loop* baseline of the Table I study
matches the paper's open-loop swarm-motion performance (``p_m`` = 0.659, 99 % CI 0.608-0.709); every
closed-loop figure is then a prediction.

Procedure (reproducible, deterministic):

1. A few *shapes* of the noise (:data:`FAMILIES`): the relative sizes of the four terms.
2. For each shape, one scale factor ``s`` multiplies all four terms; ``s`` is found by
   bisection on ``log s`` so that the mean open-loop ``p_m`` over the Table I trials (the
   same seed, paths and noise streams as ``tetherswarm experiment table1``) equals the paper's
   0.659. Common random numbers make the mean a smooth, increasing function of ``s``.
3. The sample standard deviation of ``p_m`` at that scale is compared with the paper's 0.436.
   The rule: of the shapes with all four terms non-zero, the one whose spread comes closest
   to the paper's is chosen, and its parameters become the
   :class:`~tetherswarm.models.motion.MotionNoise` defaults (docs/REPRODUCTION.md records
   the search and why shapes with a zero term are shown but not eligible).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tetherswarm.experiments.monte_carlo import StudyOptions, open_executor, spawn_keys
from tetherswarm.experiments.statistics import mean_ci
from tetherswarm.models.motion import MotionNoise

#: Target: the paper's open-loop p_m (Table I): sample mean, sample std, 99 % CI of the mean.
PAPER_OPEN_LOOP: dict[str, Any] = {"mean": 0.659, "std": 0.436, "ci99": (0.608, 0.709)}

_DEG = math.pi / 180.0

#: Noise shapes searched (scale 1 values): name -> MotionNoise fields.
#: ``k_drift`` is in rad/mm (1 deg/m = pi/180/1000 rad/mm). The shapes with a zero term are
#: there to show how the spread depends on the kind of error; only shapes with all four
#: terms non-zero are eligible as defaults (a robot with exactly zero odometry or drift error
#: is not physical, and a zero along-track variance makes the motion prior singular).
FAMILIES: dict[str, dict[str, float]] = {
    # All four terms, in the proportions of the foundation's provisional defaults.
    "all terms": {"k_turn": 0.05, "sigma_turn0": 1.0 * _DEG, "k_dist": 0.05,
                  "k_drift": 50.0 * _DEG / 1000.0},
    # All four terms, turning errors dominant (small odometry and drift errors).
    "turn-dominated": {"k_turn": 0.05, "sigma_turn0": 1.0 * _DEG, "k_dist": 0.01,
                       "k_drift": 10.0 * _DEG / 1000.0},
    # Only turning errors (proportional and constant).
    "turn only": {"k_turn": 0.05, "sigma_turn0": 1.0 * _DEG, "k_dist": 0.0, "k_drift": 0.0},
    # Only odometry scale errors.
    "distance only": {"k_turn": 0.0, "sigma_turn0": 0.0, "k_dist": 0.05, "k_drift": 0.0},
    # Only heading drift along the straight leg.
    "drift only": {"k_turn": 0.0, "sigma_turn0": 0.0, "k_dist": 0.0,
                   "k_drift": 50.0 * _DEG / 1000.0},
}


@dataclass(frozen=True)
class FamilyFit:
    """The calibrated scale of one noise shape and the open-loop statistics it gives."""

    family: str
    scale: float
    noise: dict[str, float]
    mean: float
    std: float
    ci99: tuple[float, float]
    runs: int
    evaluations: int


def open_loop_pm(
    noise: Mapping[str, float], *, runs: int, seed: int, scenario: Any
) -> np.ndarray:
    """Open-loop ``p_m`` of the first ``runs`` Table I trials under motion noise ``noise``.

    Uses the Table I trial's own path and noise streams (:func:`studies._setup_and_noise`),
    so the values are those ``experiment table1`` would report for its ``open_loop`` rows.
    """
    from tetherswarm.experiments.studies import _run, _setup_and_noise

    settings = {"scenario": scenario, "motion_noise_override": dict(noise)}
    out = np.empty(runs)
    for i, key in enumerate(spawn_keys(seed, runs)):
        ss = np.random.SeedSequence(seed, spawn_key=key)
        setup, noise_ss = _setup_and_noise(ss, settings, random_path=True)
        result = _run(setup, "open-loop", noise_ss)
        out[i] = np.nan if isinstance(result, Exception) else result.p_m
    return out


def spread_decomposition(
    noise: Mapping[str, float], *, paths: int, repeats: int, seed: int, scenario: Any
) -> dict[str, float]:
    """Where the run-to-run spread of open-loop ``p_m`` comes from.

    Each of ``paths`` Table I paths is run ``repeats`` times with independent noise. Returns
    the total std, the std of the per-path means (the path's own difficulty) and the mean
    within-path std (the noise, averaged over the 10 robots and 5 configurations).
    """
    from tetherswarm.experiments.studies import _run, _setup_and_noise

    settings = {"scenario": scenario, "motion_noise_override": dict(noise)}
    pm = np.empty((paths, repeats))
    for i, key in enumerate(spawn_keys(seed, paths)):
        ss = np.random.SeedSequence(seed, spawn_key=key)
        setup, noise_ss = _setup_and_noise(ss, settings, random_path=True)
        for r, child in enumerate(noise_ss.spawn(repeats)):
            result = _run(setup, "open-loop", child)
            pm[i, r] = np.nan if isinstance(result, Exception) else result.p_m
    return {
        "paths": paths,
        "repeats": repeats,
        "mean": float(np.nanmean(pm)),
        "std_total": float(np.nanstd(pm, ddof=1)),
        "std_between_paths": float(np.nanstd(np.nanmean(pm, axis=1), ddof=1)),
        "std_within_path": float(np.sqrt(np.nanmean(np.nanvar(pm, axis=1, ddof=1)))),
    }


def fit_family(
    family: str,
    base: Mapping[str, float],
    *,
    runs: int,
    seed: int,
    scenario: Any,
    target: float = 0.659,
    tolerance: float = 0.002,
    max_evaluations: int = 40,
) -> FamilyFit:
    """Bisection on ``log(scale)`` until the mean open-loop ``p_m`` is within ``tolerance``."""

    def noise_at(s: float) -> dict[str, float]:
        return {k: float(v) * s for k, v in base.items()}

    def mean_at(s: float) -> tuple[float, np.ndarray]:
        pm = open_loop_pm(noise_at(s), runs=runs, seed=seed, scenario=scenario)
        return float(np.nanmean(pm)), pm

    lo, hi = 0.1, 10.0
    m_hi, pm = mean_at(hi)
    evaluations = 1
    while m_hi < target and evaluations < max_evaluations:  # widen if needed
        lo, hi = hi, hi * 4.0
        m_hi, pm = mean_at(hi)
        evaluations += 1
    s, m = hi, m_hi
    while evaluations < max_evaluations:
        s = math.sqrt(lo * hi)
        m, pm = mean_at(s)
        evaluations += 1
        if abs(m - target) <= tolerance:
            break
        if m < target:
            lo = s
        else:
            hi = s
    values = pm[np.isfinite(pm)]
    mean, std, ci_lo, ci_hi = mean_ci(values)
    return FamilyFit(
        family=family,
        scale=s,
        noise=noise_at(s),
        mean=mean,
        std=float(std or 0.0),
        ci99=(float(ci_lo or mean), float(ci_hi or mean)),
        runs=len(values),
        evaluations=evaluations,
    )


def _fit_task(
    family: str, base: dict[str, float], runs: int, seed: int, scenario: Any
) -> FamilyFit:
    return fit_family(family, base, runs=runs, seed=seed, scenario=scenario)


def eligible(fit: FamilyFit) -> bool:
    """Whether a fitted shape may become the defaults: all four terms non-zero."""
    return all(v > 0.0 for v in fit.noise.values())


def choose(fits: list[FamilyFit]) -> FamilyFit:
    """Apply the rule: of the eligible fits, the one whose spread is closest to 0.436."""
    return min(
        (f for f in fits if eligible(f)), key=lambda f: abs(f.std - PAPER_OPEN_LOOP["std"])
    )


def run_calibration(
    options: StudyOptions,
    *,
    jobs: int | None = None,
    cluster: str | None = None,
    out: str | os.PathLike[str] = "results/calibrate",
    progress: bool = False,
) -> dict[str, Any]:
    """Fit every noise shape, print the table, write ``OUT/calibration.json``.

    ``options.runs`` (default: the Table I scenario's 500) and ``options.seed`` (default: its
    seed) select the trials; ``options.scenario``/``overrides`` another scenario.
    """
    from rich.console import Console
    from rich.table import Table

    from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario

    path = options.scenario if options.scenario is not None else builtin_scenario_path("table1")
    scenario = load_scenario(path, options.overrides)
    runs = scenario.runs if options.runs is None else int(options.runs)
    seed = scenario.seed if options.seed is None else int(options.seed)
    with open_executor(jobs, cluster) as info:
        futures = [
            info.executor.submit(_fit_task, name, dict(base), runs, seed, scenario)
            for name, base in FAMILIES.items()
        ]
        fits = [f.result() for f in futures]
    chosen = choose(fits)
    spread = spread_decomposition(chosen.noise, paths=min(runs, 100), repeats=10, seed=seed,
                                  scenario=scenario)
    table = Table(
        title=f"Motion-noise calibration: open-loop p_m over {runs} Table I paths (seed {seed});"
        f" paper {PAPER_OPEN_LOOP['mean']} (std {PAPER_OPEN_LOOP['std']}, 99 % CI "
        f"{PAPER_OPEN_LOOP['ci99'][0]}-{PAPER_OPEN_LOOP['ci99'][1]})"
    )
    for col in ("shape", "scale", "k_turn", "sigma_turn0 (deg)", "k_dist", "k_drift (deg/m)",
                "mean p_m", "std p_m", "99% CI", "chosen"):
        table.add_column(col, justify="left" if col == "shape" else "right", no_wrap=True)
    for f in fits:
        n = f.noise
        table.add_row(
            f.family,
            f"{f.scale:.4g}",
            f"{n['k_turn']:.4g}",
            f"{n['sigma_turn0'] / _DEG:.4g}",
            f"{n['k_dist']:.4g}",
            f"{n['k_drift'] / _DEG * 1000.0:.4g}",
            f"{f.mean:.3f}",
            f"{f.std:.3f}",
            f"\\[{f.ci99[0]:.3f}, {f.ci99[1]:.3f}]",
            "<==" if f is chosen else ("" if eligible(f) else "not eligible"),
        )
    console = Console()
    if not console.is_terminal:
        console = Console(width=160)
    console.print(table)
    defaults = MotionNoise()
    current = {f.name: float(getattr(defaults, f.name)) for f in dataclasses.fields(defaults)}
    report = {
        "experiment": "calibrate",
        "runs": runs,
        "seed": seed,
        "scenario": scenario.name,
        "paper_open_loop": PAPER_OPEN_LOOP,
        "fits": [dataclasses.asdict(f) for f in fits],
        "chosen": dataclasses.asdict(chosen),
        "spread_of_chosen": spread,
        "current_defaults": current,
    }
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    (d / "calibration.json").write_text(json.dumps(report, indent=1) + "\n")
    console.print(f"chosen: {chosen.family} -> MotionNoise({json.dumps(chosen.noise)})")
    console.print(
        f"spread of the chosen noise over {spread['paths']} paths x {spread['repeats']} noise "
        f"draws: total std {spread['std_total']:.3f} = between paths "
        f"{spread['std_between_paths']:.3f} (+) within a path {spread['std_within_path']:.3f}"
    )
    console.print(f"current MotionNoise defaults: {json.dumps(current)}")
    console.print(f"written: {d / 'calibration.json'}")
    return report
