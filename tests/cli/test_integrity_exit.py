"""``tetherswarm run`` exits 3 when a run ends with unresolved integrity events."""

from __future__ import annotations

import json
from pathlib import Path

from tetherswarm.cli import main


def test_run_with_robots_nobody_reads_exits_3_and_says_so(tmp_path: Path, capsys) -> None:
    """97 % of the readings dropped: the robots cannot be tied to the home base, are reported
    lost, are not found again; the run says so on screen, in result.json and by exit 3."""
    out = tmp_path / "r"
    code = main(["run", "fig8", "--seed", "3", "--set", "noise.sensing.dropout=0.97",
                 "--out", str(out)])  # fmt: skip
    assert code == 3
    result = json.loads((out / "result.json").read_text())
    integrity = result["integrity"]
    assert not integrity["clean"] and integrity["unresolved"]
    assert {e["kind"] for e in integrity["unresolved"]} <= {
        "member_lost",
        "localization_inconsistent",
    }
    assert integrity["abandoned"]
    assert "unresolved event" in capsys.readouterr().out


def test_clean_run_exits_0(tmp_path: Path) -> None:
    out = tmp_path / "c"
    assert main(["run", "fig8", "--seed", "3", "--out", str(out)]) == 0
    assert json.loads((out / "result.json").read_text())["integrity"]["clean"]
