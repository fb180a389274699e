"""YAML read with exact numbers: the scalars of YAML 1.2's core schema, not YAML 1.1's.

PyYAML follows YAML 1.1, where ``1:30`` is the base-60 integer 90, ``0xA`` is 10, ``010`` is
8 and ``yes``, ``no``, ``on`` and ``off`` are booleans, while ``1e3`` is a string. Scenario
files are read with :class:`ExactLoader` instead: integers are decimal digits only, a number
with an exponent is a float with or without a dot (``1e3``, ``1.0e+3``), and the booleans are
``true`` and ``false``; anything else stays a string, which the schema then refuses with a
hint (:func:`scalar_hint`).
"""

from __future__ import annotations

import re
from typing import Any

import yaml

_BOOL = "tag:yaml.org,2002:bool"
_INT = "tag:yaml.org,2002:int"
_FLOAT = "tag:yaml.org,2002:float"


class ExactLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with YAML 1.2 core-schema booleans, integers and floats."""


_FastBase: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _FastExactLoader(_FastBase):
    """:class:`ExactLoader` on libyaml's parser, when PyYAML has it (20x faster)."""


def _decimal_int(loader: Any, node: yaml.ScalarNode) -> int:
    return int(str(loader.construct_scalar(node)), 10)  # "010" is ten, not eight


for _cls in (ExactLoader, _FastExactLoader):
    _cls.yaml_implicit_resolvers = {
        first: [(tag, rx) for tag, rx in resolvers if tag not in (_BOOL, _INT, _FLOAT)]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    _cls.add_implicit_resolver(
        _BOOL, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
    )
    _cls.add_implicit_resolver(_INT, re.compile(r"^[-+]?[0-9]+$"), list("-+0123456789"))
    _cls.add_implicit_resolver(
        _FLOAT,
        re.compile(
            r"^(?:[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?"
            r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
        ),
        list("-+0123456789."),
    )
    _cls.add_constructor(_INT, _decimal_int)


def _parse(loader_class: Any, text: str) -> tuple[Any, yaml.Node | None]:
    loader = loader_class(text)
    try:
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
    finally:
        loader.dispose()
    return data, node


def load_with_node(text: str) -> tuple[Any, yaml.Node | None]:
    """Parse YAML text once: its data and its node graph (for the duplicate-key check).

    libyaml's parser reads valid files; a file it refuses is parsed again by PyYAML's own,
    whose messages (and line numbers) are the ones reported.
    """
    if _FastExactLoader is not ExactLoader:
        try:
            return _parse(_FastExactLoader, text)
        except (yaml.YAMLError, RecursionError, ValueError, OverflowError):
            pass
    return _parse(ExactLoader, text)


def load(text: str) -> Any:
    """Parse YAML text with :class:`ExactLoader`."""
    return load_with_node(text)[0]


_SEXAGESIMAL = re.compile(r"[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?")
_RADIX = re.compile(r"[-+]?0(?:x[0-9a-fA-F_]+|o?[0-7_]+|b[01_]+)")
_YAML11_BOOL = {"yes", "no", "on", "off", "y", "n"}


def scalar_hint(value: Any, expected: str) -> str:
    """Explain a string where a number or boolean was expected (`` (...)`` or ``""``).

    Parameters
    ----------
    value : Any
        What the schema received.
    expected : {"number", "integer", "boolean"}
    """
    if not isinstance(value, str):
        return ""
    v = value.strip()
    if expected == "boolean":
        if v.lower() in _YAML11_BOOL:
            return " (YAML 1.1's yes/no/on/off are not booleans here: write true or false)"
        return ""
    if _SEXAGESIMAL.fullmatch(v):
        return (
            " (YAML 1.1 would read this as a base-60 number; write the number itself, "
            "e.g. 90 for 1:30)"
        )
    if _RADIX.fullmatch(v):
        return " (hexadecimal, octal and binary numbers are not read: write it in decimal)"
    try:
        float(v)
    except ValueError:
        return ""
    return " (a string: write plain decimal digits, e.g. 1000, 0.5 or 1.0e+3, unquoted)"
