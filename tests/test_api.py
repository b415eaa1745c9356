"""amarlc.api, the public API (docs/api.md): every documented name is exported and nothing else; a mission read
from a path, from text, against a domain path, value or text gives the same mission; mistakes raise located
diagnostics; the values the API returns are the pipeline's (its masks are the file's), show themselves as HTML
and print nothing; the public surface is clean under mypy --strict."""

from __future__ import annotations

import contextlib
import io
import json
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest
from helpers import EXAMPLES, ROOT

import amarlc.api as amarlc

API_DOC = ROOT / "docs" / "api.md"
SEARCH_RESCUE = EXAMPLES / "search-rescue"


def documented() -> set[str]:
    """The names docs/api.md documents: its `### \\`name\\`` headings."""
    return set(re.findall(r"^### `([A-Za-z_][A-Za-z_0-9]*)`", API_DOC.read_text(encoding="utf-8"), re.M))


def test_every_documented_name_is_exported_and_nothing_else():
    names = documented()
    assert {"read", "explain", "check", "train", "evaluate", "Results", "AmarlcError", "MaskTable"} <= names
    assert set(amarlc.__all__) == names
    namespace: dict = {}
    exec("from amarlc.api import *", namespace)
    namespace.pop("__builtins__")
    assert set(namespace) == names
    for name in names:
        assert getattr(amarlc, name) is namespace[name]


def test_the_public_values_are_frozen():
    import dataclasses

    for name in ("Explanation", "Results", "Front", "Policy", "Run", "Evaluation", "Comparison"):
        cls = getattr(amarlc, name)
        assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen, name


def test_the_package_is_typed():
    assert (ROOT / "amarlc" / "py.typed").exists()
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert '"amarlc" = ["py.typed"]' in pyproject


# --- reading ----------------------------------------------------------------------------------------------------


def _same(a: amarlc.Mission, b: amarlc.Mission) -> None:
    assert a.name == b.name
    assert [(r.id, r.formula, r.readback) for r in a.requirements] == [(r.id, r.formula, r.readback)
                                                                         for r in b.requirements]
    assert [loc.name for loc in a.domain.locations] == [loc.name for loc in b.domain.locations]
    assert _routes(a) == _routes(b)


def _routes(m: amarlc.Mission) -> list:
    return [(r.source, r.target, r.attributes, r.overrides) for r in m.domain.routes]


def test_a_mission_from_text_reads_as_the_file(monkeypatch):
    from_file = amarlc.read(SEARCH_RESCUE / "mission.req")
    text = (SEARCH_RESCUE / "mission.req").read_text(encoding="utf-8")
    _same(amarlc.read(SEARCH_RESCUE / "mission.req", text=text), from_file)
    monkeypatch.chdir(SEARCH_RESCUE)  # text alone: mission.req in the current folder
    _same(amarlc.read(text=text), from_file)


def test_a_mission_against_a_domain_path_value_or_text(tmp_path):
    """The domain the mission names (which does not exist here) replaced by a file elsewhere, a Domain value, a
    text: the same mission each time; a text that differs gives a different domain."""
    reference = amarlc.read(SEARCH_RESCUE / "mission.req")
    text = (SEARCH_RESCUE / "mission.req").read_text(encoding="utf-8").replace('"search-rescue.domain"',
                                                                             '"elsewhere.domain"')
    at = tmp_path / "mission.req"
    with pytest.raises(amarlc.AmarlcError):
        amarlc.read(at, text=text)  # elsewhere.domain does not exist
    _same(amarlc.read(at, text=text, domain=SEARCH_RESCUE / "search-rescue.domain"), reference)
    _same(amarlc.read(at, text=text, domain=reference.domain), reference)
    domain_text = (SEARCH_RESCUE / "search-rescue.domain").read_text(encoding="utf-8")
    _same(amarlc.read(at, text=text, domain_text=domain_text), reference)
    cheaper = amarlc.read(at, text=text, domain_text=domain_text.replace("route S -> B: battery 8",
                                                                         "route S -> B: battery 3"))
    assert _routes(cheaper) != _routes(reference)


