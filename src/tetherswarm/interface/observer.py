"""What the controller says about itself: announcements to a :class:`RunObserver`.

Before every command it sends, the controller announces what the command is for: the stage
(``"tether"``, ``"initial"``, ``"correction"``, ...), the configuration, and the tether it
believes it is keeping (connectivity point and chain). The announcement goes to an observer,
not to the robots: backends decide motion, contact, reveals and link cuts from their own
state alone, and only the experiment layer connects announcements to what a backend's log
labels (contacts, frames), to the chain-condition samples it scores, to fault timing and to
progress reports. The default observer does nothing.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable


@dataclass(frozen=True)
class Tags:
    """One announcement: what the next commands are for.

    Parameters
    ----------
    stage : str
        ``"tether"``, ``"initial"``, ``"correction"``, ``"search"``, ...
    configuration : int
        Index of the configuration the commands belong to.
    connectivity_point : str or None
        ``"L0"``, ``"L1"``, ...: the point the tether connects to during the commands.
    chain : tuple of int
        Tether member indices in node order from the connectivity point outward: the chain
        the controller believes holds (empty: none).
    """

    stage: str
    configuration: int
    connectivity_point: str | None = None
    chain: tuple[int, ...] = ()


@runtime_checkable
class RunObserver(Protocol):
    """Receives the controller's announcements (experiment layer, logging, progress)."""

    def announce(self, tags: Tags) -> None:
        """Note that the commands sent from now on are for ``tags``."""
        ...


class NullObserver:
    """The default observer: listens to nothing.

    >>> NullObserver().announce(Tags("initial", 1)) is None
    True
    """

    def announce(self, tags: Tags) -> None:
        """Ignore the announcement."""


class Observers:
    """Several observers as one, announced to in order.

    >>> seen = []
    >>> class Note:
    ...     def __init__(self, name): self.name = name
    ...     def announce(self, tags): seen.append((self.name, tags.configuration))
    >>> Observers([Note("a"), Note("b")]).announce(Tags("tether", 2))
    >>> seen
    [('a', 2), ('b', 2)]
    """

    def __init__(self, observers: Iterable[RunObserver] = ()) -> None:
        self.observers: list[RunObserver] = list(observers)

    def announce(self, tags: Tags) -> None:
        """Pass the announcement to every observer."""
        for observer in self.observers:
            observer.announce(tags)
