"""The worked examples of docs/ARCHITECTURE.md run, and what they add is registered."""

from __future__ import annotations

import re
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
    finally:
        registry._ENTRIES.clear()
        registry._ENTRIES.update(saved)
