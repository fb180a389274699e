"""The paper's studies as registered Monte Carlo studies (``tetherswarm experiment NAME``).

:data:`STUDIES` is the study registry (:mod:`tetherswarm.registry`, kind ``"study"``): name ->
:class:`~tetherswarm.experiments.monte_carlo.Study`. Another module adds a study with
:func:`register` (``Study(..., module=__name__)``); workers import ``module`` before running
its trials, so added studies run on every executor.

Studies (paper section, figure):

- ``fig8`` (V.A, Fig. 8): true motion error ``e_m1`` versus correction step at one
  configuration (step 0 = after the initial motion).
- ``fig11`` (V.B, Fig. 11): per configuration, the open-loop baseline, the tether strategy
  after its initial motion and after its corrections.
- ``fig16`` (VI.A, Fig. 16): corrected error per configuration with static versus mobile
  sensors, and the sensors each used.
- ``table1`` (VI.B, Table I, eqs. 19-20): ``p_m`` of the tether strategy (both estimators)
  and of the open-loop baseline over random PTP paths.
- ``inchworm`` (issue 21): the anchor-based strategy (both selection rules) beside open loop
  and the tether strategy on the same paths: ``p_m`` up to each configuration, the error's
  growth with distance travelled, and paired comparisons.
- ``a1-length``, ``a1-landmark``, ``a1-nodes`` (Appendix A, Fig. A1 a-c): straight tethers
  localized by both estimators, beside the Cramér-Rao bound; fitted ``delta`` rates.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from tetherswarm import registry
from tetherswarm.errors import TetherswarmError
from tetherswarm.experiments import appendix_a
from tetherswarm.experiments.monte_carlo import Prepared, Study, StudyOptions, fresh_generator
from tetherswarm.experiments.store import Row, StoredRow, canonical_json
from tetherswarm.models.motion import MotionNoise

#: Registered studies, name -> study: a view of the registry (see the module docstring).
STUDIES = registry.Entries("study")

ESTIMATORS = ("paper", "joint")


def register(study: Study) -> Study:
    """Add ``study`` to the registry (refusing a second study of the same name)."""
    registry.register("study", study.name, study)
    return study


def _estimators(options: StudyOptions, default: Sequence[str] = ESTIMATORS) -> list[str]:
    if options.estimator is None:
        return list(default)
    if options.estimator not in registry.names("estimator"):
        raise TetherswarmError(
            registry.must_be("estimator", "--estimator", options.estimator)
        )
    return [options.estimator]


def _noise_dict(noise: MotionNoise) -> dict[str, float]:
    return {f.name: float(getattr(noise, f.name)) for f in dataclasses.fields(noise)}


def content_hash(value: Any) -> str:
    """Return the SHA-256 (first 16 hex digits) of the canonical JSON of ``value``."""
    return hashlib.sha256(canonical_json(value).encode()).hexdigest()[:16]


# --- scenario studies (Figs. 8, 11, 16, Table I) ---------------------------------------------
#: Overrides a study applies before the user's: Fig. 8 corrects until n_cormax = 5 (paper V.A
#: names no e_mmax for it), so its curve has a point at every step.
STUDY_OVERRIDES: dict[str, tuple[str, ...]] = {"fig8": ("controller.max_error=0",)}


def _prepare_scenario(name: str, default_estimators: Sequence[str] | None) -> Any:
    """``prepare`` of a study on a scenario: the built-in ``name`` or the user's file.

    ``default_estimators`` None: the scenario's own estimator.
    """

    def prepare(options: StudyOptions) -> Prepared:
        from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario

        path = options.scenario if options.scenario is not None else builtin_scenario_path(name)
        scenario = load_scenario(path, (*STUDY_OVERRIDES.get(name, ()), *options.overrides))
        if options.estimator is None and default_estimators is None:
            estimators: list[str] = [str(scenario.controller.estimator)]
        else:
            estimators = _estimators(options, default_estimators or ESTIMATORS)
        runs = scenario.runs if options.runs is None else int(options.runs)
        seed = scenario.seed if options.seed is None else int(options.seed)
        content = scenario.model_dump(mode="json")
        content.pop("runs", None)  # the run count is not part of a store's identity
        noise = scenario.noise.motion.build()
        settings = {
            "estimators": estimators,
            "motion_noise": _noise_dict(noise),
            "n_robots": scenario.swarm.n_robots,
        }
        identity = {
            "scenario": scenario.name,
            "scenario_hash": content_hash(content),
            "settings": settings,
        }
        return Prepared(runs, seed, identity, {**settings, "scenario": scenario})

    return prepare


def _setup_and_noise(
    ss: np.random.SeedSequence, settings: Mapping[str, Any], random_path: bool
) -> tuple[Any, np.random.SeedSequence]:
    """Build a trial's set-up (its own random path or the scenario's) and its noise seed.

    A trial's stream splits into a path stream and a noise stream; every strategy of the
    trial runs on the same path with a generator made afresh from the same noise seed
    (common random numbers: the strategies see the same draws where they do the same thing).
    """
    path_ss, noise_ss = ss.spawn(2)
    scenario = settings["scenario"]
    setup = scenario.setup(rng=np.random.default_rng(path_ss)) if random_path else scenario.setup()
    noise = settings.get("motion_noise_override")
    if noise is not None:
        from tetherswarm.models.motion import MotionModel

        setup = dataclasses.replace(setup, motion=MotionModel(MotionNoise(**noise)))
    return setup, noise_ss


def _run(setup: Any, strategy: str, noise_ss: np.random.SeedSequence, **kw: Any) -> Any:
    """``run_scenario``, or the error that stopped it (infeasible plan, aborted run)."""
    from tetherswarm.errors import InfeasibleError, RunAborted
    from tetherswarm.experiments.single_run import run_scenario

    try:
        return run_scenario(setup, strategy=strategy, rng=fresh_generator(noise_ss), **kw)
    except (InfeasibleError, RunAborted) as exc:
        return exc


def _flag(value: bool | None) -> float | None:
    return None if value is None else float(value)


def _config_rows(label: str, result: Any, *, tether: bool) -> list[Row]:
    """Per-configuration and per-run rows of one scored run (or its failure)."""
    if isinstance(result, Exception):
        return [Row(label, None, {"failed": 1.0, "p_m": None})]
    rows = []
    for c in result.configurations:
        metrics: dict[str, float | None] = {"e_m": c.e_m_final}
        if tether:
            metrics.update(
                e_m_initial=c.e_m_initial,
                e_m_hat=c.e_m_hat_final,
                e_l=c.e_l,
                corrections=float(c.corrections),
                sensors_used=float(len(c.chain)),
                tether_connected=_flag(c.tether_connected),
                connectivity_fraction=c.connectivity_fraction,
            )
        rows.append(Row(label, c.index, metrics))
    connected = [
        c.tether_connected for c in result.configurations if c.tether_connected is not None
    ]
    run: dict[str, float | None] = {"failed": 0.0, "p_m": result.p_m}
    # Eq. (19) with one robot's errors in the numerator: the spread of these over all runs
    # and robots is what a per-robot reading of the paper's "sample std" would report.
    e_k = np.sum([np.hypot(*(c.p_GR_true - c.p_GR_des).T) for c in result.configurations], axis=0)
    pm_k = e_k / sum(c.mean_travel for c in result.configurations)
    run["p_m_robot_mean"] = float(np.mean(pm_k))
    run["p_m_robot_sq_mean"] = float(np.mean(pm_k**2))
    if tether:
        run["sensors_used"] = float(result.sensors_used)
        run["tether_connected"] = float(np.mean(connected)) if connected else None
    rows.append(Row(label, None, run))
    return rows


def _label(base: str, estimator: str, estimators: Sequence[str]) -> str:
    return base if len(estimators) == 1 else f"{base}:{estimator}"


def trial_fig8(index: int, ss: np.random.SeedSequence, settings: Mapping[str, Any]) -> list[Row]:
    """Fig. 8: true error after the initial motion (step 0) and after each correction."""
    setup, noise = _setup_and_noise(ss, settings, random_path=False)
    n_steps = 1 + setup.controller.max_corrections
    rows: list[Row] = []
    for est in settings["estimators"]:
        label = _label("tether", est, settings["estimators"])
        result = _run(setup, "tether", noise, estimator=est)
        if isinstance(result, Exception):
            rows.append(Row(label, None, {"failed": 1.0}))
            continue
        c = result.configurations[0]
        steps = list(c.e_m_steps)
        # Correction stopped early (e_m_hat <= e_mmax): the swarm stays, so its error does too.
        steps += [steps[-1]] * (n_steps - len(steps))
        metrics: dict[str, float | None] = {f"e_m_step{k}": v for k, v in enumerate(steps)}
        metrics.update(
            e_m_hat=c.e_m_hat_final,
            e_l=c.e_l,
            corrections=float(c.corrections),
            tether_connected=_flag(c.tether_connected),
        )
        rows.append(Row(label, c.index, metrics))
    return rows


def trial_fig11(index: int, ss: np.random.SeedSequence, settings: Mapping[str, Any]) -> list[Row]:
    """Fig. 11: open loop vs the tether strategy (initial and corrected) per configuration."""
    setup, noise = _setup_and_noise(ss, settings, random_path=False)
    rows = _config_rows("open_loop", _run(setup, "open-loop", noise), tether=False)
    for est in settings["estimators"]:
        label = _label("tether", est, settings["estimators"])
        rows += _config_rows(label, _run(setup, "tether", noise, estimator=est), tether=True)
    for est in settings["estimators"]:  # the anchor-based baseline (issue 21), rows added last
        label = _label("inchworm", est, settings["estimators"])
        rows += _config_rows(label, _run(setup, "inchworm", noise, estimator=est), tether=True)
    return rows


def trial_fig16(index: int, ss: np.random.SeedSequence, settings: Mapping[str, Any]) -> list[Row]:
    """Fig. 16: static (dropped) sensors vs mobile sensors per configuration."""
    setup, noise = _setup_and_noise(ss, settings, random_path=False)
    rows: list[Row] = []
    for est in settings["estimators"]:
        for strategy, base in (("static", "static"), ("tether", "tether")):
            label = _label(base, est, settings["estimators"])
            rows += _config_rows(label, _run(setup, strategy, noise, estimator=est), tether=True)
    return rows


def trial_table1(index: int, ss: np.random.SeedSequence, settings: Mapping[str, Any]) -> list[Row]:
    """Table I: ``p_m`` of open loop and of the tether strategy on one random PTP path."""
    setup, noise = _setup_and_noise(ss, settings, random_path=True)
    rows = _config_rows("open_loop", _run(setup, "open-loop", noise), tether=False)
    for est in settings["estimators"]:
        label = f"tether:{est}"
        rows += _config_rows(label, _run(setup, "tether", noise, estimator=est), tether=True)
    for est in settings["estimators"]:  # the anchor-based baseline (issue 21), rows added last
        label = f"inchworm:{est}"
        rows += _config_rows(label, _run(setup, "inchworm", noise, estimator=est), tether=True)
    return rows


#: Table I of the paper: strategy -> sample mean, sample std, 99 % CI of the mean of p_m.
PAPER_TABLE1 = {
    "closed_loop": {"mean": 0.074, "std": 0.037, "ci99": [0.070, 0.078]},
    "open_loop": {"mean": 0.659, "std": 0.436, "ci99": [0.608, 0.709]},
}


def _extras_table1(
    summary_rows: list[dict[str, Any]], stored: list[StoredRow], prepared: Prepared
) -> dict[str, Any]:
    table = {}
    for r in summary_rows:
        if r["configuration"] is None and r["metric"] == "p_m":
            table[r["strategy"]] = {
                "mean": r["mean"],
                "std": r["std"],
                "ci99": r["ci99"],
                "n": r["n"],
            }
            if not r["strategy"].startswith("inchworm"):  # the paper's Table I has no such row
                table[r["strategy"]]["paper"] = PAPER_TABLE1[
                    "open_loop" if r["strategy"] == "open_loop" else "closed_loop"
                ]
    for r in summary_rows:
        if r["configuration"] is None and r["strategy"] in table:
            if r["metric"] == "tether_connected":
                table[r["strategy"]]["tether_connected_fraction"] = r["mean"]
            if r["metric"] == "failed":
                table[r["strategy"]]["failed_runs"] = round((r["mean"] or 0.0) * r["n"])
    for name, entry in table.items():
        m1 = [x.metrics.get("p_m_robot_mean") for x in stored
              if x.strategy == name and x.configuration is None]
        m2 = [x.metrics.get("p_m_robot_sq_mean") for x in stored
              if x.strategy == name and x.configuration is None]
        pairs = [(a, b) for a, b in zip(m1, m2, strict=True) if a is not None and b is not None]
        if pairs:
            # Pooled over every (run, robot): the std of single-robot p_m values.
            n = len(pairs) * int(prepared.settings.get("n_robots", 10))
            mean = float(np.mean([a for a, _ in pairs]))
            var = float(np.mean([b for _, b in pairs])) - mean**2
            entry["per_robot"] = {"mean": mean, "std": float(np.sqrt(max(var, 0.0) * n / (n - 1)))}
    compared = [(f"inchworm:{e}", f"tether:{e}") for e in prepared.settings["estimators"]]
    compared += [(f"inchworm:{e}", "open_loop") for e in prepared.settings["estimators"]]
    return {"table1": table, "paired": [paired_difference(stored, a, b) for a, b in compared
                                        if a in table and b in table]}


def paired_difference(
    stored: list[StoredRow],
    a: str,
    b: str,
    metric: str = "p_m",
    level: float = 0.99,
    configuration: int | None = None,
) -> dict[str, Any]:
    """Paired comparison of a metric of strategies ``a`` and ``b`` on the same trials.

    Every trial runs both strategies on the same path with the same noise seed, so the
    differences ``a - b`` per trial are the paired sample: their mean, the Student-t
    ``level`` interval of it, the two-sided paired t-test p-value, the fraction of trials in
    which ``a`` was lower, both medians and the Wilcoxon signed-rank p-value. The metric is
    the per-run one (``configuration=None``) or that of one configuration.
    """
    from scipy.stats import t as student_t
    from scipy.stats import wilcoxon

    from tetherswarm.experiments.statistics import mean_ci

    def per_trial(strategy: str) -> dict[int, float]:
        return {r.trial: float(v) for r in stored
                if r.strategy == strategy and r.configuration == configuration
                and (v := r.metrics.get(metric)) is not None}  # fmt: skip

    va, vb = per_trial(a), per_trial(b)
    trials = sorted(set(va) & set(vb))
    out: dict[str, Any] = {"a": a, "b": b, "metric": metric, "n": len(trials), "level": level}
    if configuration is not None:
        out["configuration"] = configuration
    if len(trials) < 2:
        return out
    d = np.array([va[k] - vb[k] for k in trials])
    mean, std, lo, hi = mean_ci(d, level)
    out.update(mean_difference=mean, std=std, ci=[lo, hi],
               a_lower_fraction=float(np.mean(d < 0.0)),
               median_a=float(np.median([va[k] for k in trials])),
               median_b=float(np.median([vb[k] for k in trials])))  # fmt: skip
    if std is not None and std > 0.0:
        t_stat = mean / (std / np.sqrt(len(d)))
        out["p_value"] = float(2.0 * student_t.sf(abs(t_stat), len(d) - 1))
    if np.any(d != 0.0):
        # Signed-rank test: the ordering run by run, robust to a heavy tail of either.
        out["wilcoxon_p"] = float(wilcoxon(d).pvalue)
    return out


def _extras_per_configuration(
    summary_rows: list[dict[str, Any]], stored: list[StoredRow], prepared: Prepared
) -> dict[str, Any]:
    connected = {
        r["strategy"]: r["mean"]
        for r in summary_rows
        if r["configuration"] is None and r["metric"] == "tether_connected"
    }
    return {"connected_fraction": connected} if connected else {}


def _extras_fig16(
    summary_rows: list[dict[str, Any]], stored: list[StoredRow], prepared: Prepared
) -> dict[str, Any]:
    """Fig. 16's extras: the tethers connected and static against mobile, run by run.

    ``paired``: for ``p_m`` and ``e_m`` of every configuration, the paired comparison of the
    static baseline (``a``) with the mobile tether (``b``) on the same seeded runs.
    """
    configurations = sorted({r.configuration for r in stored if r.configuration is not None})
    paired = [paired_difference(stored, "static", "tether", "p_m")]
    paired += [
        paired_difference(stored, "static", "tether", "e_m", configuration=i)
        for i in configurations
    ]
    return {**_extras_per_configuration(summary_rows, stored, prepared), "paired": paired}


FIG8 = register(
    Study(
        name="fig8",
        title="Fig. 8: motion error versus corrective step at one configuration",
        trial=trial_fig8,
        prepare=_prepare_scenario("fig8", None),
        extras=_extras_per_configuration,
    )
)
FIG11 = register(
    Study(
        name="fig11",
        title="Fig. 11: motion error along the PTP path (open loop, initial, corrected)",
        trial=trial_fig11,
        prepare=_prepare_scenario("fig11", None),
        extras=_extras_per_configuration,
    )
)
FIG16 = register(
    Study(
        name="fig16",
        title="Fig. 16: motion error along the PTP path, static versus mobile sensors",
        trial=trial_fig16,
        prepare=_prepare_scenario("fig16", None),
        extras=_extras_fig16,
    )
)
TABLE1 = register(
    Study(
        name="table1",
        title="Table I: swarm-motion performance p_m, closed loop vs open loop",
        trial=trial_table1,
        prepare=_prepare_scenario("table1", ESTIMATORS),
        extras=_extras_table1,
    )
)


# --- the anchor-based baseline (issue 21) ------------------------------------------------------
#: Strategies of the ``inchworm`` study: label -> (strategy, ``controller.inchworm`` fields
#: replaced for this row). ``inchworm_variance``: the first version of the criterion.
INCHWORM_ROWS: dict[str, tuple[str, dict[str, str]]] = {
    "open_loop": ("open-loop", {}),
    "tether": ("tether", {}),
    "inchworm": ("inchworm", {"selection": "optimal"}),
    "inchworm_alternate": ("inchworm", {"selection": "alternate"}),
    "inchworm_variance": ("inchworm", {"selection": "optimal", "criterion": "variance"}),
}


def _growth_rows(label: str, result: Any) -> list[Row]:
    """Return per-configuration and per-run rows of growth with distance.

    Per configuration ``e_m``, the travel so far (eq. 20 summed) and ``p_m`` up to ``C_i``;
    per run ``p_m`` and the least-squares slope of ``e_m`` against the travel [mm per mm].
    """
    if isinstance(result, Exception):
        return [Row(label, None, {"failed": 1.0, "p_m": None, "slope": None})]
    rows = []
    e_sum = travel = 0.0
    xs, ys = [], []
    for c in result.configurations:
        e_sum += c.e_m_final
        travel += c.mean_travel
        xs.append(travel)
        ys.append(c.e_m_final)
        rows.append(Row(label, c.index, {"e_m": c.e_m_final, "travel": travel,
                                         "p_m_upto": e_sum / travel if travel > 0 else None}))
    slope = float(np.polyfit(xs, ys, 1)[0]) if len(xs) >= 2 else None
    rows.append(Row(label, None, {"failed": 0.0, "p_m": result.p_m, "slope": slope}))
    return rows


def trial_inchworm(
    index: int, ss: np.random.SeedSequence, settings: Mapping[str, Any]
) -> list[Row]:
    """Run the three strategies on one path (random if the scenario draws them)."""
    random_path = settings["scenario"].path.generator is not None
    setup, noise = _setup_and_noise(ss, settings, random_path=random_path)
    est = settings["estimators"][0]
    rows: list[Row] = []
    for label, (strategy, fields) in INCHWORM_ROWS.items():
        kw: dict[str, Any] = {} if strategy == "open-loop" else {"estimator": est}
        if strategy == "inchworm":  # the scenario's settings, with this row's rule
            kw["inchworm"] = dataclasses.replace(setup.inchworm, **fields)
        rows += _growth_rows(label, _run(setup, strategy, noise, **kw))
    return rows


def _extras_inchworm(
    summary_rows: list[dict[str, Any]], stored: list[StoredRow], prepared: Prepared
) -> dict[str, Any]:
    from tetherswarm.experiments.statistics import mean_ci

    slopes = {}
    for label in INCHWORM_ROWS:
        v = [float(x) for r in stored if r.strategy == label and r.configuration is None
             and (x := r.metrics.get("slope")) is not None]  # fmt: skip
        if len(v) >= 2:
            mean, std, lo, hi = mean_ci(v)
            slopes[label] = {"mean": mean, "std": std, "ci99": [lo, hi], "n": len(v),
                             "unit": "mm of e_m per mm travelled"}  # fmt: skip
    pairs = [("inchworm", "inchworm_alternate"), ("inchworm", "tether"),
             ("inchworm", "open_loop"), ("inchworm_alternate", "tether"),
             ("inchworm", "inchworm_variance"),
             ("inchworm_variance", "inchworm_alternate")]  # fmt: skip
    return {
        "slope": slopes,
        "paired": [paired_difference(stored, a, b) for a, b in pairs]
        + [paired_difference(stored, "inchworm", "inchworm_alternate", "slope")],
    }


INCHWORM = register(
    Study(
        name="inchworm",
        title="The anchor-based (inchworm) strategy beside open loop and the tether strategy",
        trial=trial_inchworm,
        prepare=_prepare_scenario("table1", None),
        extras=_extras_inchworm,
    )
)


# --- Appendix A ------------------------------------------------------------------------------
def _prepare_a1(kind: str) -> Any:
    def prepare(options: StudyOptions) -> Prepared:
        if options.scenario is not None or options.overrides:
            raise TetherswarmError(
                f"a1-{kind} takes no scenario: it simulates straight tethers directly"
            )
        settings: dict[str, Any] = {
            "length": 500.0,
            "estimators": _estimators(options),
            "motion_noise": _noise_dict(MotionNoise()),
        }
        if kind == "nodes":
            settings["node_counts"] = list(range(3, 11))
        else:
            settings["n_nodes"] = 5
        runs = 1000 if options.runs is None else int(options.runs)
        seed = 0 if options.seed is None else int(options.seed)
        identity = {"scenario": None, "scenario_hash": None, "settings": settings}
        return Prepared(runs, seed, identity, dict(settings))

    return prepare


def _rms(stored: list[StoredRow], strategy: str, configuration: Any, key: str) -> float | None:
    vals = [
        float(r.metrics[key] or 0.0)
        for r in stored
        if r.strategy == strategy and r.configuration == configuration and r.metrics.get(key)
        is not None
    ]
    return float(np.sqrt(np.mean(vals))) if vals else None


def _rms_rows(stored: list[StoredRow], metric_sq: str, name: str) -> list[dict[str, Any]]:
    """RMS of a squared metric per strategy and configuration (CRLB comparisons)."""
    seen: dict[tuple[str, Any], None] = {}
    for r in stored:
        if metric_sq in r.metrics:
            seen.setdefault((r.strategy, r.configuration))
    return [
        {"strategy": s, "configuration": c, "metric": name, "value": _rms(stored, s, c, metric_sq)}
        for s, c in seen
    ]


def _delta_fits(
    summary_rows: list[dict[str, Any]], estimators: Sequence[str], labels: Sequence[str]
) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for est in (*estimators, "crlb"):
        fits = {}
        for label in labels:
            strategy = f"{est}:{label}" if label else est
            metric = "crlb" if est == "crlb" else "e_l"
            pts = [
                (r["configuration"], r["mean"])
                for r in summary_rows
                if r["strategy"] == strategy and r["metric"] == metric and r["mean"] is not None
            ]
            dist = {
                r["configuration"]: r["mean"]
                for r in summary_rows
                if r["strategy"] == strategy and r["metric"] == "distance"
            }
            if pts and dist:
                fits[label or "L0"] = appendix_a.fit_delta(
                    [dist[c] for c, _ in pts], [e for _, e in pts]
                )
        out[est] = fits
    return out


def _extras_a1_length(
    summary_rows: list[dict[str, Any]], stored: list[StoredRow], prepared: Prepared
) -> dict[str, Any]:
    estimators = prepared.settings["estimators"]
    fits = _delta_fits(summary_rows, estimators, [""])
    return {
        "rms": _rms_rows(stored, "e_l_sq", "e_l_rms") + _rms_rows(stored, "crlb_sq", "crlb_rms"),
        "delta": fits,
        "delta_overrides": [["L0", fits[estimators[0]]["L0"]]] if fits[estimators[0]] else [],
    }


def _extras_a1_landmark(
    summary_rows: list[dict[str, Any]], stored: list[StoredRow], prepared: Prepared
) -> dict[str, Any]:
    estimators = prepared.settings["estimators"]
    labels = [label for label, _ in appendix_a.LANDMARK_SETS]
    fits = _delta_fits(summary_rows, estimators, labels)
    primary = fits[estimators[0]]
    return {
        "rms": _rms_rows(stored, "e_l_sq", "e_l_rms") + _rms_rows(stored, "crlb_sq", "crlb_rms"),
        "delta": fits,
        # PlannerParams(delta_overrides=...) for a world whose landmark Lk has variance_scale k
        # (the ids of Fig. A1(b)); by_variance_scale gives the same rates for other worlds.
        "delta_overrides": [[label, primary[label]] for label in labels if label in primary],
        "delta_by_variance_scale": {
            "home_base": primary.get("L0"),
            **{
                f"{scale:g}": primary.get(label)
                for label, scale in appendix_a.LANDMARK_SETS
                if scale is not None
            },
        },
        "delta_estimator": estimators[0],
    }


def _extras_a1_nodes(
    summary_rows: list[dict[str, Any]], stored: list[StoredRow], prepared: Prepared
) -> dict[str, Any]:
    rms = _rms_rows(stored, "e_l_tip_sq", "e_l_tip_rms") + _rms_rows(stored, "crlb_sq", "crlb_rms")
    slopes = {}
    for est in prepared.settings["estimators"]:
        pts = [
            (r["configuration"], r["mean"])
            for r in summary_rows
            if r["strategy"] == est and r["metric"] == "e_l_tip" and r["mean"] is not None
        ]
        if len(pts) >= 2:
            x, y = np.array(pts, dtype=float).T
            slopes[est] = float(np.polyfit(x, y, 1)[0])
    return {"rms": rms, "tip_error_slope_per_node": slopes}


A1_LENGTH = register(
    Study(
        name="a1-length",
        title="Fig. A1(a): localization error along a 500 mm, 5-node tether to the home base",
        trial=appendix_a.trial_a1_length,
        prepare=_prepare_a1("length"),
        extras=_extras_a1_length,
    )
)
A1_LANDMARK = register(
    Study(
        name="a1-landmark",
        title="Fig. A1(b): tether to the home base vs landmarks of variance 1x, 2x, 3x",
        trial=appendix_a.trial_a1_landmark,
        prepare=_prepare_a1("landmark"),
        extras=_extras_a1_landmark,
    )
)
A1_NODES = register(
    Study(
        name="a1-nodes",
        title="Fig. A1(c): tip-sensor error of a 500 mm tether vs number of nodes",
        trial=appendix_a.trial_a1_nodes,
        prepare=_prepare_a1("nodes"),
        extras=_extras_a1_nodes,
    )
)



