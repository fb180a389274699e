"""``tetherswarm plan``: table, plan.json, picture and the exit status of infeasible scenarios."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tetherswarm.cli import main

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "fig11.yaml"


def test_plan_writes_json_and_png_and_prints_one_row_per_tether(tmp_path: Path, capsys) -> None:
    out, png = tmp_path / "sub" / "plan.json", tmp_path / "plan.png"
    assert main(["plan", str(SCENARIO), "--out", str(out), "--plot", str(png)]) == 0
    data = json.loads(out.read_text())
    text = capsys.readouterr().out
    rows = [line for line in text.splitlines() if line.startswith("│")]
    assert len(rows) == len(data["tethers"]) == 10
    assert [r.split("│")[4].strip() for r in rows] == [
        t["connectivity_point"] for t in data["tethers"]
    ]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert data["params"]["n_sensors"] == 5


def test_set_overrides_reach_the_planner(tmp_path: Path) -> None:
    out = tmp_path / "plan.json"
    assert main(["plan", str(SCENARIO), "--set", "sensors.n_sensors=7", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["params"]["n_sensors"] == 7
    assert len(data["sensor_paths"]) == 7


def test_infeasible_scenario_exits_2_with_the_shortfall(capsys) -> None:
    assert main(["plan", str(SCENARIO), "--set", "sensors.n_sensors=4"]) == 2
    err = capsys.readouterr().err
    assert (
        err.strip()
        == "error: configuration C2: best connectivity point L0 needs 5 sensors, 4 available"
    )


@pytest.mark.parametrize("name", ["fig11"])
def test_builtin_scenario_names_resolve(name: str) -> None:
    assert main(["plan", name]) == 0
