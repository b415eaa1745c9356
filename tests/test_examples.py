"""Every bundled example compiles, and gives the figures its README states."""

from __future__ import annotations

import json

import pytest
from helpers import EXAMPLES

from amarlc.pipeline import CompileOptions, prepare, verify

# (mission, states with the compact encoding, {requirement: value})
EXPECTED = [
    ("search-rescue/mission.req", 35_800, {"R1": 0.2, "R2": 33, "R3": 6, "R4": 1}),
    ("search-rescue/mission-map.req", 35_800, {"R1": 0.2, "R2": 33, "R3": 6, "R4": 1}),
    ("changed-search-rescue/mission.req", 45_951, {"R1": 0.1, "R2": 36, "R3": 6, "R4": 1}),
    ("map-b/mission.req", 96_262, {"R1": 0.12, "R2": 38, "R3": 0.12}),
    ("map-c/mission.req", 118_033, {"R1": 0.045, "R2": 14.5, "R3": 0.045}),
    ("infiltration/mission.req", 392_296, {"R1": 0.15, "R2": 0.15, "R3": 9}),
]


@pytest.mark.slow
@pytest.mark.parametrize("mission, states, values", EXPECTED, ids=[e[0] for e in EXPECTED])
def test_example_figures(mission, states, values):
    compiled = verify(prepare(EXAMPLES / mission, CompileOptions(policies=False)))
    assert compiled.stats.states == states
    got = {r.requirement.id: r for r in compiled.results}
    for rid, value in values.items():
        assert got[rid].value == pytest.approx(value), rid
    for goal in ("mission", "G1", "R1"):
        assert got[goal].satisfied is True
    assert compiled.exit_code == 0


def test_every_example_mission_is_covered():
    missions = {str(p.relative_to(EXAMPLES)) for p in EXAMPLES.glob("*/*.req")}
    covered = {e[0] for e in EXPECTED} | {"map-a/mission.req", "map-c/mission-3-visits.req",
                                          "knuth-yao/mission.req", "shared-coin/mission.req",  # test_user_models
                                          "map-b/mission-unreachable.req",  # test_synthesis
                                          "warehouse/mission.req"}  # test_stochastic_synthesis
    assert missions == covered


def test_map_a_and_the_full_map_c_mission_parse_and_encode():
    """Too large to check in CI (see their READMEs), but they must compile up to the model."""
    for mission in ("map-a/mission.req", "map-c/mission-3-visits.req"):
        compiled = prepare(EXAMPLES / mission, CompileOptions())
        assert "module mission" in compiled.prism_text


@pytest.mark.slow
def test_compile_writes_every_output(cli, tmp_path):
    out = tmp_path / "sr"
    result = cli("compile", EXAMPLES / "search-rescue" / "mission.req", "-o", out, "--no-policies")
    assert result.exit_code == 0, result.output
    assert "5 hold, 0 fail, 2 queries" in result.output  # mission, G1, G2, R1, R4 hold; R2, R3 are queries
    names = sorted(p.name for p in out.iterdir())
    assert names == [".amarlc-output", "graph.json", "graph.png", "graph.svg", "model.jani", "model.prism",
                     "properties.props", "report.md", "results.json"]
    doc = json.loads((out / "results.json").read_text())
    assert set(doc["model"]) >= {"states", "transitions", "choices", "engine", "encoding", "build_seconds"}
    assert doc["model"]["states"] == 35_800
    for r in doc["requirements"]:
        assert set(r) >= {"id", "text", "formula", "value", "satisfied", "check_seconds"}
    graph = json.loads((out / "graph.json").read_text())
    assert {n["id"] for n in graph["nodes"]} == {"S", "A", "B", "C", "D", "E", "F"}
    assert len(graph["links"]) == 12
    assert (out / "graph.png").read_bytes()[:4] == b"\x89PNG"
    # a second run replaces the folder
    again = cli("compile", EXAMPLES / "search-rescue" / "mission.req", "-o", out)
    assert again.exit_code == 0


