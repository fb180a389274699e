"""The worked examples of docs/ARCHITECTURE.md run, and what they add is registered.

Each example of a strategy, an estimator and a backend is one new module with one
registration line; imported before the command line is built, it is a choice of
``tetherswarm run`` and of the scenario file with no other edit.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tetherswarm import registry

DOC = Path(__file__).resolve().parents[1] / "docs" / "ARCHITECTURE.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
SECTIONS = ["estimator", "backend", "strategy", "sensing model"]


def test_the_document_has_one_example_per_extension_point() -> None:
    headings = re.findall(r"^## How to add an? (.+)$", DOC.read_text(), flags=re.M)
    assert headings == SECTIONS
    assert len(BLOCKS) == len(SECTIONS)


@pytest.mark.parametrize("index", range(len(SECTIONS)), ids=SECTIONS)
def test_worked_example_runs(index: int) -> None:
    saved = {kind: dict(entries) for kind, entries in registry._ENTRIES.items()}
    try:
        exec(compile(BLOCKS[index], f"{DOC.name}[{SECTIONS[index]}]", "exec"), {})
        if SECTIONS[index] == "estimator":
            assert "dead-reckoning" in registry.names("estimator")
        if SECTIONS[index] == "backend":
            assert "counting" in registry.names("backend")
        if SECTIONS[index] == "strategy":
            assert "straight" in registry.names("strategy")
    finally:
        registry._ENTRIES.clear()
        registry._ENTRIES.update(saved)


#: What each extension example registers.
ADDED = {"estimator": "dead-reckoning", "backend": "counting", "strategy": "straight"}

CLI = """
import json, sys
sys.path.insert(0, sys.argv[1])
for module in ("doc_estimator", "doc_backend", "doc_strategy"):
    __import__(module)
from tetherswarm.cli import main
out = sys.argv[2]
codes = {
    "strategy": main(["run", "fig11", "--strategy", "straight", "--out", out + "/s", "-q"]),
    "estimator": main(["run", "fig11", "--estimator", "dead-reckoning", "--dry-run",
                       "--out", out + "/e"]),
    "scenario": main(["validate", "fig11", "--set", "controller.estimator=dead-reckoning"]),
    "backend": main(["run", "fig11", "--backend", "counting", "--strategy", "open-loop",
                     "--dry-run", "--out", out + "/b"]),
    "unknown": main(["run", "fig11", "--strategy", "teleport", "--dry-run"]),
    "help": main(["run", "--help"]),
}
print(json.dumps(codes))
"""


def test_one_module_and_one_registration_line_make_a_command_line_choice(tmp_path: Path) -> None:
    for kind, name in ADDED.items():
        block = BLOCKS[SECTIONS.index(kind)]
        assert len(re.findall(r"^registry\.register\(", block, flags=re.M)) == 1, kind
        assert f'"{kind}", "{name}"' in block, kind
        (tmp_path / f"doc_{kind}.py").write_text(block)
    done = subprocess.run([sys.executable, "-c", CLI, str(tmp_path), str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, "COLUMNS": "200"})  # fmt: skip
    assert done.returncode == 0, done.stderr
    *printed, last = done.stdout.strip().splitlines()
    codes = json.loads(last)
    assert codes == {"strategy": 0, "estimator": 0, "scenario": 0, "backend": 0, "unknown": 2,
                     "help": 0}, done.stderr  # fmt: skip
    assert "'teleport' is not one of 'inchworm', 'open-loop', 'static', 'straight', 'tether'" in (
        " ".join(done.stderr.split())
    )
    help_text = "\n".join(printed)
    assert "inchworm|open-loop|static|straight|tether" in help_text
    assert "counting|irsim|sim" in help_text and "dead-reckoning|joint|paper" in help_text
    result = json.loads((tmp_path / "out" / "s" / "result.json").read_text())
    assert result["strategy"] == "straight" and result["estimator"] is None
