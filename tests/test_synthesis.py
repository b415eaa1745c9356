"""The Pareto front of safe abstract policies: vertices, policies, re-verification, selection, report."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from helpers import EXAMPLES

from amarlc import storm
from amarlc.pipeline import CompileOptions, prepare, verify
from amarlc.synthesis.dichotomic import FrontBuilder
from amarlc.synthesis.front import StormScalarisation


@pytest.fixture(scope="module")
def search_rescue():
    return verify(prepare(EXAMPLES / "search-rescue" / "mission.req", CompileOptions(storm_check=True)))


@pytest.mark.slow
def test_search_rescue_front_selection_and_routes(search_rescue):
    f = search_rescue.front
    points = sorted((v.values["goal"], round(v.values["risk"], 9)) for v in f.vertices)
    assert points == [(4, 0.2), (5, 0.3), (6, 0.5)]
    chosen = f.vertex(f.selected)
    assert chosen.values == pytest.approx({"goal": 4, "risk": 0.2})  # the thesis's policy: 4 flags at 20 % risk
    moves = search_rescue.policies[f.selected].moves
    routes = sorted(tuple([s[0].source] + [x.target for x in s]) for s in moves.values() if s)
    assert routes == [("S", "B"), ("S", "D", "E", "F")]
    assert search_rescue.exit_code == 0


def test_every_vertex_is_on_storms_curve(search_rescue):
    for v in search_rescue.front.vertices:
        assert v.storm_check.status == "on Storm's curve", v.storm_check
        assert v.storm_check.storm == pytest.approx(v.storm_check.vertex, abs=2e-3)


def test_every_requirement_is_rechecked_on_the_induced_chain(search_rescue):
    ids = {r.id for r in search_rescue.mission.requirements if r.checked}
    for v in search_rescue.front.vertices:
        assert set(v.checks) == ids
        assert v.checks["mission"] == (pytest.approx(1.0), True)
        assert v.safe == (v.values["risk"] <= 0.2 + 1e-9)


def test_randomised_optimum_is_reported(search_rescue):
    r = search_rescue.front.randomised
    assert r.hull == pytest.approx(4) and r.storm == pytest.approx(4, abs=1e-3)


def test_storms_cross_checks_are_asked_for_not_waited_on(cli, tmp_path):
    """Without --storm-check nothing waits on Storm's multi-objective cross-checks: no vertex is checked against
    Storm's curve and the randomised optimum is the vertices' hull alone (the values are the same as with it,
    test_randomised_optimum_is_reported); with --storm-check both are asked."""
    from amarlc.synthesis.front import NOT_ASKED

    result = cli("compile", EXAMPLES / "search-rescue" / "mission.req", "-o", tmp_path / "o", "--no-pictures")
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "o" / "pareto.json").read_text())
    assert all(v["storm_check"] == {} for v in doc["vertices"])
    assert doc["randomised"]["storm"] == NOT_ASKED and doc["randomised"]["hull"] == pytest.approx(4)
    assert "Storm's curve" not in result.output
    assert "randomised policies could reach goal 4 (the vertices' convex hull; --storm-check asks Storm too)" \
        in result.output
    asked = cli("pareto", EXAMPLES / "search-rescue" / "mission.req", "--storm-check")
    assert asked.exit_code == 0, asked.output
    assert "on Storm's curve" in asked.output and "randomised policies could reach goal 4 (Storm: 4)" in asked.output


@pytest.mark.slow
def test_front_is_complete_against_a_weight_grid(search_rescue):
    """Dichotomic search finds every supported vertex: no weight of a fine grid finds another one."""
    c = search_rescue
    program = storm.parse_prism(c.prism_text)
    from amarlc.pipeline import parse_requirements

    props = parse_requirements(c.mission, program)
    built = storm.build_for_policies(program, props)
    builder = FrontBuilder(StormScalarisation(c.mission, set(c.prepared.source.encoded.moves), built, program, props))
    found = {(v.values["goal"], round(v.values["risk"], 9)) for v in c.front.vertices}
    for w in np.linspace(0.02, 0.98, 25):
        v = builder.solve((w, 1 - w))
        assert (v.values["goal"], round(v.values["risk"], 9)) in found


@pytest.mark.slow
def test_compile_writes_the_synthesis_outputs(cli, tmp_path):
    out = tmp_path / "sr"
    result = cli("compile", EXAMPLES / "search-rescue" / "mission.req", "-o", out, "--no-storm-check")
    assert result.exit_code == 0, result.output
    assert "selected: P3 (deploy)" in result.output
    pareto = json.loads((out / "pareto.json").read_text())
    assert [o["name"] for o in pareto["objectives"]] == ["goal", "risk"]
    assert pareto["objectives"][1] == {"name": "risk", "formula": 'R{"risk"}min=? [F "done"]', "direction": "min"}
    assert pareto["constraints"] == ['P>=1 [F "done"]']
    assert pareto["selected"] == "P3"
    for v in pareto["vertices"]:
        assert set(v) >= {"values", "weights", "policy"}
        doc = json.loads((out / "policies" / f"{v['policy']}.json").read_text())
        assert doc["requirements"]["mission"]["satisfied"] is True
        assert doc["readable"] and doc["partition"]
    results = json.loads((out / "results.json").read_text())
    assert results["policy"]["selected"] == "P3" and results["policy"]["verdict"] == "deploy"
    report = (out / "report.md").read_text()
    assert "Verdict: **deploy policy P3**" in report and "r2: S -> D -> E -> F" in report
    for picture in ("pareto.png", "pareto.svg", "routes.png", "routes.svg"):
        assert (out / picture).stat().st_size > 1000


@pytest.mark.slow
def test_the_front_can_be_rechecked_from_the_published_formulas(tmp_path, cli):
    """pareto.json's formulas are Storm syntax over model.prism: Storm's multi(...) reproduces each vertex."""
    out = tmp_path / "sr"
    cli("compile", EXAMPLES / "changed-search-rescue" / "mission.req", "-o", out, "--no-storm-check")
    pareto = json.loads((out / "pareto.json").read_text())
    program = storm.parse_prism((out / "model.prism").read_text())
    built = storm.build_for_policies(program, [storm.parse_property(program, o["formula"])
                                               for o in pareto["objectives"]])
    for v in pareto["vertices"]:
        query = (f'multi(R{{"risk"}}min=? [F "done"], P>=0.999999 [F "done"], '
                 f'R{{"goal"}}>={v["values"]["goal"] - 1e-6} [F "done"])')
        assert storm.numerical_multi(built, program, query, 60) == pytest.approx(v["values"]["risk"], abs=2e-3)


@pytest.mark.slow
def test_do_not_deploy(cli, tmp_path):
    result = cli("compile", EXAMPLES / "map-b" / "mission-unreachable.req", "-o", tmp_path / "o", "--no-storm-check")
    assert result.exit_code == 1
    assert "DO NOT DEPLOY" in result.output
    assert "R1 cannot be met by any policy" in result.output and "best value any policy reaches is 0.12" in result.output
    assert "the closest policy is P5 (battery 56, risk 0.12)" in result.output
    doc = json.loads((tmp_path / "o" / "results.json").read_text())
    assert doc["policy"]["verdict"] == "do not deploy" and doc["policy"]["selected"] is None
    assert "**do not deploy**" in (tmp_path / "o" / "report.md").read_text()


@pytest.mark.slow
def test_heterogeneous_partition_sends_the_shielded_robot_into_the_centre(compiled_example):
    c = compiled_example("map-c/mission.req")  # about 20 s
    part = c.policies[c.front.selected].partition
    assert "p6" in part["h1"] and "p6" not in part["l1"] + part["l2"]


def test_damage_makes_the_policy_an_automaton_over_outcomes(mission):
    m = mission("""
        locations a b c
        cost battery
        agent r0 at a
        agents may stop
        route a -> b: battery 1, damage 0.2
        route a -> c: battery 5
        route c -> b: battery 5
    """, """
        G1: b shall be visited.
        T1: Trade off battery against risk.
    """)
    c = verify(prepare(m, CompileOptions(storm_check=False)))
    cheap = min(c.front.vertices, key=lambda v: v.values["battery"])
    assert cheap.values["battery"] == 1  # straight through the damaging route
    policy = c.policies[cheap.id]
    assert not policy.deterministic_run
    (after, probability, outcome, rest), = policy.tree.branches
    assert probability == pytest.approx(0.2) and "r0 damaged on a -> b" in outcome
    assert rest.end == "done"  # b is visited even by a damaged robot, so the mission completes
    doc = __import__("amarlc.synthesis.policy", fromlist=["policy_document"]).policy_document(policy)
    assert len(doc["automaton"]) >= 3 and doc["run"]["branches"][0]["probability"] == pytest.approx(0.2)


def test_three_objectives(mission):
    m = mission("""
        locations a b c d
        cost battery
        cost time
        agent r0 at a
        route a -> b: battery 1, time 5, risk 0.1
        route a -> c: battery 3, time 1, risk 0.1
        route a -> d: battery 3, time 3
        route b -> d: battery 1, time 1
        route c -> d: battery 1, time 1
    """, """
        G1: d shall be visited.
        T1: Trade off battery against time and risk.
    """)
    c = verify(prepare(m, CompileOptions(storm_check=False)))
    points = {tuple(round(v.values[k], 9) for k in ("battery", "time", "risk")) for v in c.front.vertices}
    assert points == {(2, 6, 0.1), (4, 2, 0.1), (3, 3, 0)}
    for a, b in itertools.permutations(points, 2):
        assert not all(x <= y for x, y in zip(a, b))


def test_no_trade_off_means_no_front(mission):
    m = mission("""
        locations a b
        agent r0 at a
        route a -> b
    """, "G1: b shall be visited.\n")
    c = verify(prepare(m, CompileOptions()))
    assert c.front is None


@pytest.mark.slow
def test_pareto_command(cli):
    result = cli("pareto", EXAMPLES / "changed-search-rescue" / "mission.req", "--no-storm-check")
    assert result.exit_code == 0
    assert "* P1    6     0.2" in result.output and "r2: S -> A -> C -> E -> F" in result.output
    as_json = cli("pareto", EXAMPLES / "changed-search-rescue" / "mission.req", "--no-storm-check", "--json")
    assert json.loads(as_json.output)["selected"] == "P1"


@pytest.mark.slow
def test_infiltration_selects_the_thesis_policy(compiled_example):
    """Thesis section 4.3.2: seven flags, detection risk at most 0.3; robot three through h3 and h5 to C and I."""
    c = compiled_example("infiltration/mission.req")
    chosen = c.front.vertex(c.front.selected)
    assert chosen.values["goal"] == 7 and chosen.values["risk"] == pytest.approx(0.2)
    routes = sorted(" ".join([s[0].source] + [x.target for x in s]) for s in c.policies[chosen.id].moves.values())
    assert routes == ["A B A", "A B C I", "A E G H"]
    assert c.front.randomised.hull == pytest.approx(8)  # what randomisation would buy at risk 0.3


@pytest.mark.slow
def test_pictures_leave_matplotlib_as_they_found_it(mission):
    """Library code draws on its own figures: a notebook's backend and rcParams are untouched."""
    import matplotlib

    from amarlc.pipeline import output_files

    m = mission("""
        locations a b c
        cost battery
        agent r0 at a
        route a -> b: battery 1, risk 0.1
        route a -> c: battery 3
        route c -> b: battery 1
    """, """
        G1: b shall be visited.
        T1: Trade off battery against risk.
    """)
    backend, params = matplotlib.get_backend(), dict(matplotlib.rcParams)
    files = output_files(verify(prepare(m, CompileOptions(storm_check=False))))
    assert {"graph.svg", "pareto.svg", "routes.svg"} <= set(files)
    assert matplotlib.get_backend() == backend and dict(matplotlib.rcParams) == params
    again = output_files(verify(prepare(m, CompileOptions(storm_check=False))))
    assert all(files[k] == again[k] for k in files if k.endswith((".png", ".svg")))
