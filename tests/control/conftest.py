"""Fixtures of the controller tests: the packaged set-ups with their plans."""

from __future__ import annotations

import pytest

from tetherswarm.experiments.scenario import Setup
from tetherswarm.planning.types import Plan

from .helpers import packaged


@pytest.fixture
def fig8() -> tuple[Setup, Plan]:
    return packaged("fig8")


@pytest.fixture
def fig11() -> tuple[Setup, Plan]:
    return packaged("fig11")
