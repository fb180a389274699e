"""Deprecated location of the robot interface; use :mod:`tetherswarm.interface.swarm_io`.

The message types and :class:`~tetherswarm.interface.swarm_io.SwarmIO` moved to the bottom
layer so that estimation no longer imports from control. Importing a moved name from here
still works (it is the same object) but warns with a :class:`DeprecationWarning`.
"""

from __future__ import annotations

import warnings
from typing import Any

from tetherswarm.interface import swarm_io as _swarm_io

_MOVED = (
    "HOME",
    "Commands",
    "Executed",
    "FloatArray",
    "IntArray",
    "Measurements",
    "Roster",
    "SwarmIO",
)

__all__ = list(_MOVED)


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        warnings.warn(
            f"tetherswarm.control.interfaces.{name} moved to tetherswarm.interface.swarm_io.{name}",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(_swarm_io, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
