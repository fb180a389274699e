"""Reading scenarios: packaged names, files, YAML text and plain data."""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from tetherswarm.experiments.scenario.checks import (
    _SECTIONS,
    _semantic_errors,
    _valid_sections,
)
from tetherswarm.experiments.scenario.messages import ScenarioFileError, _show
from tetherswarm.experiments.scenario.overrides import _apply_override
from tetherswarm.experiments.scenario.pydantic_errors import _duplicate_keys, _format_error
from tetherswarm.experiments.scenario.schema import Scenario

#: Largest scenario file read [bytes]; anything bigger is not a hand-written scenario.
MAX_FILE_BYTES = 10_000_000


def builtin_scenario_names() -> list[str]:
    """Names of the packaged scenarios (``default``, ``fig8``, ``fig11`` ...), sorted."""
    folder = resources.files("tetherswarm") / "scenarios"
    return sorted(p.name[: -len(".yaml")] for p in folder.iterdir() if p.name.endswith(".yaml"))


def builtin_scenario_path(name: str) -> Path:
    """Path of the packaged scenario ``src/tetherswarm/scenarios/<name>.yaml``.

    Raises
    ------
    ScenarioError
        No packaged scenario of that name.

    >>> builtin_scenario_path("fig11").name
    'fig11.yaml'
    """
    names = builtin_scenario_names()
    if name not in names:
        raise ScenarioFileError(
            name, [f"no built-in scenario of that name (available: {', '.join(names)})"]
        )
    return Path(str(resources.files("tetherswarm") / "scenarios" / f"{name}.yaml"))


def resolve_scenario_path(file: str) -> str:
    """Return ``file`` as given, or the packaged scenario of that name if no such file exists.

    >>> Path(resolve_scenario_path("fig11")).name
    'fig11.yaml'
    """
    if not Path(file).exists() and file in builtin_scenario_names():
        return str(builtin_scenario_path(file))
    return file


def load_scenario(path: str | os.PathLike[str], overrides: Sequence[str] = ()) -> Scenario:
    """Read, overlay and validate a scenario file.

    Parameters
    ----------
    path : str or os.PathLike
        The YAML file.
    overrides : sequence of str
        ``"a.b=value"`` overlays applied before validation, e.g. ``"runs=100"``,
        ``"sensors.n_sensors=6"``, ``"path.configurations[1].theta_deg=30"``; the value is
        parsed as YAML.

    Raises
    ------
    ScenarioError
        With every error found, each located (``swarm.n_robots: must be >= 1, got 0``); the
        message starts with the file name.
    """
    source = os.fspath(path)
    p = Path(source)
    try:
        if p.is_dir():
            raise ScenarioFileError(source, ["is a directory, not a scenario file"])
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ScenarioFileError(
                source, [f"file too large ({size} bytes; at most {MAX_FILE_BYTES})"]
            )
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ScenarioFileError(source, ["no such file"]) from None
    except OSError as exc:
        raise ScenarioFileError(source, [f"cannot be read ({exc.strerror or exc})"]) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        reason = f"not UTF-8 text ({exc.reason} at byte {exc.start})"
        raise ScenarioFileError(source, [reason]) from None
    return scenario_from_text(text, source=source, overrides=overrides, default_name=p.stem)


def scenario_from_text(
    text: str,
    *,
    source: str = "<string>",
    overrides: Sequence[str] = (),
    default_name: str | None = None,
) -> Scenario:
    """Validate a scenario given as YAML text (see :func:`load_scenario`)."""
    if not text.strip() or _only_comments(text):
        raise ScenarioFileError(source, ["the file is empty"])
    errors: list[str] = []
    try:
        data = yaml.safe_load(text)
        errors.extend(_duplicate_keys(yaml.compose(text, Loader=yaml.SafeLoader)))
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        reason = exc.problem or exc.context or "invalid YAML"
        where = f"line {mark.line + 1}: " if mark is not None else ""
        raise ScenarioFileError(source, [f"{where}{reason}"]) from None
    except yaml.reader.ReaderError as exc:
        line = text[: exc.position].count("\n") + 1
        raise ScenarioFileError(
            source,
            [f"line {line}: unacceptable character #x{exc.character:04x} ({exc.reason})"],
        ) from None
    except yaml.YAMLError as exc:  # pragma: no cover - every PyYAML error is one of the above
        raise ScenarioFileError(source, [f"invalid YAML ({exc})"]) from None
    except RecursionError:
        raise ScenarioFileError(source, ["the YAML is nested too deeply"]) from None
    except (ValueError, OverflowError) as exc:  # a scalar PyYAML cannot construct
        raise ScenarioFileError(source, [f"invalid YAML value ({exc})"]) from None
    if data is None:
        raise ScenarioFileError(source, ["the file is empty"])
    if not isinstance(data, dict):
        raise ScenarioFileError(
            source, [f"expected a mapping of sections at the top level, got {_show(data)}"]
        )
    if default_name is not None and "name" not in data:
        data["name"] = default_name
    return scenario_from_data(data, source=source, overrides=overrides, _errors=errors)


def scenario_from_data(
    data: Mapping[str, Any],
    *,
    source: str = "<data>",
    overrides: Sequence[str] = (),
    _errors: Sequence[str] = (),
) -> Scenario:
    """Validate a scenario given as plain data (the result of ``yaml.safe_load``)."""
    errors = list(_errors)
    tree: dict[Any, Any] = copy.deepcopy(dict(data)) if overrides else dict(data)
    for text in overrides:
        problem = _apply_override(tree, text)
        if problem is not None:
            errors.append(problem)
    scenario: Scenario | None = None
    sections: dict[str, Any] = {}
    try:
        scenario = Scenario.model_validate(tree)
        sections = {k: getattr(scenario, k) for k in _SECTIONS}
    except ValidationError as exc:
        failed: set[Any] = set()
        for err in exc.errors(include_url=False):
            errors.append(_format_error(err))
            if err["loc"]:
                failed.add(err["loc"][0])
        sections = _valid_sections(tree, failed)
    except RecursionError:
        errors.append("the data is nested too deeply (or refers to itself)")
    errors.extend(_semantic_errors(sections))
    if errors:
        raise ScenarioFileError(source, errors)
    assert scenario is not None
    scenario._source = source
    return scenario


def _only_comments(text: str) -> bool:
    return all(not ln.strip() or ln.lstrip().startswith("#") for ln in text.splitlines())
