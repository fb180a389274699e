"""The faults study's paired comparison, checked against counts and p-values made here."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest

from tetherswarm.experiments.faults import paired_comparison
from tetherswarm.experiments.store import StoredRow


def _rows(success_with, success_without, error_with, error_without):
    rows = []
    for k, (sw, so, ew, eo) in enumerate(
        zip(success_with, success_without, error_with, error_without, strict=True)
    ):
        rows.append(StoredRow(k, "obstacle:with", None, {"success": sw, "e_m_mean": ew}))
        rows.append(StoredRow(k, "obstacle:without", None, {"success": so, "e_m_mean": eo}))
        rows.append(StoredRow(k, "outliers:with", None, {"success": 1.0, "e_m_mean": 0.0}))
    return rows


def _mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar test: twice the smaller binomial(b + c, 1/2) tail, at most 1."""
    n = b + c
    tail = sum(comb(n, i) for i in range(min(b, c) + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def test_success_split_and_exact_mcnemar_p() -> None:
    rng = np.random.default_rng(5)
    sw = (rng.random(60) < 0.9).astype(float)
    so = (rng.random(60) < 0.6).astype(float)
    e = rng.gamma(2.0, 3.0, size=(2, 60))
    out = paired_comparison(_rows(sw, so, e[0], e[1]), "obstacle")
    b = int(np.sum((sw == 1) & (so == 0)))
    c = int(np.sum((sw == 0) & (so == 1)))
    assert (out["success"]["n"], out["success"]["only_with"], out["success"]["only_without"]) == (
        60, b, c,
    )
    assert out["success"]["mcnemar_exact_p"] == pytest.approx(_mcnemar_exact(b, c), rel=1e-9)


def test_error_comparison_is_paired_by_trial() -> None:
    rng = np.random.default_rng(6)
    without = rng.gamma(2.0, 5.0, size=40)
    with_ = without - 1.0  # every trial 1 mm better with the remedy
    out = paired_comparison(_rows([1.0] * 40, [1.0] * 40, with_, without), "obstacle")
    err = out["e_m_mean"]
    assert err["n"] == 40 and err["a_lower_fraction"] == 1.0
    assert err["mean_difference"] == pytest.approx(-1.0)
    assert err["median_a"] == pytest.approx(float(np.median(with_)))
    assert err["wilcoxon_p"] < 1e-6
    assert out["success"]["only_with"] == out["success"]["only_without"] == 0
    assert out["success"]["mcnemar_exact_p"] == 1.0
