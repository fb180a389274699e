"""The ``generalization`` study: tether, open loop and inchworm on generated worlds.

``tetherswarm experiment generalization --runs N --seed S`` runs, for ``k = 0 .. N - 1``,
world ``k`` of seed ``S`` (:func:`~tetherswarm.experiments.worlds.generate_world`, drawn from
the first child of trial ``k``'s stream) with each strategy of :data:`STRATEGIES` on the
second child (common random numbers: they see the same noise where they do the same thing).
``--export-world K`` writes world ``K`` as a scenario file instead, for ``tetherswarm run``.

Rows of a trial:

- ``world`` (per run): ``refused`` (1 when the planner refuses the world at every budget up
  to :attr:`~tetherswarm.experiments.worlds.WorldRanges.max_sensors`), ``n_min``,
  ``n_sensors``, ``n_obstacles``, ``n_unknown``, ``n_landmarks``, ``n_robots``,
  ``n_configurations``, ``reach``;
- ``tether``, ``open_loop`` and ``inchworm`` (not for a refused world), per configuration ``e_m``,
  ``contacts_known``, ``contacts_unknown`` and for the tether ``tether_connected``; per run
  ``failed`` (the run aborted), ``p_m``, ``contacts_known``, ``contacts_unknown``,
  ``no_known_contact`` (1 when no member touched a known obstacle) and for the tether
  ``tether_connected`` (fraction of configurations) and ``all_connected``, and its integrity
  scores (:func:`~tetherswarm.experiments.single_run.integrity_scores`): ``silent_failures``,
  ``false_alarms`` and ``false_alarm_rate`` (per configuration), ``coverage``,
  ``sharpness``, ``clean`` (1 when no integrity event was raised) and ``unresolved``; the
  inchworm has the integrity scores too (it localizes), and no tether;
- ``A_vs_B`` for the pairs of :data:`PAIRS` (per run, both completed): ``ratio`` of their
  ``p_m``, ``within_0_2`` (ratio <= 0.2) and ``below`` (ratio < 1).

``summary.json`` adds ``generalization``: the refusal rate and each refused world's reason,
per strategy the fraction of runs without contact with a known obstacle (and the integrity
means where they apply), and the paired comparisons of ``p_m`` (paired t and Wilcoxon, 99 %).

The strategies are part of a store's identity (its ``scenario`` names them): a store made
before the inchworm rows (``scenario = "generated worlds"``) is refused with a message
naming both, not resumed with trials that lack them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tetherswarm.control.log import INTEGRITY_EVENTS
from tetherswarm.errors import TetherswarmError
from tetherswarm.experiments.monte_carlo import Prepared, Study, StudyOptions, fresh_generator
from tetherswarm.experiments.store import Row, StoredRow
from tetherswarm.experiments.studies import STUDIES, content_hash, paired_difference, register
from tetherswarm.experiments.worlds import (
    DEFAULT_SEED,
    GeneratedWorld,
    WorldRanges,
    generate_world,
    world_yaml,
)

#: Worlds of a study run unless ``--runs`` says otherwise.
DEFAULT_RUNS = 200
#: Strategies of the study, by their names in the strategy registry (``run_scenario``
#: dispatches on them); a strategy's rows are labelled with its name, ``-`` written ``_``
#: (:func:`label`).
STRATEGIES = ("tether", "open-loop", "inchworm")
#: Per-run comparisons ``A_vs_B`` (row labels): the ratio of their ``p_m``.
PAIRS = (("tether", "open_loop"), ("inchworm", "open_loop"), ("inchworm", "tether"))
#: A store's ``scenario`` identity: the worlds and the strategies run on them.
SCENARIO = "generated worlds; strategies " + ", ".join(STRATEGIES)


def label(strategy: str) -> str:
    """Row label of a strategy.

    >>> label("open-loop")
    'open_loop'
    """
    return strategy.replace("-", "_")


def _world_row(world: GeneratedWorld) -> Row:
    data = world.data
    return Row(
        "world",
        None,
        {
            "refused": float(world.refused is not None),
            "n_min": None if world.n_min is None else float(world.n_min),
            "n_sensors": float(data["sensors"]["n_sensors"]),
            "n_obstacles": float(len(data["world"]["obstacles"])),
            "n_unknown": float(world.n_unknown),
            "n_landmarks": float(len(data["world"]["landmarks"])),
            "n_robots": float(data["swarm"]["n_robots"]),
            "n_configurations": float(len(data["path"]["configurations"]) - 1),
            "reach": float(
                max(np.hypot(*c["centroid"]) for c in data["path"]["configurations"])
            ),
        },
    )


def _strategy_rows(label: str, result: Any, *, tether: bool) -> list[Row]:
    """Per-configuration and per-run rows of one run (or of the error that stopped it)."""
    failed = isinstance(result, Exception)
    scored = getattr(result, "partial", None) if failed else result
    rows: list[Row] = []
    configurations = getattr(scored, "configurations", ())
    for c in configurations:
        metrics: dict[str, float | None] = {
            "e_m": c.e_m_final,
            "contacts_known": float(c.contacts_known),
            "contacts_unknown": float(c.contacts_unknown),
        }
        if tether:
            flag = c.tether_connected
            metrics["tether_connected"] = None if flag is None else float(flag)
        rows.append(Row(label, c.index, metrics))
    run: dict[str, float | None] = {"failed": float(failed)}
    if scored is not None and hasattr(scored, "contacts_known"):
        run["p_m"] = None if failed else float(scored.p_m)
        run["contacts_known"] = float(scored.contacts_known)
        run["contacts_unknown"] = float(scored.contacts_unknown)
        run["no_known_contact"] = float(scored.contacts_known == 0)
    else:  # no plan at all
        run.update(p_m=None, contacts_known=None, contacts_unknown=None, no_known_contact=None)
    scoring = getattr(scored, "scoring", None) or {}
    if scoring:
        n_conf = max(len(configurations), 1)
        run["silent_failures"] = float(scoring["silent_failures"])
        run["false_alarms"] = float(scoring["false_alarms"])
        run["false_alarm_rate"] = float(scoring["false_alarms"]) / n_conf
        run["coverage"] = scoring["coverage"]
        run["sharpness"] = scoring["sharpness"]
        events = getattr(scored, "events", ())
        run["clean"] = float(not any(e.kind in INTEGRITY_EVENTS for e in events))
        run["unresolved"] = float(len(getattr(scored, "unresolved", ())))
    if tether:
        flags = [c.tether_connected for c in configurations if c.tether_connected is not None]
        run["tether_connected"] = float(np.mean(flags)) if flags else None
        complete = not failed and len(flags) == len(configurations) > 0
        run["all_connected"] = float(complete and all(flags))
    rows.append(Row(label, None, run))
    return rows


def world_scenario(world: GeneratedWorld, overrides: tuple[str, ...] = ()) -> Any:
    """Return the world's scenario with the study's ``--set`` overrides applied."""
    from tetherswarm.experiments.scenario import scenario_from_data

    return scenario_from_data(
        world.data, source=f"generated world {world.index}", overrides=overrides
    )


def trial_generalization(
    index: int, ss: np.random.SeedSequence, settings: Mapping[str, Any]
) -> list[Row]:
    """World ``index``: its description, then tether and open loop on common noise."""
    from tetherswarm.errors import InfeasibleError, RunAborted
    from tetherswarm.experiments.single_run import run_scenario

    _, noise_ss = ss.spawn(2)  # the first child is the world's (world_seed_sequence)
    world = generate_world(index, seed=int(settings["seed"]), ranges=settings["ranges"])
    rows = [_world_row(world)]
    if world.refused is not None:
        return rows
    setup = world_scenario(world, tuple(settings["overrides"])).setup()
    p_m: dict[str, float] = {}
    for strategy in STRATEGIES:
        try:
            result: Any = run_scenario(setup, strategy=strategy, rng=fresh_generator(noise_ss))
            p_m[label(strategy)] = float(result.p_m)
        except (InfeasibleError, RunAborted) as exc:
            result = exc
        rows += _strategy_rows(label(strategy), result, tether=strategy == "tether")
    for a, b in PAIRS:
        if a in p_m and b in p_m and p_m[b] > 0.0:
            ratio = p_m[a] / p_m[b]
            rows.append(Row(f"{a}_vs_{b}", None, {
                "ratio": ratio, "within_0_2": float(ratio <= 0.2), "below": float(ratio < 1.0),
            }))  # fmt: skip
    return rows


def _prepare(options: StudyOptions) -> Prepared:
    if options.scenario is not None:
        raise TetherswarmError(
            "generalization generates its own worlds; --scenario is not supported (use --set "
            "to change all of them, or --export-world K to get one as a scenario file)"
        )
    overrides = tuple(options.overrides)
    if options.estimator is not None:
        if options.estimator not in ("paper", "joint"):
            raise TetherswarmError(
                f"--estimator: must be paper or joint, got {options.estimator!r}"
            )
        overrides = (f"controller.estimator={options.estimator}", *overrides)
    ranges = WorldRanges()
    runs = DEFAULT_RUNS if options.runs is None else int(options.runs)
    seed = DEFAULT_SEED if options.seed is None else int(options.seed)
    settings = {"ranges": dataclasses.asdict(ranges), "overrides": list(overrides)}
    identity = {
        "scenario": SCENARIO,
        "scenario_hash": content_hash(settings),
        "settings": settings,
    }
    return Prepared(runs, seed, identity, {"ranges": ranges, "overrides": list(overrides)})


def _mean(stored: list[StoredRow], strategy: str, metric: str) -> tuple[float | None, int]:
    vals = [
        float(v)
        for r in stored
        if r.strategy == strategy and r.configuration is None
        for v in [r.metrics.get(metric)]
        if v is not None
    ]
    return (float(np.mean(vals)) if vals else None), len(vals)


def _extras(
    summary_rows: list[dict[str, Any]], stored: list[StoredRow], prepared: Prepared
) -> dict[str, Any]:
    """Refusal rate with the reasons, per strategy the contact-free fraction, paired tests."""
    refused_trials = sorted(
        r.trial for r in stored if r.strategy == "world" and r.metrics.get("refused") == 1.0
    )
    worlds = len({r.trial for r in stored if r.strategy == "world"})
    refusals = []
    for k in refused_trials:
        world = generate_world(k, seed=prepared.seed, ranges=prepared.settings["ranges"])
        refusals.append({"world": k, "reason": world.refused})
    out: dict[str, Any] = {
        "worlds": worlds,
        "refused": len(refused_trials),
        "refusal_rate": len(refused_trials) / worlds if worlds else None,
        "refusals": refusals,
    }
    for name in map(label, STRATEGIES):
        free, n = _mean(stored, name, "no_known_contact")
        entry: dict[str, Any] = {"runs": n, "no_known_contact_fraction": free}
        entry["failed_fraction"], _ = _mean(stored, name, "failed")
        entry["contacts_known_mean"], _ = _mean(stored, name, "contacts_known")
        entry["contacts_unknown_mean"], _ = _mean(stored, name, "contacts_unknown")
        if name == "tether":
            entry["all_connected_fraction"], _ = _mean(stored, name, "all_connected")
            entry["connected_fraction"], _ = _mean(stored, name, "tether_connected")
        silent = [v for r in stored if r.strategy == name and r.configuration is None
                  and (v := r.metrics.get("silent_failures")) is not None]  # fmt: skip
        if silent:  # the strategies that localize
            entry["silent_failures_total"] = float(sum(silent))
            for metric in ("false_alarm_rate", "coverage", "sharpness", "clean", "unresolved"):
                entry[f"{metric}_mean"], _ = _mean(stored, name, metric)
        out[name] = entry
    for a, b in PAIRS:
        for metric in ("within_0_2", "below"):
            out[f"{a}_vs_{b}_{metric}_fraction"], _ = _mean(stored, f"{a}_vs_{b}", metric)
    out["paired"] = [paired_difference(stored, a, b) for a, b in PAIRS]
    return {"generalization": out}


def export_world(options: StudyOptions, index: int, out: str | Path) -> Path:
    """Write world ``index`` of the study's seed as a scenario file into ``out``; its path.

    The study's ``--set`` overrides are not applied: the file is the world as generated.
    """
    if index < 0:
        raise TetherswarmError(f"--export-world: must be >= 0, got {index}")
    prepared = _prepare(options)
    world = generate_world(index, seed=prepared.seed, ranges=prepared.settings["ranges"])
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    path = d / f"{world.data['name']}.yaml"
    path.write_text(world_yaml(world))
    return path


if "generalization" not in STUDIES:
    register(
        Study(
            name="generalization",
            title="Generalization: tether, open loop and inchworm on generated obstacle worlds",
            trial=trial_generalization,
            prepare=_prepare,
            extras=_extras,
            module=__name__,
        )
    )
