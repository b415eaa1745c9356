"""results.json, pareto.json and a run's run.json, summary.json and evaluation.json each carry their format and
validate against their JSON Schema (shipped beside the module that writes them, as masks.json's is): the
examples' outputs, through the command line and the library; a document that breaks its promise does not."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers import EXAMPLES, ROOT

jsonschema = pytest.importorskip("jsonschema")

SCHEMAS = {
    "results.json": (ROOT / "amarlc" / "report" / "results.schema.json", "amarlc-results/1"),
    "pareto.json": (ROOT / "amarlc" / "report" / "pareto.schema.json", "amarlc-pareto/1"),
    "run.json": (ROOT / "amarlc" / "experiments" / "run.schema.json", "amarlc-run/1"),
    "summary.json": (ROOT / "amarlc" / "experiments" / "summary.schema.json", "amarlc-summary/1"),
    "evaluation.json": (ROOT / "amarlc" / "experiments" / "evaluation.schema.json", "amarlc-evaluation/1"),
    "masks.json": (ROOT / "amarlc" / "masks" / "schema.json", "amarlc-masks/1"),
}


def validator(name: str):
    path, _ = SCHEMAS[name]
    schema = json.loads(path.read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_every_schema_is_a_schema_of_its_format():
    for name, (path, fmt) in SCHEMAS.items():
        schema = json.loads(path.read_text(encoding="utf-8"))
        jsonschema.Draft202012Validator.check_schema(schema)
        assert schema["title"] == fmt and schema["properties"]["format"] == {"const": fmt}, name
        assert fmt in (ROOT / "docs" / "files.md").read_text(encoding="utf-8"), f"docs/files.md does not name {fmt}"


def test_the_schemas_ship_in_the_package():
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert '"amarlc.report" = ["*.schema.json"]' in pyproject
    assert '"amarlc.experiments" = ["*.schema.json"]' in pyproject


def _valid(name: str, doc: dict) -> None:
    v = validator(name)
    errors = sorted(v.iter_errors(doc), key=str)
    assert not errors, f"{name}: {errors[0]}"
    assert doc["format"] == SCHEMAS[name][1]
    with pytest.raises(jsonschema.ValidationError):  # the schema is not vacuous: a wrong format, a stray key
        jsonschema.validate(dict(doc, format=doc["format"][:-1] + "2"), v.schema)
    if v.schema.get("additionalProperties") is False:
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(dict(doc, unexpected=1), v.schema)


@pytest.mark.parametrize("mission", ["search-rescue/mission.req", "knuth-yao/mission.req", "shared-coin/mission.req"])
def test_the_examples_documents_validate(mission, compiled_example):
    from amarlc.report.documents import pareto_document, results_document

    s = compiled_example(mission)
    _valid("results.json", json.loads(json.dumps(results_document(s))))
    if s.front is not None:
        _valid("pareto.json", json.loads(json.dumps(pareto_document(s.front))))


@pytest.mark.slow
def test_a_compiled_folder_and_a_run_folder_validate(tmp_path, cli):
    out, run = tmp_path / "out", tmp_path / "run"
    mission = EXAMPLES / "search-rescue" / "mission.req"
    result = cli("compile", str(mission), "-o", str(out), "--no-storm-check", "--no-pictures")
    assert result.exit_code == 0, result.output
    for name in ("results.json", "pareto.json"):
        _valid(name, json.loads((out / name).read_text()))
    _valid("masks.json", json.loads((out / "masks" / "masks.json").read_text()))
    result = cli("train", str(mission), "--masks", str(out), "--episodes", "30", "--seeds", "2", "-o", str(run))
    assert result.exit_code == 0, result.output
    assert cli("evaluate", str(run), "--episodes", "20").exit_code == 0
    for name in ("run.json", "summary.json", "evaluation.json"):
        _valid(name, json.loads((run / name).read_text()))
    # and a run without masks, through the library
    import amarlc.api as amarlc

    free = amarlc.train(amarlc.read(mission), mode="none", episodes=30, seeds=1, out=tmp_path / "free",
                        progress=False)
    amarlc.evaluate(free, 20)
    for name in ("run.json", "summary.json", "evaluation.json"):
        _valid(name, json.loads(Path(free.folder / name).read_text()))
