"""``--set a.b[2].c=value`` overrides applied to the raw scenario data before validation."""

from __future__ import annotations

import difflib
import re
import typing
from typing import Any

import yaml

from tetherswarm.experiments.scenario.messages import _format_loc
from tetherswarm.experiments.scenario.schema import _annotation_at, _model_at, _unwrap

_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[[0-9]+\])*)")


def _apply_override(tree: dict[Any, Any], text: str) -> str | None:
    """Apply ``"a.b[2].c=value"`` to the raw data; return an error message or ``None``."""
    where = f"override {text!r}"
    key, eq, raw = text.partition("=")
    key = key.strip()
    if not eq or not key:
        return f"{where}: expected KEY=VALUE"
    parts: list[str | int] = []
    for segment in key.split("."):
        m = _SEGMENT.fullmatch(segment.strip())
        if m is None:
            return f"{where}: {key!r} is not a key path like 'a.b' or 'a.b[2].c'"
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[([0-9]+)\]", m.group(2)))
    # The key path must exist in the schema.
    for k, part in enumerate(parts):
        if isinstance(part, str):
            model = _model_at(parts[:k])
            if model is None or part not in model.model_fields:
                shown = _format_loc(parts[: k + 1])
                if model is None:
                    return f"{where}: unknown key {shown!r}"
                close = difflib.get_close_matches(part, list(model.model_fields), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                return f"{where}: unknown key {shown!r}{hint}"
        else:
            parent = _unwrap(_annotation_at(parts[:k]))
            if typing.get_origin(parent) not in (tuple, list):
                return f"{where}: {_format_loc(parts[:k])!r} is not a list"
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        reason = getattr(exc, "problem", None) or "invalid YAML"
        return f"{where}: the value is not valid YAML ({reason})"
    except (ValueError, OverflowError, RecursionError) as exc:
        return f"{where}: the value is not valid YAML ({exc})"
    cur: Any = tree
    for k, part in enumerate(parts[:-1]):
        nxt_key = parts[k + 1]
        here = _format_loc(parts[: k + 1])
        if isinstance(part, str):
            if not isinstance(cur, dict):
                return f"{where}: {_format_loc(parts[:k]) or 'the file'!r} is not a mapping"
            if cur.get(part) is None:
                if isinstance(nxt_key, int):
                    return f"{where}: {here!r} is not in the file"
                cur[part] = {}
            cur = cur[part]
        else:
            if not isinstance(cur, list) or part >= len(cur):
                n = len(cur) if isinstance(cur, list) else 0
                return f"{where}: {here!r} is not in the file ({n} items)"
            cur = cur[part]
    last = parts[-1]
    if isinstance(last, str):
        if not isinstance(cur, dict):
            return f"{where}: {_format_loc(parts[:-1])!r} is not a mapping"
        cur[last] = value
    else:
        if not isinstance(cur, list) or last >= len(cur):
            n = len(cur) if isinstance(cur, list) else 0
            return f"{where}: {_format_loc(parts)!r} is not in the file ({n} items)"
        cur[last] = value
    return None
