"""``tetherswarm run`` and ``tetherswarm demo``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from PIL import Image

from tetherswarm.cli import main

KEYS = {"strategy", "seed", "p_m", "configurations", "events", "plan"}
PER_CONFIGURATION = {"index", "connectivity_point", "e_m_initial", "e_m_final", "e_m_hat_final",
                     "e_l", "corrections", "connectivity_fraction"}  # fmt: skip


def test_run_writes_result_json_and_the_final_picture(tmp_path: Path, capsys) -> None:
    out = tmp_path / "r"
    assert main(["run", "fig8", "--seed", "3", "--out", str(out)]) == 0
    result = json.loads((out / "result.json").read_text())
    assert KEYS <= set(result)
    assert result["strategy"] == "tether" and result["seed"] == 3
    assert [c["index"] for c in result["configurations"]] == [1]
    assert PER_CONFIGURATION <= set(result["configurations"][0])
    assert Image.open(out / "final.png").size[0] > 100
    assert not (out / "run.gif").exists()
    printed = capsys.readouterr().out
    assert "C1" in printed and "p_m" in printed


def test_run_baseline_with_options_and_animation(tmp_path: Path) -> None:
    out = tmp_path / "s"
    code = main([
        "run", "fig8", "--strategy", "static", "--estimator", "joint", "--seed", "1",
        "--out", str(out), "--animate", "--set", "controller.max_corrections=1",
    ])  # fmt: skip
    assert code == 0
    result = json.loads((out / "result.json").read_text())
    assert result["strategy"] == "static" and result["estimator"] == "joint"
    assert all(c["corrections"] <= 1 for c in result["configurations"])
    gif = Image.open(out / "run.gif")
    assert gif.n_frames > 5


def test_run_is_reproducible(tmp_path: Path) -> None:
    dicts = []
    for k in range(2):
        out = tmp_path / f"d{k}"
        assert main(["run", "fig8", "--strategy", "open-loop", "--seed", "9",
                     "--out", str(out)]) == 0  # fmt: skip
        d = json.loads((out / "result.json").read_text())
        d.pop("timings")
        dicts.append(d)
    assert dicts[0] == dicts[1]


def test_run_bad_file_exits_2_with_the_message(tmp_path: Path, capsys) -> None:
    missing = tmp_path / "nope.yaml"
    assert main(["run", str(missing), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "nope.yaml" in err and "no such file" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("world: {bounds: [0, 0, 1, 1]}\nswarm: {n_robots: 0}\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "y")]) == 2
    assert "n_robots" in capsys.readouterr().err


def test_run_infeasible_plan_exits_2(tmp_path: Path, capsys) -> None:
    code = main(["run", "fig11", "--set", "sensors.n_sensors=1", "--out", str(tmp_path / "z")])
    assert code == 2
    assert "error:" in capsys.readouterr().err
    assert not (tmp_path / "z" / "result.json").exists()


@pytest.mark.slow
def test_demo_writes_its_files(tmp_path: Path, capsys) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--seed", "2"]) == 0
    for name in ("plan.png", "errors.png", "run.gif", "final-tether.png", "final-static.png",
                 "final-open-loop.png"):  # fmt: skip
        assert (out / name).stat().st_size > 1000, name
    results = {s: json.loads((out / f"result-{s}.json").read_text())
               for s in ("tether", "open-loop", "static")}  # fmt: skip
    assert {r["seed"] for r in results.values()} == {2}
    # The comparison the demo shows: the tether strategy beats open loop.
    assert results["tether"]["p_m"] < results["open-loop"]["p_m"]
    printed = capsys.readouterr().out
    assert "tether" in printed and "open-loop" in printed and "static" in printed


def test_demo_table_headers_keep_their_units() -> None:
    from rich.console import Console

    from tetherswarm.cli.demo import comparison_table

    console = Console(width=200, record=True)
    console.print(comparison_table({}))
    text = console.export_text()
    assert "mean e_m [mm]" in text and "last e_m [mm]" in text
