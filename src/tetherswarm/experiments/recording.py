"""The experiment layer's listener to the controller: labels and the chain condition.

The controller announces what its commands are for
(:class:`~tetherswarm.interface.observer.Tags`) to a
:class:`~tetherswarm.interface.observer.RunObserver`; the backend never hears of it. A
:class:`RunRecorder` is the observer :func:`~tetherswarm.experiments.single_run.run_scenario`
connects: it labels the backend's log (contacts, frames) with the announced stage and
configuration, samples whether the *announced* chain holds at the *true* poses at every
motion instant the backend offers (the connectivity fraction of the results), and passes the
announcement on (fault injectors, progress). What the controller says changes labels and
scores only, never the truth.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from tetherswarm.interface.ground_truth import GroundTruth
from tetherswarm.interface.observer import RunObserver, Tags


@dataclass(frozen=True)
class ConnectivitySample:
    """Whether the announced chain condition held at one instant of a move (true poses)."""

    stage: str
    configuration: int
    connectivity_point: str
    connected: bool


class RunRecorder:
    """Connects the controller's announcements to a backend's truth and log.

    Parameters
    ----------
    backend : GroundTruth
        Labelled through ``label`` and watched through ``watch``.
    listeners : iterable of RunObserver
        Told every announcement after the backend's log is labelled, in order.

    Attributes
    ----------
    connectivity : list of ConnectivitySample
        One per motion sample taken while the announced chain was non-empty.
    """

    def __init__(self, backend: GroundTruth, listeners: Iterable[RunObserver] = ()) -> None:
        self._backend = backend
        self.listeners: list[RunObserver] = list(listeners)
        self.connectivity: list[ConnectivitySample] = []
        self._tags: Tags | None = None
        backend.watch(self._sample)

    def announce(self, tags: Tags) -> None:
        """Label the backend's log, remember the chain to score, tell the listeners."""
        self._backend.label(tags.stage, tags.configuration)
        self._tags = tags
        for listener in self.listeners:
            listener.announce(tags)

    def _sample(self) -> None:
        tags = self._tags
        if tags is None or tags.connectivity_point is None or not tags.chain:
            return
        held = self._backend.chain_holds(tags.chain, tags.connectivity_point)
        self.connectivity.append(ConnectivitySample(
            tags.stage, tags.configuration, tags.connectivity_point, bool(held)
        ))  # fmt: skip

    def connectivity_fraction(
        self, configuration: int, stages: Sequence[str] | None = None
    ) -> float | None:
        """Fraction of the samples of ``configuration`` (in ``stages``) whose chain held.

        None: no sample (no tether announced).
        """
        flags = [
            s.connected
            for s in self.connectivity
            if s.configuration == configuration and (stages is None or s.stage in stages)
        ]
        return float(np.mean(flags)) if flags else None
