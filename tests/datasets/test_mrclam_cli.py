"""``tetherswarm experiment mrclam --data DIR``: bad input exits 2 with a message naming it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tetherswarm.cli import main
from tetherswarm.datasets.mrclam import SyntheticParams, synthesize_log, write_log


def test_mrclam_without_data_exits_2(tmp_path: Path, capsys) -> None:
    assert main(["experiment", "mrclam", "--out", str(tmp_path / "o")]) == 2
    assert "--data: the mrclam experiment needs the folder" in capsys.readouterr().err


def test_mrclam_on_a_partial_folder_names_the_missing_file(tmp_path: Path, capsys) -> None:
    log = synthesize_log(SyntheticParams(duration=5.0), rng=np.random.default_rng(0))
    folder = write_log(log, tmp_path / "run")
    (folder / "Robot5_Groundtruth.dat").unlink()
    assert main(["experiment", "mrclam", "--data", str(folder), "--out",
                 str(tmp_path / "o")]) == 2
    assert "missing Robot5_Groundtruth.dat" in capsys.readouterr().err


def test_mrclam_on_a_run_too_short_to_calibrate_exits_2(tmp_path: Path, capsys) -> None:
    log = synthesize_log(SyntheticParams(duration=30.0), rng=np.random.default_rng(0))
    folder = write_log(log, tmp_path / "run")
    assert main(["experiment", "mrclam", "--data", str(folder), "--out",
                 str(tmp_path / "o")]) == 2
    assert "too short for a 120.0 s calibration slice" in capsys.readouterr().err


def test_data_option_on_another_experiment_exits_2(tmp_path: Path, capsys) -> None:
    assert main(["experiment", "fig8", "--data", str(tmp_path), "--out",
                 str(tmp_path / "o")]) == 2
    assert "--data: only the mrclam experiment reads a data folder" in capsys.readouterr().err


def test_mrclam_dry_run_reads_the_folder_and_stops(tmp_path: Path, capsys) -> None:
    log = synthesize_log(SyntheticParams(duration=5.0), rng=np.random.default_rng(0))
    folder = write_log(log, tmp_path / "run")
    out = tmp_path / "o"
    assert main(["experiment", "mrclam", "--data", str(folder), "--out", str(out),
                 "--dry-run"]) == 0
    assert "dry run: mrclam:" in capsys.readouterr().out
    assert not (out / "summary.json").exists()