def test_check_json_and_exit_code_of_a_failing_requirement(cli, write):
    write("d.domain", """
        locations a b
        agent r0 at a
        route a -> b: risk 0.3
    """)
    mission = write("m.req", """
        mission "t" uses "d.domain"
        G1: b shall be visited.
        R1: PCTL Pmax<=0.5 [F "done"]
        R2: PCTL R{"risk"}min=? [F "done"]
    """)
    result = cli("check", mission, "--json")
    assert result.exit_code == 1
    doc = json.loads(result.output)
    by_id = {r["id"]: r for r in doc["requirements"]}
    assert by_id["R1"]["satisfied"] is False and by_id["R1"]["value"] is False
    assert by_id["R2"]["satisfied"] is None and by_id["R2"]["value"] == pytest.approx(0.3)
    assert doc["summary"] == {"satisfied": 2, "failed": 1, "queries": 1, "errors": 0}


@pytest.mark.parametrize("mission", sorted(str(p.relative_to(EXAMPLES)) for p in EXAMPLES.glob("*/*.req")))
def test_every_example_explains_and_every_formula_parses_in_storm(mission, cli):
    """explain translates and has Storm parse every formula of every example (no model is built)."""
    result = cli("explain", EXAMPLES / mission)
    assert result.exit_code == 0, result.output
    assert "reads:" in result.output


def test_no_raw_pctl_left_in_the_examples():
    for path in EXAMPLES.glob("*/*.req"):
        assert "PCTL" not in path.read_text(), path


def test_explain_json(cli):
    result = cli("explain", EXAMPLES / "search-rescue" / "mission.req", "--json")
    assert result.exit_code == 0
    doc = json.loads(result.output)
    r1 = next(r for r in doc["requirements"] if r["id"] == "R1")
    assert r1["formula"] == 'R{"risk"}min=? [F "done"]'
    assert r1["policies"] == "there is a policy" and r1["bound"] == {"op": "<=", "value": 0.2}
    r4 = next(r for r in doc["requirements"] if r["id"] == "R4")
    assert r4["pattern"] == "existence" and r4["probability_reading"] == "over the whole run"
    assert r4["readback"].startswith("there is a policy under which, with probability at least 0.9, within 40 steps")


@pytest.mark.parametrize("mission", sorted(str(p.relative_to(EXAMPLES)) for p in EXAMPLES.glob("*/*.req")))
def test_properties_file_holds_exactly_the_checked_queries_and_storm_parses_it(mission):
    """properties.props parses in Storm against model.prism (or the user's model), and its properties are
    exactly the requirements amarlc checks, with the formulas it checks."""
    from amarlc import storm

    compiled = prepare(EXAMPLES / mission, CompileOptions())
    description = compiled.description()  # the user's model, or the generated PRISM text, as Storm parses it
    names = storm.property_names(description, compiled.properties_text)
    checked = [r.id for r in compiled.mission.requirements if r.checked]
    assert names == checked
    for r in compiled.mission.requirements:
        if not r.checked:
            assert f'"{r.id}":' not in compiled.properties_text


def test_the_docs_say_which_example_domains_can_damage_a_robot():
    """docs/encoding.md says every example domain but the warehouse's (the stochastic example) is without damage
    probabilities (the search engine's domains): true only while no other declares `damage` on a route."""
    from amarlc.front.domain_builder import read_domain
    from amarlc.front.mission import read_mission

    text = " ".join((EXAMPLES.parent / "docs" / "encoding.md").read_text().split())
    assert ("In a domain without damage probabilities (no route says `damage p`; every example domain but the "
            "warehouse's: maps A-C, infiltration and search and rescue,") in text
    damaging = set()
    for path in sorted(EXAMPLES.glob("*/*.domain")):
        domain = read_domain(path).domain
        if domain is not None and domain.has_damage:
            damaging.add(path.name)
    assert damaging == {"warehouse.domain"}
    for name in ("infiltration", "search-rescue", "map-a", "map-b", "map-c"):
        mission = read_mission(EXAMPLES / name / "mission.req").mission
        assert mission is not None and not mission.domain.has_damage, name