def test_mistakes_raise_located_diagnostics_every_one(tmp_path):
    text = ('mission "m" uses "search-rescue.domain"\n'
            "G1: At least 4 of the 6 flagz shall be collected.\n"
            "R1: The expected risk until the mission is complete shall be at most 0.2.\n"
            "R2: The expected battry until the mission is complete shall be at most 90.\n")
    with pytest.raises(amarlc.AmarlcError) as err:
        amarlc.read(SEARCH_RESCUE / "typo.req", text=text)
    diagnostics = err.value.diagnostics
    assert len(diagnostics) >= 2  # every independent error at once
    for d in diagnostics:
        assert d.span is not None and d.span.file.endswith("typo.req") and d.span.line in (2, 4)
        assert re.fullmatch(r"E\d{4}", d.code)
    assert "typo.req:2:" in err.value.rendered() and "typo.req:4:" in err.value.rendered()
    with pytest.raises(amarlc.AmarlcError) as err:
        amarlc.read(tmp_path / "missing.req")
    assert err.value.diagnostics[0].code == "E0001"
    with pytest.raises(amarlc.AmarlcError) as err:
        amarlc.read(SEARCH_RESCUE / "x.req", text='mission "m" uses "search-rescue.domain"\nG1: blah\n',
                    domain_text="domain \"d\"\nlocations S A\nroute S -> Q\n")
    assert any(d.span is not None and d.span.file.endswith("search-rescue.domain") for d in err.value.diagnostics)


def test_explain_is_the_commands_explanation(cli):
    mission = amarlc.read(SEARCH_RESCUE / "mission.req")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        explanation = amarlc.explain(mission)
        page = explanation._repr_html_()
    assert out.getvalue() == ""
    result = cli("explain", str(SEARCH_RESCUE / "mission.req"), "--json")
    assert json.loads(result.stdout) == json.loads(json.dumps(explanation.document()))
    assert cli("explain", str(SEARCH_RESCUE / "mission.req")).stdout.strip() == str(explanation).strip()
    assert amarlc.explain(SEARCH_RESCUE / "mission.req").document() == explanation.document()  # a file, read
    rows = explanation.rows()
    assert [r["id"] for r in rows] == [r.id for r in mission.requirements]
    for r in mission.requirements:
        assert f"<td style='text-align:left'>{r.id}</td>" in page


# --- checking, the front, the policy, the masks --------------------------------------------------------------------


@pytest.fixture(scope="module")
def search_rescue():
    """The search-and-rescue example checked through the API (Storm; without the curve check)."""
    mission = amarlc.read(SEARCH_RESCUE / "mission.req")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        results = amarlc.check(mission, storm_check=False)
    assert out.getvalue() == ""
    return mission, results


@pytest.mark.slow
def test_check_gives_the_pipelines_results(search_rescue, compiled_example):
    from amarlc.report.documents import results_document

    mission, results = search_rescue
    reference = compiled_example("search-rescue/mission.req")
    ours, theirs = results.document(), results_document(reference)
    for doc in (ours, theirs):
        doc["model"].pop("build_seconds")
        for r in doc["requirements"]:
            r.pop("check_seconds")
    assert ours == theirs
    assert results.holds
    assert [r.requirement.id for r in results.requirements] == [r.id for r in mission.requirements]
    front = results.front
    assert front is not None and front.selected == reference.front.selected
    assert front.values() == {v.id: {o.name: float(v.values[o.name]) for o in reference.front.objectives}
                              for v in reference.front.vertices}
    assert results.policy.routes == {a: list(p) for a, p in reference.policies[front.selected].partition.items()}


@pytest.mark.slow
def test_masks_in_memory_are_the_written_files(search_rescue, tmp_path):
    from amarlc.masks import load

    _, results = search_rescue
    table = results.masks()
    folder = results.write(tmp_path / "out")
    written = load(folder / "masks" / "masks.json")
    assert table.document == written.document
    for name, array in written.arrays().items():
        np.testing.assert_array_equal(table.arrays()[name], array)
    assert set(results.files()) == {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()
                                    and p.name != ".amarlc-output"}
    with pytest.raises(amarlc.AmarlcError) as err:  # the same promises as compile -o: an input is never replaced
        results.write(SEARCH_RESCUE)
    assert err.value.diagnostics[0].code == "E0003"


@pytest.mark.slow
def test_no_masks_is_an_error_with_its_code(search_rescue):
    mission, _ = search_rescue
    results = amarlc.check(mission, policies=False)
    assert results.front is None and results.policy is None
    with pytest.raises(amarlc.AmarlcError) as err:
        results.masks()
    assert err.value.diagnostics[0].code == "E0805"


