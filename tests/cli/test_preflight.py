"""A backend's ``preflight`` runs before any work: a missing extra is exit 2 at once."""

from __future__ import annotations

import pytest

from tetherswarm.adapters import irsim
from tetherswarm.cli import main


def test_a_failing_preflight_stops_the_run_before_planning(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    calls: list[str] = []

    def missing() -> None:
        calls.append("preflight")
        raise irsim.IrSimUnavailable("--backend irsim: needs ir-sim (pip install 'tetherswarm[irsim]')")

    def no_planning(*args: object, **kwargs: object) -> None:
        raise AssertionError("planning started before the preflight check")

    monkeypatch.setattr(irsim.IrSimSwarm, "preflight", staticmethod(missing))
    monkeypatch.setattr("tetherswarm.cli.run.plan_tethers", no_planning, raising=False)
    code = main(["run", "fig8", "--backend", "irsim", "--dry-run"])
    err = capsys.readouterr().err
    assert code == 2 and calls == ["preflight"]
    assert "--backend irsim: needs ir-sim" in err and "Traceback" not in err


def test_a_backend_without_preflight_runs(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "fig8", "--backend", "sim", "--dry-run"]) == 0
