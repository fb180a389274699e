"""What the CLI says lists everything there is."""

from __future__ import annotations

from tetherswarm.cli import main


def test_unknown_study_message_lists_every_study_and_calibrate(capsys) -> None:
    assert main(["experiment", "nosuch"]) == 2
    err = capsys.readouterr().err
    for name in ("fig8", "fig11", "fig16", "table1", "a1-length", "a1-landmark", "a1-nodes",
                 "faults", "calibrate"):  # fmt: skip
        assert name in err, name


def test_experiment_help_names_faults_and_calibrate(capsys) -> None:
    assert main(["experiment", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "faults" in text and "calibrate" in text


def test_shell_completion_script_is_available(capsys) -> None:
    import pytest

    with pytest.raises(SystemExit) as done:  # typer's completion option exits by itself
        main(["--show-completion", "bash"])
    assert done.value.code in (0, None)
    out = capsys.readouterr().out
    assert "_TETHERSWARM_COMPLETE=complete_bash" in out
    assert "complete -o default -F _tetherswarm_completion tetherswarm" in out


def test_experiment_json_prints_exactly_the_summary_it_wrote(tmp_path, capsys) -> None:
    import json

    out = tmp_path / "a1"
    args = ["experiment", "a1-length", "--runs", "2", "--jobs", "1", "--out", str(out),
            "--no-plot"]  # fmt: skip
    assert main([*args, "--json"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary == json.loads((out / "summary.json").read_text())
    assert summary["format"] == "tetherswarm.summary/2" and summary["runs"] == 2
    assert "2 trials computed" in captured.err
    assert main([*args, "--quiet"]) == 0  # resumed: nothing computed, nothing printed
    assert capsys.readouterr().out == ""


def test_option_choices_help_and_completion_are_the_registered_names(capsys, monkeypatch) -> None:
    import os
    import subprocess
    import sys

    from tetherswarm import registry

    monkeypatch.setenv("COLUMNS", "200")
    assert main(["run", "--help"]) == 0
    text = capsys.readouterr().out
    for kind in ("strategy", "estimator", "backend"):
        assert "<" + "|".join(registry.names(kind)) + ">" in text, kind
    for option, value, names in (("--strategy", "teleport", "'inchworm', 'open-loop', 'static', "
                                  "'tether'"), ("--backend", "gazebo", "'irsim', 'sim'"),
                                 ("--estimator", "kalman", "'joint', 'paper'")):  # fmt: skip
        assert main(["run", "fig8", option, value, "--dry-run"]) == 2
        err = " ".join(capsys.readouterr().err.split())
        assert f"Invalid value for '{option}'" in err and f"'{value}' is not one of {names}" in err
    env = {**os.environ, "_TETHERSWARM_COMPLETE": "complete_bash",
           "COMP_WORDS": "tetherswarm run fig8 --strategy ", "COMP_CWORD": "4"}  # fmt: skip
    done = subprocess.run([sys.executable, "-m", "tetherswarm"], env=env, capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    assert done.stdout.split() == list(registry.names("strategy")), done.stderr
