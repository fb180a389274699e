"""Translating validation and YAML problems into located scenario messages."""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterator
from typing import Any

import yaml

from tetherswarm.experiments.scenario.messages import _format_loc, _num, _number_hint, _show
from tetherswarm.experiments.scenario.schema import _model_at


def _format_error(err: Any) -> str:
    loc = tuple(err["loc"])
    kind = err["type"]
    ctx = err.get("ctx") or {}
    got = _show(err.get("input"))
    if kind == "invalid_key":
        return f"{_format_loc((*loc[:-1], str(loc[-1])))}: keys must be strings, got {got}"
    messages = {
        "missing": "required key is missing",
        "greater_than_equal": f"must be >= {_num(ctx.get('ge', 0))}, got {got}",
        "greater_than": f"must be > {_num(ctx.get('gt', 0))}, got {got}",
        "less_than_equal": f"must be <= {_num(ctx.get('le', 0))}, got {got}",
        "less_than": f"must be < {_num(ctx.get('lt', 0))}, got {got}",
        "int_type": f"expected an integer, got {got}",
        "int_from_float": f"expected an integer, got {got}",
        "int_parsing": f"expected an integer, got {got}",
        "float_type": f"expected a number, got {got}{_number_hint(err.get('input'))}",
        "float_parsing": f"expected a number, got {got}",
        "finite_number": f"must be a finite number, got {got}",
        "bool_type": f"expected true or false, got {got}",
        "bool_parsing": f"expected true or false, got {got}",
        "string_type": f"expected a string, got {got}",
        "string_too_short": "must not be empty",
        "tuple_type": f"expected a list, got {got}",
        "list_type": f"expected a list, got {got}",
        "model_type": f"expected a mapping, got {got}",
        "model_attributes_type": f"expected a mapping, got {got}",
        "dict_type": f"expected a mapping, got {got}",
        "too_short": f"expected at least {ctx.get('min_length')} items, got "
        f"{ctx.get('actual_length')}",
        "too_long": f"expected at most {ctx.get('max_length')} items, got "
        f"{ctx.get('actual_length')}",
        "literal_error": f"must be {ctx.get('expected')}, got {got}",
        "extra_forbidden": _unknown_key(loc),
    }
    if kind in messages:
        return f"{_format_loc(loc)}: {messages[kind]}"
    message = str(err.get("msg", kind))
    if kind == "scenario" and re.match(r"[a-z_]+: ", message):
        # A model-level check about one of its fields: locate it on that field.
        field, _, rest = message.partition(": ")
        return f"{_format_loc((*loc, field))}: {rest}"
    message = message.removeprefix("Value error, ")
    return f"{_format_loc(loc)}: {message}"


def _unknown_key(loc: tuple[Any, ...]) -> str:
    model = _model_at(loc[:-1])
    if model is None:
        return "unknown key"
    allowed = list(model.model_fields)
    close = difflib.get_close_matches(str(loc[-1]), allowed, n=1, cutoff=0.6)
    if close:
        return f"unknown key (did you mean '{close[0]}'?)"
    return f"unknown key (allowed: {', '.join(allowed)})"


def _duplicate_keys(root: yaml.Node | None) -> Iterator[str]:
    """Keys that appear twice in one mapping (``yaml.safe_load`` silently keeps the last)."""
    seen_nodes: set[int] = set()
    stack: list[tuple[yaml.Node, tuple[Any, ...]]] = [(root, ())] if root is not None else []
    while stack:
        node, loc = stack.pop()
        if id(node) in seen_nodes:
            continue
        seen_nodes.add(id(node))
        if isinstance(node, yaml.MappingNode):
            first: dict[str, int] = {}
            for key, value in node.value:
                name = key.value if isinstance(key, yaml.ScalarNode) else None
                if name is not None and name != "<<":
                    if name in first:
                        yield (
                            f"{_format_loc((*loc, name))}: duplicate key (lines "
                            f"{first[name]} and {key.start_mark.line + 1})"
                        )
                    else:
                        first[name] = key.start_mark.line + 1
                stack.append((value, (*loc, name if name is not None else "?")))
        elif isinstance(node, yaml.SequenceNode):
            stack.extend((item, (*loc, k)) for k, item in enumerate(node.value))
