"""Progress of the CLI's long steps on stderr: what is being done, and for which configuration.

On a terminal a single status line is updated in place (rich); elsewhere (a pipe, a log file,
CI) every change is printed as a line of its own, so it shows in logs too.
"""

from __future__ import annotations

import sys
from types import TracebackType
from typing import Any

#: How the stages of the robots' commands are shown (paper IV.B).
STAGE_NAMES = {
    "tether": "tether-motion",
    "initial": "initial swarm-motion",
    "correction": "closed-loop correction",
    "planning": "planning",
}


class Status:
    """A status line on stderr; disabled (``enabled=False``) it prints nothing.

    Call it as ``status(stage, configuration)`` (the ``progress`` callback of
    :func:`~tetherswarm.experiments.single_run.run_scenario`) or ``status.update(text)``.
    """

    def __init__(self, label: str, *, enabled: bool = True, n_configurations: int = 0) -> None:
        self.label = label
        self.enabled = enabled
        self.n = n_configurations
        self._last = ""
        self._live: Any = None
        self.shown: list[str] = []

    def __enter__(self) -> Status:
        if self.enabled and sys.stderr.isatty():
            from rich.console import Console

            self._live = Console(stderr=True).status(self.label)
            self._live.__enter__()
        # "LABEL: starting" was printed by tetherswarm.cli.main before the imports.
        self._last = f"{self.label}: starting"
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._live is not None:
            self._live.__exit__(kind, exc, tb)
            self._live = None

    def update(self, text: str) -> None:
        """Show ``label: text`` (only when it changed)."""
        line = f"{self.label}: {text}"
        if not self.enabled or line == self._last:
            return
        self._last = line
        self.shown.append(line)
        if self._live is not None:
            self._live.update(line)
        else:
            print(line, file=sys.stderr, flush=True)

    def __call__(self, stage: str, configuration: int) -> None:
        """Show the stage of the commands being executed and their configuration."""
        name = STAGE_NAMES.get(stage, stage)
        if stage == "planning" or configuration <= 0:
            self.update(name)
        else:
            of = f"/{self.n}" if self.n else ""
            self.update(f"C{configuration}{of} {name}")

    def frames(self, done: int, total: int) -> None:
        """Progress of an animation being written (every 10 % of its frames)."""
        step = max(1, total // 10)
        if done % step == 0 or done + 1 == total:
            self.update(f"writing the animation, frame {done + 1}/{total}")
