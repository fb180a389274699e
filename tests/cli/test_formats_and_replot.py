"""The tool reads what it writes: result.json and sidecars, plot, run --plan, output folders."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tetherswarm.cli import main
from tetherswarm.experiments.result_files import FORMAT, read_result
from tetherswarm.plotting.run import animation_frames, plot_errors, plot_final


def _same_lines(a, b) -> bool:
    return [x.get_label() for x in a.lines] == [y.get_label() for y in b.lines] and all(
        np.array_equal(x.get_xydata(), y.get_xydata(), equal_nan=True)
        for x, y in zip(a.lines, b.lines, strict=True)
    )


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    # What `run --animate` writes, less the GIF (slow to encode; test_run_demo covers it).
    from tetherswarm.experiments.result_files import write_result
    from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
    from tetherswarm.experiments.single_run import run_scenario

    out = tmp_path_factory.mktemp("run") / "r"
    setup = load_scenario(builtin_scenario_path("fig8")).setup()
    write_result(run_scenario(setup, seed=4, record_frames=True), out / "result.json")
    return out


def test_plot_redraws_the_same_data_run_plotted(saved: Path, capsys) -> None:
    from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
    from tetherswarm.experiments.single_run import run_scenario

    # The same run again in memory (runs are reproducible), against what the files hold.
    setup = load_scenario(builtin_scenario_path("fig8")).setup()
    fresh = run_scenario(setup, seed=4, record_frames=True)
    loaded = read_result(saved / "result.json")
    assert _same_lines(plot_final(loaded), plot_final(fresh))
    assert _same_lines(plot_errors({"tether": loaded}), plot_errors({"tether": fresh}))
    a, b = animation_frames(loaded), animation_frames(fresh)
    assert len(a) == len(b) > 5
    for fa, fb in zip(a, b, strict=True):
        assert (fa.stage, fa.configuration) == (fb.stage, fb.configuration)
        for key in ("p_GR", "p_GS", "p_chain", "p_GR_est"):
            x, y = getattr(fa, key), getattr(fb, key)
            assert (x is None) == (y is None) and (x is None or np.array_equal(x, y))
    assert any(f.p_GR_est is not None for f in a)
    # The command writes the three pictures, and refuses to overwrite them without --force.
    assert main(["plot", str(saved / "result.json"), "--quiet", "--no-animate"]) == 0
    assert {p.name for p in (saved / "plots").iterdir()} == {"final.png", "errors.png"}
    assert main(["plot", str(saved / "result.json")]) == 2
    assert "pass --force" in capsys.readouterr().err


def test_result_json_is_small_and_versioned_and_its_arrays_are_beside_it(saved: Path) -> None:
    doc = json.loads((saved / "result.json").read_text())
    assert doc["format"] == FORMAT == "tetherswarm.result/2"
    assert doc["arrays"] == "result.npz" and doc["plan"] == "result.plan.json"
    assert not {"p_GR_des", "p_GR_true", "p_GR_est", "p_GS_true"} & set(doc["configurations"][0])
    with np.load(saved / "result.npz") as a:
        assert a["p_GR_true"].shape == (1, doc["n_robots"], 2)
        assert a["frames_X_GM"].shape[0] == doc["frames"] > 0


def test_an_old_result_json_is_refused_with_how_to_recreate_it(tmp_path: Path, capsys) -> None:
    old = tmp_path / "result.json"
    old.write_text(json.dumps({"strategy": "tether", "configurations": []}))
    assert main(["plot", str(old)]) == 2
    assert "format 1" in capsys.readouterr().err


def test_run_executes_a_plan_json_and_refuses_one_of_another_scenario(tmp_path: Path,
                                                                      capsys) -> None:
    plan = tmp_path / "plan.json"
    assert main(["plan", "fig8", "--out", str(plan)]) == 0
    assert main(["run", "fig8", "--seed", "4", "--plan", str(plan), "--out",
                 str(tmp_path / "a"), "--quiet"]) == 0  # fmt: skip
    assert main(["run", "fig8", "--seed", "4", "--out", str(tmp_path / "b"), "--quiet"]) == 0
    a = json.loads((tmp_path / "a" / "result.json").read_text())
    b = json.loads((tmp_path / "b" / "result.json").read_text())
    a.pop("timings"), b.pop("timings")
    assert a == b  # the plan fig8 would have made, executed from the file
    capsys.readouterr()
    assert main(["run", "fig11", "--plan", str(plan), "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert f"--plan {plan}" in err and "configurations" in err
    assert not (tmp_path / "c").exists()
    assert main(["run", "fig8", "--plan", str(plan), "--set", "sensors.n_sensors=9",
                 "--out", str(tmp_path / "d")]) == 2  # fmt: skip
    assert "planned for" in capsys.readouterr().err


def test_default_output_folder_names_what_changes_the_result_and_is_never_overwritten(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    monkeypatch.chdir(tmp_path)
    args = ["run", "fig8", "--seed", "2", "--quiet"]
    assert main([*args, "--strategy", "static"]) == 0
    assert main([*args, "--strategy", "open-loop"]) == 0
    assert main([*args, "--strategy", "open-loop", "--set", "controller.max_corrections=1"]) == 0
    assert sorted(p.name for p in (tmp_path / "tetherswarm-run").iterdir()) == [
        "fig8-open-loop-sim-seed2",
        "fig8-open-loop-sim-seed2-set" + __import__("hashlib").sha256(
            b"controller.max_corrections=1").hexdigest()[:6],
        "fig8-static-paper-sim-seed2",
    ]
    assert main([*args, "--strategy", "static"]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert main([*args, "--strategy", "static", "--force"]) == 0


def test_json_prints_only_a_machine_readable_summary(tmp_path: Path, capsys) -> None:
    assert main(["run", "fig8", "--seed", "5", "--json", "--out", str(tmp_path / "j")]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["format"] == "tetherswarm.run-summary/1"
    assert summary["seed"] == 5 and summary["configurations"][0]["index"] == 1
    result = json.loads((tmp_path / "j" / "result.json").read_text())
    assert summary["p_m"] == result["p_m"]
    assert captured.err == ""


def test_run_reports_its_stage_before_planning_and_then_every_stage(tmp_path: Path,
                                                                    capsys) -> None:
    assert main(["run", "fig11", "--seed", "1", "--out", str(tmp_path / "p")]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert lines[:3] == ["run: starting", "run: loading the scenario", "run: planning"]
    for stage in ("tether-motion", "initial swarm-motion", "closed-loop correction"):
        assert any(line.endswith(stage) for line in lines), stage
    for i in range(1, 9):
        assert f"run: C{i}/8 initial swarm-motion" in lines


def test_version_prints_the_package_version(capsys) -> None:
    import tetherswarm

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"tetherswarm {tetherswarm.__version__}"


def test_read_result_gives_back_every_field_of_the_document(saved: Path, tmp_path: Path) -> None:
    """Written, read and written again, result.json is the same, integrity fields included."""
    import dataclasses

    from tetherswarm.control.log import Event, RunLog
    from tetherswarm.experiments.result_files import result_document, write_result

    doc = json.loads((saved / "result.json").read_text())
    loaded = read_result(saved / "result.json")
    again = json.loads(json.dumps(result_document(loaded, doc["arrays"], doc["plan"])))
    assert {k: v for k, v in again.items() if k != "timings"} == {
        k: v for k, v in doc.items() if k != "timings"
    }
    assert len(loaded.configurations[0].bound95) == doc["n_robots"]
    assert loaded.scoring["coverage"] == doc["integrity"]["coverage"]
    # A run that ended with an unresolved event and an abandoned robot reads back as such.
    lost = Event("member_lost", 1, "correction", (2,), "R2: no reading reaches it",
                 recovered=False)  # fmt: skip
    log = RunLog("tether", events=[lost], abandoned=[2])
    bad = dataclasses.replace(loaded, events=(lost,), log=log,
                              scoring={**loaded.scoring, "silent_failures": 3})  # fmt: skip
    write_result(bad, tmp_path / "bad.json")
    back = read_result(tmp_path / "bad.json")
    assert back.unresolved == [lost] and back.log.abandoned == [2]
    d = back.to_dict()["integrity"]
    assert d["clean"] is False and d["abandoned"] == ["R2"] and d["silent_failures"] == 3
    assert d["unresolved"] == [lost.to_dict()]
