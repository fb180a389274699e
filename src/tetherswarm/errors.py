"""Errors a user can cause and read: the CLI prints their message and exits with status 2."""

from __future__ import annotations

from typing import Any


class TetherswarmError(Exception):
    """Base of the errors that are the user's to fix (bad input, infeasible scenario)."""


class ScenarioError(TetherswarmError):
    """A scenario file that cannot be loaded; the message lists every located error."""


class InfeasibleError(TetherswarmError):
    """A plan that cannot exist: names the configuration, connectivity point and shortfall."""


class RunAborted(TetherswarmError):
    """A run that cannot continue (after re-planning failed); what was done is kept.

    ``partial`` holds what was done up to the abort: the controller's ``RunLog``, replaced
    by the experiment layer's scored ``RunResult`` on the way out of ``run_scenario``.
    """

    def __init__(self, message: str, *, partial: object | None = None) -> None:
        super().__init__(message)
        self.partial: Any = partial
