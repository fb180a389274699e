"""Scenario errors and the formatting of values and locations in their messages."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tetherswarm.errors import ScenarioError

FloatArray = NDArray[np.float64]


class ScenarioFileError(ScenarioError):
    """A scenario that cannot be loaded, with every located error.

    Parameters
    ----------
    source : str
        The file name as the user gave it (or ``"<string>"``).
    errors : sequence of str
        ``"location: reason"`` lines, in the order found.
    """

    def __init__(self, source: str, errors: Sequence[str]) -> None:
        self.source = source
        self.errors = tuple(errors)
        if len(self.errors) == 1:
            message = f"{source}: {self.errors[0]}"
        else:
            lines = "\n".join(f"  {e}" for e in self.errors)
            message = f"{source}: {len(self.errors)} errors\n{lines}"
        super().__init__(message)


def _num(x: float) -> str:
    """Format a limit for a message: ``1``, ``0.5``, ``1e+300``."""
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return str(x)


def _pt(p: Sequence[float] | FloatArray) -> str:
    """Format a point for a message, to 0.1 mm."""
    return f"[{float(p[0]):.1f}, {float(p[1]):.1f}]"


def _show(value: Any) -> str:
    """Show a value as the user wrote it, short."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, int):
        return str(value) if value.bit_length() <= 128 else "a very large integer"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return repr(value if len(value) <= 40 else value[:37] + "...")
    if isinstance(value, list | tuple):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return f"a {type(value).__name__}"


def _number_hint(value: Any) -> str:
    """Explain a number PyYAML read as a string (YAML 1.1 needs a dot before an exponent)."""
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return ""
        return " (a string: YAML reads 1e3 as text, write 1.0e3)"
    return ""


def _format_loc(loc: Sequence[Any]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part == "[key]":
            out += " (key)"
        else:
            out += f".{part}" if out else str(part)
    return out or "(top level)"
