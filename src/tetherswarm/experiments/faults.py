"""Faults and re-planning (paper III.C, IV.C): the ``faults`` study and the forced switch failure.

``tetherswarm experiment faults`` runs, for each fault kind, the tether strategy *with* its
remedy and *without* it on the same seeded noise (common random numbers), and reports the
success rate and the corrected motion error (eq. 17):

=================  ========================  =============================================
kind               scenario                  with / without
=================  ========================  =============================================
``obstacle``       ``corridor_wall``         re-planning on / off (unknown wall cuts the
                                             straight tether)
``sensor_loss``    ``sensor_loss``           re-planning on / off (a scheduled sensor failure
                                             plus a random failure rate)
``switch_failure`` ``switch_failure``        re-planning (landmark search) on / off (a
                                             sensor slips off the new connectivity point)
``outliers``       ``outliers``              robust (Huber) estimator / plain least squares
                                             (5 % outliers, 10 % dropout)
=================  ========================  =============================================

A run *succeeds* when it reaches its last configuration (no :class:`RunAborted`) and the
corrected error of every configuration is at most :data:`SUCCESS_ERROR` (a quarter of the
sensing range). Faults are injected by the experiment layer only: scheduled and random sensor
failures through the simulator's ``fail_member`` (in
:func:`~tetherswarm.experiments.single_run.run_scenario`), switch failures through
:class:`SwitchFailure`, which moves a sensor's *true* pose; the controller learns of them only
from its robots' reports and readings.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tetherswarm import registry
from tetherswarm.errors import TetherswarmError
from tetherswarm.experiments.injectors import SwitchFailure
from tetherswarm.experiments.monte_carlo import Prepared, Study, StudyOptions, fresh_generator
from tetherswarm.experiments.store import Row, StoredRow
from tetherswarm.experiments.studies import content_hash, paired_difference, register

__all__ = ["FAULTS", "FAULT_KINDS", "SUCCESS_ERROR", "VARIANTS", "SwitchFailure", "run_variant"]

FloatArray = NDArray[np.float64]

#: A run succeeds if every corrected error is at most this fraction of ``z_max`` [mm / mm].
SUCCESS_FRACTION = 0.25
#: ``SUCCESS_FRACTION * z_max`` for the default 200 mm range [mm].
SUCCESS_ERROR = SUCCESS_FRACTION * 200.0

#: Fault kind -> (built-in scenario, description).
FAULT_KINDS: dict[str, tuple[str, str]] = {
    "obstacle": ("corridor_wall", "unknown wall across the straight tether"),
    "sensor_loss": ("sensor_loss", "sensors fail (scheduled and at random)"),
    "switch_failure": ("switch_failure", "a sensor slips off the new connectivity point"),
    "outliers": ("outliers", "5 % outliers and 10 % dropout in the readings"),
}
#: Variant -> label: the remedy on, or off.
VARIANTS = ("with", "without")


# --- the study ---------------------------------------------------------------------------------
def _variant_kwargs(kind: str, variant: str) -> dict[str, Any]:
    """``run_scenario`` keyword arguments of a kind's variant."""
    if kind == "outliers":
        return {"replanning": True, "robust": variant == "with"}
    return {"replanning": variant == "with"}


def run_variant(setup: Any, kind: str, variant: str, rng: np.random.Generator) -> Any:
    """Run the tether strategy on ``setup`` with or without the remedy of ``kind``.

    Returns the :class:`~tetherswarm.experiments.single_run.RunResult`, or the
    :class:`~tetherswarm.errors.RunAborted` / :class:`~tetherswarm.errors.InfeasibleError`
    that stopped it.
    """
    from tetherswarm.errors import InfeasibleError, RunAborted
    from tetherswarm.experiments.single_run import run_scenario

    kw = _variant_kwargs(kind, variant)
    robust = kw.pop("robust", None)
    if robust is not None:
        controller = setup.controller
        localizer = dataclasses.replace(controller.localizer, robust=robust)
        setup = dataclasses.replace(
            setup, controller=dataclasses.replace(controller, localizer=localizer)
        )
    try:
        return run_scenario(setup, strategy="tether", rng=rng, **kw)
    except (InfeasibleError, RunAborted) as exc:
        return exc


def _count(events: Sequence[Any], kind: str, recovered: bool | None = None) -> float:
    return float(
        sum(1 for e in events if e.kind == kind and (recovered is None or e.recovered == recovered))
    )


def score_rows(label: str, result: Any, *, success_error: float) -> list[Row]:
    """Per-configuration and per-run rows of one run (or of the error that stopped it).

    Per configuration: the corrected error ``e_m`` (eq. 17). Per run: ``success`` (reached
    the last configuration with every corrected error at most ``success_error``),
    ``aborted`` (:class:`~tetherswarm.errors.RunAborted`, or no plan at all), ``e_m_mean``
    and ``e_m_last`` of the completed configurations, the faults injected and the event
    counts (re-plans, failed switches and how they were recovered).
    """
    if isinstance(result, Exception):
        partial = getattr(result, "partial", None)
        run: dict[str, float | None] = {"success": 0.0, "aborted": 1.0}
        rows = []
        if partial is not None and hasattr(partial, "configurations"):
            rows = [Row(label, c.index, {"e_m": c.e_m_final}) for c in partial.configurations]
            run["faults_injected"] = float(len(partial.faults))
            run.update(_event_metrics(partial.events))
        return [*rows, Row(label, None, run)]
    rows = [Row(label, c.index, {"e_m": c.e_m_final}) for c in result.configurations]
    errors = [c.e_m_final for c in result.configurations]
    ok = bool(errors) and max(errors) <= success_error
    run = {
        "success": float(ok),
        "aborted": 0.0,
        "e_m_mean": float(np.mean(errors)) if errors else None,
        "e_m_last": errors[-1] if errors else None,
        "faults_injected": float(len(result.faults)),
        **_event_metrics(result.events),
    }
    return [*rows, Row(label, None, run)]


