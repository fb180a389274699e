"""The published scenario format: JSON Schema and docs/SCENARIO_FORMAT.md, from the models."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest
import yaml

from tetherswarm.cli import main
from tetherswarm.experiments.scenario import builtin_scenario_names, builtin_scenario_path
from tetherswarm.experiments.scenario_format import json_schema, markdown

from .test_scenario import MALFORMED

DOC = Path(__file__).resolve().parents[2] / "docs" / "SCENARIO_FORMAT.md"

#: The malformed files of test_scenario whose errors are about keys, types and ranges, which a
#: JSON Schema can express. The others (a self-intersecting polygon, a landmark inside an
#: obstacle, the robot count, duplicate YAML keys, NaN ...) are rules between fields or of
#: YAML itself, left to `tetherswarm validate`.
SCHEMA_LEVEL = (
    "negative counts",
    "unknown keys",
    "wrong types",
    "neither configurations nor generator, and no world",
    "bad vertices and bad bounds shape",
    "events out of range, and a bad event beside them",
    "generator that cannot work",
    "top level not a mapping",
    "numbers YAML reads as text, and out of range",
)


@pytest.fixture(scope="module")
def validator():
    schema = json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_the_committed_doc_is_the_generated_one() -> None:
    assert DOC.read_text() == markdown(), "regenerate: tetherswarm schema --markdown --out " + str(
        DOC.relative_to(DOC.parents[1])
    )


@pytest.mark.parametrize("name", builtin_scenario_names())
def test_the_schema_accepts_every_shipped_scenario(validator, name: str) -> None:
    data = yaml.safe_load(builtin_scenario_path(name).read_text())
    errors = [e.message for e in validator.iter_errors(data)]
    assert errors == []


@pytest.mark.parametrize("case", SCHEMA_LEVEL)
def test_the_schema_rejects_the_malformed_files_of_its_level(validator, case: str) -> None:
    (text,) = [t for name, t, _ in MALFORMED if name == case]
    assert not validator.is_valid(yaml.safe_load(text))


def test_every_listed_case_exists() -> None:
    assert set(SCHEMA_LEVEL) <= {name for name, _, _ in MALFORMED}


def test_the_cli_prints_the_schema(capsys, tmp_path: Path) -> None:
    assert main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out) == json_schema()
    out = tmp_path / "doc.md"
    assert main(["schema", "--markdown", "--out", str(out)]) == 0
    assert out.read_text() == markdown()
