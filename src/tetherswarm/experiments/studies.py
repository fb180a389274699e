"""The paper's studies as registered Monte Carlo studies (``tetherswarm experiment NAME``).

:data:`STUDIES` maps a study name to its :class:`~tetherswarm.experiments.monte_carlo.Study`.
Another module adds a study by importing this one and assigning
``STUDIES[name] = Study(..., module=__name__)``; workers import ``module`` before running its
trials, so added studies run on every executor.

Studies (paper section, figure):

- ``fig8`` (V.A, Fig. 8): true motion error ``e_m1`` versus correction step at one
  configuration (step 0 = after the initial motion).
- ``fig11`` (V.B, Fig. 11): per configuration, the open-loop baseline, the tether strategy
  after its initial motion and after its corrections.
- ``fig16`` (VI.A, Fig. 16): corrected error per configuration with static versus mobile
  sensors, and the sensors each used.
- ``table1`` (VI.B, Table I, eqs. 19-20): ``p_m`` of the tether strategy (both estimators)
  and of the open-loop baseline over random PTP paths.
- ``a1-length``, ``a1-landmark``, ``a1-nodes`` (Appendix A, Fig. A1 a-c): straight tethers
  localized by both estimators, beside the Cramér-Rao bound; fitted ``delta`` rates.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Sequence
from typing import Any

import numpy as np

from tetherswarm.errors import TetherswarmError
from tetherswarm.experiments import appendix_a
from tetherswarm.experiments.monte_carlo import Prepared, Study, StudyOptions
from tetherswarm.experiments.store import StoredRow, canonical_json
from tetherswarm.models.motion import MotionNoise

#: Registered studies, name -> study. Other modules may add to it (see the module docstring).
STUDIES: dict[str, Study] = {}

ESTIMATORS = ("paper", "joint")


def register(study: Study) -> Study:
    """Add ``study`` to :data:`STUDIES` (refusing a second study of the same name)."""
    if study.name in STUDIES and STUDIES[study.name] is not study:
        raise ValueError(f"a study named {study.name!r} is already registered")
    STUDIES[study.name] = study
    return study


def _estimators(options: StudyOptions, default: Sequence[str] = ESTIMATORS) -> list[str]:
    if options.estimator is None:
        return list(default)
    if options.estimator not in ESTIMATORS:
        raise TetherswarmError(
            f"--estimator: must be one of {', '.join(ESTIMATORS)}, got {options.estimator!r}"
        )
    return [options.estimator]


def _noise_dict(noise: MotionNoise) -> dict[str, float]:
    return {f.name: float(getattr(noise, f.name)) for f in dataclasses.fields(noise)}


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
        r.metrics[key]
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
                str(scale): primary.get(label)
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


register(
    Study(
        name="a1-length",
        title="Fig. A1(a): localization error along a 500 mm, 5-node tether to the home base",
        trial=appendix_a.trial_a1_length,
        prepare=_prepare_a1("length"),
        extras=_extras_a1_length,
    )
)
register(
    Study(
        name="a1-landmark",
        title="Fig. A1(b): tether to the home base vs landmarks of variance 1x, 2x, 3x",
        trial=appendix_a.trial_a1_landmark,
        prepare=_prepare_a1("landmark"),
        extras=_extras_a1_landmark,
    )
)
register(
    Study(
        name="a1-nodes",
        title="Fig. A1(c): tip-sensor error of a 500 mm tether vs number of nodes",
        trial=appendix_a.trial_a1_nodes,
        prepare=_prepare_a1("nodes"),
        extras=_extras_a1_nodes,
    )
)


def content_hash(value: Any) -> str:
    """SHA-256 (first 16 hex digits) of the canonical JSON of ``value``."""
    return hashlib.sha256(canonical_json(value).encode()).hexdigest()[:16]

