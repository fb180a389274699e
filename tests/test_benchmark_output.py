"""benchmarks/run_all.py writes results only where asked, and never over a file silently."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def test_run_all_refuses_to_replace_an_existing_results_file(tmp_path: Path, capsys) -> None:
    sys.path.insert(0, str(BENCHMARKS))
    try:
        run_all = importlib.import_module("run_all")
    finally:
        sys.path.remove(str(BENCHMARKS))
    existing = tmp_path / "results.json"
    existing.write_text('{"kept": true}\n')
    assert run_all.main(["--only", "planning", "--out", str(existing)]) == 2
    assert existing.read_text() == '{"kept": true}\n'
    assert f"--out {existing} exists; pass --force" in capsys.readouterr().err
