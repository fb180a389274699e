"""The truth side of a backend: what only the experiment layer may use.

A backend (our simulator, IR-SIM) implements :class:`~tetherswarm.interface.swarm_io.SwarmIO`
for the controller and :class:`GroundTruth` for the experiment layer, which scores belief
against truth and injects faults. Planning, estimation and control never receive a
:class:`GroundTruth`: it is typed here so that the one place that does
(:mod:`tetherswarm.experiments.single_run` and the fault injectors) says so.

What the controller says about itself reaches a backend only through :meth:`GroundTruth.label`
(the experiment layer passes on the announcements of :mod:`~tetherswarm.interface.observer`),
and only names what the log records; the truth never depends on it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from tetherswarm.interface.swarm_io import SwarmIO
from tetherswarm.models.sensing import SensingModel

FloatArray = NDArray[np.float64]


@runtime_checkable
class GroundTruth(Protocol):
    """True poses, liveness, the chain condition and fault hooks of a backend."""

    #: The backend's sensing model (its true noise and range).
    sensing: SensingModel
    #: What the backend recorded (connectivity samples, frames); scoring and pictures only.
    log: Any

    def truth_X_GM(self) -> FloatArray:
        """Return the true poses ``(n_members, 3)`` [mm, rad]."""
        ...

    def truth_alive(self) -> NDArray[np.bool_]:
        """Return which members still respond ``(n_members,)``."""
        ...

    def chain_holds(
        self, chain: tuple[int, ...], connectivity_point: str, X_GM: FloatArray | None = None
    ) -> bool:
        """Check the chain condition (paper IV.A.1.ii) at the true (or given) poses."""
        ...

    def fail_member(self, member: int) -> None:
        """Make a member stop responding (fault injection)."""
        ...

    def displace_member(self, member: int, delta: FloatArray) -> None:
        """Move a member's true position by ``delta (2,)`` [mm] without it knowing."""
        ...

    def label(self, stage: str, configuration: int) -> None:
        """Label what the log records from now on (contacts, frames); nothing else."""
        ...

    def watch(self, callback: Callable[[], None]) -> None:
        """Call ``callback()`` at every motion sample (the instants the chain is scored at)."""
        ...


@runtime_checkable
class Backend(SwarmIO, GroundTruth, Protocol):
    """A backend as the experiment layer holds it: the robots' door and their truth."""
