"""Registries: the one place where a name becomes a strategy, an estimator, a backend or a study.

Each *kind* maps names to entries. An entry is an object, or an entry point
``"package.module:attribute"`` that :func:`make` imports on first use, so registering a
backend does not import its adapter (adapters stay leaves nothing imports at module level).
The built-in entries are listed below, one line each; code elsewhere registers more with
:func:`register`. CLI choices and error messages come from :func:`names` and
:func:`unknown`.

Kinds and the protocol of their entries:

- ``"strategy"``: a :class:`tetherswarm.control.strategies.Strategy`, whose ``drive`` has
  the one signature of :class:`~tetherswarm.control.strategies.Drive`, ``(io, task, *,
  on_checkpoint) -> RunLog``;
- ``"estimator"``: a localization function with the signature of
  :func:`tetherswarm.estimation.joint.localize_joint`, ``(measurements, prior, world,
  sensing, params, members) -> Estimate``;
- ``"backend"``: a class implementing :class:`~tetherswarm.interface.swarm_io.SwarmIO` with
  the constructor of :class:`tetherswarm.simulation.SimulatedSwarm`, ``(world, roster, X_GM,
  *, motion, sensing, rng, record_frames)``;
- ``"study"``: a :class:`tetherswarm.experiments.monte_carlo.Study`.

>>> names("estimator")
('joint', 'paper')
>>> unknown("estimator", "kalman")
"estimator: unknown 'kalman'; known: joint, paper"

This module imports nothing of tetherswarm at module level: it sits at the bottom of the
layers and loads entries by name.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, MutableMapping
from typing import Any

KINDS = ("estimator", "backend", "study", "strategy")

_ENTRIES: dict[str, dict[str, Any]] = {
    "strategy": {
        "tether": "tetherswarm.control.strategies:TETHER",
        "open-loop": "tetherswarm.control.strategies:OPEN_LOOP",
        "static": "tetherswarm.control.strategies:STATIC",
        "inchworm": "tetherswarm.control.strategies:INCHWORM",
    },
    "estimator": {
        "paper": "tetherswarm.estimation.paper:localize_paper",
        "joint": "tetherswarm.estimation.joint:localize_joint",
    },
    "backend": {
        "sim": "tetherswarm.simulation:SimulatedSwarm",
        "irsim": "tetherswarm.adapters.irsim:IrSimSwarm",
    },
    "study": {
        "fig8": "tetherswarm.experiments.studies:FIG8",
        "fig11": "tetherswarm.experiments.studies:FIG11",
        "fig16": "tetherswarm.experiments.studies:FIG16",
        "table1": "tetherswarm.experiments.studies:TABLE1",
        "a1-length": "tetherswarm.experiments.studies:A1_LENGTH",
        "a1-landmark": "tetherswarm.experiments.studies:A1_LANDMARK",
        "a1-nodes": "tetherswarm.experiments.studies:A1_NODES",
        "inchworm": "tetherswarm.experiments.studies:INCHWORM",
        "faults": "tetherswarm.experiments.faults:FAULTS",
    },
}


def _kind(kind: str) -> dict[str, Any]:
    try:
        return _ENTRIES[kind]
    except KeyError:
        known = ", ".join(KINDS)
        raise ValueError(f"registry kind: must be one of {known}, got {kind!r}") from None


def _is_entry_point(entry: Any) -> bool:
    return isinstance(entry, str) and ":" in entry


def register(kind: str, name: str, entry: Any) -> Any:
    """Register ``entry`` (an object or ``"module:attribute"``) as ``name``; return it.

    A name already taken by another object is refused; registering the object an entry
    point names (the module registering what the built-in table points to) replaces it.
    """
    entries = _kind(kind)
    old = entries.get(name)
    if old is not None and old is not entry and not _is_entry_point(old):
        raise ValueError(f"{kind} {name!r}: already registered (as another object)")
    entries[name] = entry
    return entry


def names(kind: str) -> tuple[str, ...]:
    """Return the registered names of ``kind``, sorted."""
    return tuple(sorted(_kind(kind)))


def unknown(kind: str, name: object) -> str:
    """Return the error message for an unknown ``name`` of ``kind``."""
    return f"{kind}: unknown {name!r}; known: {', '.join(names(kind))}"


def must_be(kind: str, field: str, value: object) -> str:
    """Return the message for a bad choice of ``field``: ``"field: must be one of ..., got ..."``.

    >>> must_be("backend", "--backend", "gazebo")
    "--backend: must be one of irsim, sim, got 'gazebo'"
    """
    return f"{field}: must be one of {', '.join(names(kind))}, got {value!r}"


def make(kind: str, name: str) -> Any:
    """Return the entry ``name`` of ``kind``, importing its module on first use.

    Raises
    ------
    KeyError
        ``name`` is not registered; the message lists the known names (:func:`unknown`).
    """
    entries = _kind(kind)
    if name not in entries:
        raise KeyError(unknown(kind, name))
    entry = entries[name]
    if _is_entry_point(entry):
        module, _, attribute = entry.partition(":")
        entry = getattr(importlib.import_module(module), attribute)
        entries[name] = entry
    return entry


class Entries(MutableMapping[str, Any]):
    """A live view of one kind: ``view[name]`` is :func:`make`, assignment registers."""

    def __init__(self, kind: str) -> None:
        self._kind = kind
        _kind(kind)

    def __getitem__(self, name: str) -> Any:
        try:
            return make(self._kind, name)
        except KeyError:
            raise KeyError(name) from None

    def __setitem__(self, name: str, entry: Any) -> None:
        register(self._kind, name, entry)

    def __delitem__(self, name: str) -> None:
        del _ENTRIES[self._kind][name]

    def __iter__(self) -> Iterator[str]:
        return iter(names(self._kind))

    def __len__(self) -> int:
        return len(_ENTRIES[self._kind])

    def __repr__(self) -> str:
        return f"Entries({self._kind!r}: {', '.join(names(self._kind))})"