@pytest.mark.slow
def test_the_results_show_themselves(search_rescue):
    _, results = search_rescue
    page = results._repr_html_()
    for r in results.requirements:
        assert f"<td style='text-align:left'>{r.requirement.id}</td>" in page
    front_page = results.front._repr_html_()
    assert "<svg" in front_page and front_page.count("<tr>") == len(results.front.vertices) + 1
    policy_page = results.policy._repr_html_()
    assert "<svg" in policy_page
    for agent, route in results.policy.routes.items():
        assert " → ".join(route) in policy_page
    assert [r["id"] for r in results.rows()] == [r.requirement.id for r in results.requirements]
    pandas = pytest.importorskip("pandas")
    frame = results.to_pandas()
    assert isinstance(frame, pandas.DataFrame) and list(frame["id"]) == [r["id"] for r in results.rows()]
    assert list(results.front.to_pandas()["policy"]) == list(results.front.vertices)


# --- learning ----------------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_train_and_evaluate_give_the_runs_metrics_as_arrays(search_rescue, tmp_path, capfd):
    from amarlc.experiments import run as runs

    mission, results = search_rescue
    capfd.readouterr()
    run = amarlc.train(mission, masks=results, episodes=60, seeds=2, out=tmp_path / "run", progress=False)
    baseline = amarlc.train(mission, mode="none", episodes=60, seeds=2, progress=False)
    evaluation = amarlc.evaluate(run, episodes=50)
    comparison = amarlc.compare(evaluation, baseline)
    pages = [run._repr_html_(), evaluation._repr_html_(), comparison._repr_html_()]
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # nothing printed unasked
    seeds, metrics, columns = runs.load_metrics(tmp_path / "run")
    assert run.metrics.shape == (2, 60, len(columns)) and run.columns == tuple(columns)
    np.testing.assert_array_equal(run.metrics, metrics)
    assert run.summary == json.loads((tmp_path / "run" / "summary.json").read_text())
    assert evaluation.metrics.shape == (2, 50, len(columns))
    assert evaluation.summary == json.loads((tmp_path / "run" / "evaluation.json").read_text())
    # the masks keep the verified risk bound (0.2) in every episode; the baseline does not know it
    assert run.curve("risk").max() <= 0.2 + 1e-9
    assert evaluation.curve("risk").max() <= 0.2 + 1e-9
    rows = comparison.rows()
    assert [r["run"] for r in rows] == ["iql (masks strict)", "iql (no masks)"]
    assert all("<table>" in p for p in pages) and "data:image/png;base64," in pages[0]
    folder = baseline.folder
    assert folder.exists()
    del baseline, comparison
    import gc

    gc.collect()
    assert not folder.exists()  # a run without `out` lives in a temporary folder, removed with it


@pytest.mark.slow
def test_training_shows_a_progress_bar_on_stderr_only_when_asked(search_rescue, capfd):
    mission, results = search_rescue
    capfd.readouterr()
    amarlc.train(mission, masks=results, episodes=20, seeds=1)
    out, err = capfd.readouterr()
    assert out == ""
    try:
        import tqdm  # noqa: F401
    except ImportError:
        assert err == ""
    else:
        assert "training" in err and "episode" in err  # tqdm.auto: a widget in a notebook, stderr here


@pytest.mark.slow
def test_the_command_line_checks_through_the_same_functions(search_rescue, cli):
    """`amarlc check --json` and the library's check with the command's options give the same results.json."""
    mission, _ = search_rescue
    result = cli("check", str(SEARCH_RESCUE / "mission.req"), "--json")
    ours = json.loads(json.dumps(amarlc.check(mission, policies=False, masks=False).document()))
    theirs = json.loads(result.stdout)
    for doc in (ours, theirs):
        doc["model"].pop("build_seconds")
        for r in doc["requirements"]:
            r.pop("check_seconds")
    assert ours == theirs


@pytest.mark.slow
def test_the_public_surface_is_clean_under_mypy():
    mypy = shutil.which("mypy", path=str(ROOT / ".venv" / "bin")) or shutil.which("mypy")
    if mypy is None:
        pytest.importorskip("mypy")
    result = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--follow-imports=silent",
                             "--ignore-missing-imports", "--no-incremental", "amarlc/api.py",
                             "tests/typing/api_client.py"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
