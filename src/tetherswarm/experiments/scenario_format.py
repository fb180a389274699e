"""The scenario format, published: a JSON Schema and ``docs/SCENARIO_FORMAT.md``, both generated.

Both come from the pydantic models of :mod:`tetherswarm.experiments.scenario` (the same models
that validate a file), so neither can drift from what :func:`load_scenario` accepts at the
level of keys, types and ranges. Rules between fields (an obstacle that must not hold the
home base, as many robots as ``swarm.n_robots`` ...) stay with ``tetherswarm validate``.
"""

from __future__ import annotations

import json
from typing import Any

#: ``$id`` of the published schema (its version follows the scenario format).
SCHEMA_ID = "https://tetherswarm.invalid/schema/scenario/1.json"

_DIALECT = "https://json-schema.org/draft/2020-12/schema"
_MAGNITUDE = 1e9


def json_schema() -> dict[str, Any]:
    """Return the JSON Schema (draft 2020-12) of a scenario file, from the pydantic models."""
    from tetherswarm.experiments.scenario import Scenario

    schema = Scenario.model_json_schema()
    return {
        "$schema": _DIALECT,
        "$id": SCHEMA_ID,
        **{k: v for k, v in schema.items() if k != "title"},
        "title": "tetherswarm scenario",
    }


def schema_text() -> str:
    """Return :func:`json_schema` as the text ``tetherswarm schema`` prints."""
    return json.dumps(json_schema(), indent=2, sort_keys=False) + "\n"


# --- Markdown --------------------------------------------------------------------------------
def _ref_name(node: dict[str, Any]) -> str | None:
    ref = node.get("$ref")
    return ref.rsplit("/", 1)[-1] if isinstance(ref, str) else None


def _type(node: dict[str, Any], sections: dict[str, str]) -> str:
    name = _ref_name(node)
    if name is not None:
        return f"[`{sections[name]}`](#{_anchor(sections[name])})"
    if "anyOf" in node:
        parts = [p for p in node["anyOf"] if p.get("type") != "null"]
        text = " or ".join(_type(p, sections) for p in parts)
        return text + (" or null" if len(parts) < len(node["anyOf"]) else "")
    if "enum" in node:
        return " \\| ".join(f"`{json.dumps(v)}`" for v in node["enum"])
    if "const" in node:
        return f"`{json.dumps(node['const'])}`"
    kind = node.get("type")
    if kind == "array":
        if "prefixItems" in node:
            return "[" + ", ".join(_type(p, sections) for p in node["prefixItems"]) + "]"
        return "list of " + _type(node.get("items", {}), sections)
    if kind == "object":
        extra = node.get("additionalProperties")
        if isinstance(extra, dict):
            return "map of string to " + _type(extra, sections)
        return "object"
    return str(kind or "any")


def _constraints(node: dict[str, Any]) -> str:
    out = []
    for key, sign in (("minimum", "≥"), ("exclusiveMinimum", ">"), ("maximum", "≤"),
                      ("exclusiveMaximum", "<")):  # fmt: skip
        if key in node and abs(float(node[key])) != _MAGNITUDE:
            out.append(f"{sign} {node[key]:g}")
    if "minItems" in node and "prefixItems" not in node:
        out.append(f"at least {node['minItems']} items")
    if "minLength" in node:
        out.append(f"at least {node['minLength']} character(s)")
    for part in node.get("anyOf", []):
        text = _constraints(part)
        if text:
            out.append(text)
    items = node.get("items")
    if isinstance(items, dict) and "$ref" not in items:
        inner = _constraints(items)
        if inner:
            out.append(f"each {inner}")
    return ", ".join(out)


def _plain(text: str) -> str:
    """Docstring markup as Markdown: ``x`` -> `x`, :class:`~a.b.C` -> `C`."""
    import re

    text = re.sub(r":[a-z]+:`~?([\w.]+)`", lambda m: f"`{m.group(1).rsplit('.', 1)[-1]}`", text)
    return text.replace("``", "`")


def _anchor(title: str) -> str:
    return "".join(c for c in title.lower() if c.isalnum() or c in "-_ ").replace(" ", "-")


def _sections(schema: dict[str, Any]) -> dict[str, str]:
    """Each model's dotted path in a file, by first appearance (depth first)."""
    defs = schema.get("$defs", {})
    found: dict[str, str] = {}

    def visit(node: Any, path: str) -> None:
        if isinstance(node, dict):
            name = _ref_name(node)
            if name is not None:
                if name not in found:
                    found[name] = path
                    visit(defs[name], path)
                return
            for key, value in node.get("properties", {}).items():
                visit(value, f"{path}.{key}" if path else key)
            for key in ("anyOf", "prefixItems"):
                for part in node.get(key, []):
                    visit(part, path)
            if isinstance(node.get("items"), dict):
                visit(node["items"], f"{path}[]")
            if isinstance(node.get("additionalProperties"), dict):
                visit(node["additionalProperties"], f"{path}.KEY")

    visit(schema, "")
    return found


def _table(node: dict[str, Any], sections: dict[str, str]) -> list[str]:
    required = set(node.get("required", []))
    lines = ["| key | type | default | allowed |", "|---|---|---|---|"]
    for key, prop in node.get("properties", {}).items():
        if key in required:
            default = "required"
        elif "default" in prop:
            default = f"`{json.dumps(prop['default'])}`"
        else:
            default = "the section's defaults"
        lines.append(f"| `{key}` | {_type(prop, sections)} | {default} | {_constraints(prop)} |")
    return lines


def markdown() -> str:
    """``docs/SCENARIO_FORMAT.md``: every section of a scenario file, from :func:`json_schema`."""
    schema = json_schema()
    sections = _sections(schema)
    defs = schema.get("$defs", {})
    out = [
        "# Scenario files — the format",
        "",
        "<!-- Generated by `tetherswarm schema --markdown` from the scenario models "
        "(tetherswarm.experiments.scenario); do not edit: a test compares this file with "
        "the generated text. -->",
        "",
        "A scenario is a YAML file (or the name of a built-in one, `scenarios/`). "
        "`tetherswarm schema` prints the same rules as a JSON Schema (draft 2020-12) that "
        "an editor can use to check and complete scenario YAML (e.g. the YAML language "
        "server: `# yaml-language-server: $schema=scenario.schema.json` as the first line). "
        "Rules between fields — an obstacle must not hold the home base or a landmark, "
        "`robots` must have `swarm.n_robots` rows, events must name existing sensors and "
        "configurations, the path must fit the world — are checked by "
        "`tetherswarm validate`, which reports every error with its location.",
        "",
        "Units: millimetres, and degrees where a key ends in `_deg` (`_deg2`: square "
        "degrees, `_deg_per_m`: degrees per metre). Every number must be finite and within "
        "±1e9 (written 1.0e3, not 1e3, which YAML reads as text). Unknown keys "
        "are errors. `--set key.path=value` overrides any key on the command line.",
        "",
        "## The file",
        "",
        *_table(schema, sections),
    ]
    for name, path in sections.items():
        node = defs[name]
        description = _plain(" ".join(node.get("description", "").split()))
        out += ["", f"## {path}", "", f"{description} (`{name}`)", "", *_table(node, sections)]
    return "\n".join(out) + "\n"
