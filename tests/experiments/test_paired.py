"""``paired_difference`` pairs runs by trial, per run or per configuration."""

from __future__ import annotations

import numpy as np
import pytest

from tetherswarm.experiments.store import StoredRow
from tetherswarm.experiments.studies import paired_difference


def test_a_configuration_is_paired_alone() -> None:
    rng = np.random.default_rng(3)
    rows = []
    for k in range(30):
        base = rng.gamma(2.0, 2.0)
        rows += [StoredRow(k, "static", None, {"p_m": base + 5.0}),
                 StoredRow(k, "tether", None, {"p_m": base}),
                 StoredRow(k, "static", 1, {"e_m": base}),
                 StoredRow(k, "tether", 1, {"e_m": base + 2.0}),
                 StoredRow(k, "static", 2, {"e_m": base - 3.0}),
                 StoredRow(k, "tether", 2, {"e_m": base})]  # fmt: skip
    run = paired_difference(rows, "static", "tether", "p_m")
    c1 = paired_difference(rows, "static", "tether", "e_m", configuration=1)
    c2 = paired_difference(rows, "static", "tether", "e_m", configuration=2)
    assert "configuration" not in run and (c1["configuration"], c2["configuration"]) == (1, 2)
    assert run["mean_difference"] == pytest.approx(5.0)
    assert c1["mean_difference"] == pytest.approx(-2.0) and c1["a_lower_fraction"] == 1.0
    assert c2["mean_difference"] == pytest.approx(-3.0) and c2["n"] == 30
    assert paired_difference(rows, "static", "tether", "e_m")["n"] == 0  # no per-run e_m