def _event_metrics(events: Sequence[Any]) -> dict[str, float | None]:
    return {
        "replans": _count(events, "replan"),
        "failed_switches": _count(events, "failed_switch"),
        "switch_recovered_by_correction": _count(events, "failed_switch", True),
        "switch_recovered_by_search": _count(events, "landmark_search", True),
        "switch_failed": _count(events, "switch_failed"),
    }


def trial_faults(index: int, ss: np.random.SeedSequence, settings: Mapping[str, Any]) -> list[Row]:
    """One trial: every fault kind, with and without its remedy, on common random numbers."""
    rows: list[Row] = []
    streams = ss.spawn(len(FAULT_KINDS))
    for (kind, _), kind_ss in zip(FAULT_KINDS.items(), streams, strict=True):
        if kind not in settings["kinds"]:
            continue
        scenario = settings["scenarios"][kind]
        path_ss, noise_ss = kind_ss.spawn(2)
        setup = scenario.setup(rng=np.random.default_rng(path_ss))
        success_error = SUCCESS_FRACTION * setup.sensing.sensing_range
        for variant in VARIANTS:
            result = run_variant(setup, kind, variant, fresh_generator(noise_ss))
            rows += score_rows(f"{kind}:{variant}", result, success_error=success_error)
    return rows


def _prepare(options: StudyOptions) -> Prepared:
    from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario

    if options.scenario is not None:
        raise TetherswarmError(
            "faults runs its own scenarios (corridor_wall, sensor_loss, switch_failure, "
            "outliers); --scenario is not supported, use --set to change all of them"
        )
    if options.estimator is not None and options.estimator not in registry.names("estimator"):
        raise TetherswarmError(registry.must_be("estimator", "--estimator", options.estimator))
    overrides = tuple(options.overrides)
    if options.estimator is not None:
        overrides = (f"controller.estimator={options.estimator}", *overrides)
    scenarios = {
        kind: load_scenario(builtin_scenario_path(name), overrides)
        for kind, (name, _) in FAULT_KINDS.items()
    }
    runs = 20 if options.runs is None else int(options.runs)
    seed = 7 if options.seed is None else int(options.seed)
    content = {}
    for kind, sc in scenarios.items():
        d = sc.model_dump(mode="json")
        d.pop("runs", None)
        content[kind] = d
    kinds = list(FAULT_KINDS)
    settings = {"kinds": kinds, "success_fraction": SUCCESS_FRACTION}
    identity = {"scenario": "faults", "scenario_hash": content_hash(content), "settings": settings}
    return Prepared(runs, seed, identity, {**settings, "scenarios": scenarios})


def _extras(
    summary_rows: list[dict[str, Any]], stored: list[StoredRow], prepared: Prepared
) -> dict[str, Any]:
    """Compact comparison: per kind and variant, success rate and corrected error."""
    table: dict[str, dict[str, dict[str, Any]]] = {}
    for r in summary_rows:
        if r["configuration"] is not None or ":" not in r["strategy"]:
            continue
        kind, variant = r["strategy"].split(":", 1)
        if r["metric"] in (
            "success",
            "e_m_mean",
            "e_m_last",
            "aborted",
            "replans",
            "switch_recovered_by_correction",
            "switch_recovered_by_search",
        ):
            cell = table.setdefault(kind, {}).setdefault(variant, {})
            cell[r["metric"]] = {"mean": r["mean"], "ci99": r["ci99"], "n": r["n"]}
    for kind, cells in table.items():
        cells["paired"] = paired_comparison(stored, kind)
    return {"faults": table}


def paired_comparison(stored: Sequence[StoredRow], kind: str) -> dict[str, Any]:
    """Run-by-run comparison of the two variants of ``kind`` on the same seeded trials.

    ``success``: the trials that succeeded only with the remedy and only without it, and the
    exact (binomial) McNemar p-value of that split; ``e_m_mean``: both medians and the
    Wilcoxon signed-rank p-value of the paired differences (``with - without``), from
    :func:`~tetherswarm.experiments.studies.paired_difference`.
    """
    from scipy.stats import binomtest

    def per_trial(variant: str) -> dict[int, float]:
        return {r.trial: float(v) for r in stored
                if r.strategy == f"{kind}:{variant}" and r.configuration is None
                and (v := r.metrics.get("success")) is not None}  # fmt: skip

    with_, without = per_trial("with"), per_trial("without")
    trials = sorted(set(with_) & set(without))
    only_with = sum(1 for k in trials if with_[k] > without[k])
    only_without = sum(1 for k in trials if without[k] > with_[k])
    discordant = only_with + only_without
    p_value = binomtest(only_with, discordant).pvalue if discordant else 1.0
    success = {"n": len(trials), "only_with": only_with, "only_without": only_without,
               "mcnemar_exact_p": float(p_value)}  # fmt: skip
    error = paired_difference(list(stored), f"{kind}:with", f"{kind}:without", "e_m_mean")
    return {"success": success, "e_m_mean": error}


FAULTS = register(
    Study(
        name="faults",
        title="Faults: success rate and corrected error with and without re-planning",
        trial=trial_faults,
        prepare=_prepare,
        extras=_extras,
        module=__name__,
    )
)
