"""The two encodings agree; PRISM and JANI agree; the thesis layout reproduces Appendix A."""

from __future__ import annotations

import json
import re

import pytest
from helpers import EXAMPLES

from amarlc import storm
from amarlc.encode.emit import emit_jani
from amarlc.pipeline import CompileOptions, output_files, parse_requirements, prepare, verify

SMALL = [
    EXAMPLES / "search-rescue" / "mission.req",
    EXAMPLES / "search-rescue" / "mission-map.req",
    EXAMPLES / "changed-search-rescue" / "mission.req",
    EXAMPLES / "map-b" / "mission.req",
]


def results(path, encoding):
    compiled = verify(prepare(path, CompileOptions(encoding=encoding, policies=False)))
    return compiled, {r.requirement.id: r.value for r in compiled.results}


@pytest.mark.slow
@pytest.mark.parametrize("path", SMALL, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_compact_and_thesis_encodings_give_the_same_values(path):
    compact, a = results(path, "compact")
    thesis, b = results(path, "thesis")
    assert a.keys() == b.keys()
    for key in a:
        assert a[key] == pytest.approx(b[key], abs=1e-6), key
    assert compact.stats.states <= thesis.stats.states


@pytest.mark.slow
def test_routes_and_map_versions_of_search_rescue_agree():
    _, routes = results(EXAMPLES / "search-rescue" / "mission.req", "compact")
    _, grid = results(EXAMPLES / "search-rescue" / "mission-map.req", "compact")
    assert routes == grid


@pytest.mark.slow
@pytest.mark.parametrize("path", SMALL[:1] + SMALL[2:], ids=lambda p: p.parent.name)
@pytest.mark.parametrize("encoding", ["compact", "thesis"])
def test_prism_and_jani_models_agree(path, encoding):
    compiled = verify(prepare(path, CompileOptions(encoding=encoding, policies=False)))
    jani = storm.parse_jani(emit_jani(compiled.prepared.source.encoded.ir, "test"))
    checked = [r for r in compiled.results if r.requirement.checked]
    props = [storm.parse_property(jani, r.requirement.formula) for r in checked]
    built = storm.build(jani, props)
    assert (built.stats.states, built.stats.transitions, built.stats.choices) == (
        compiled.stats.states, compiled.stats.transitions, compiled.stats.choices)
    for prop, res in zip(props, checked):
        assert storm.check(built, prop).value == pytest.approx(res.value, abs=1e-9), res.requirement.id


@pytest.mark.slow
def test_thesis_encoding_of_map_a_has_the_state_count_of_appendix_a():
    """13,277,741 reachable states: what Storm reports for the thesis's own Listing A.1."""
    compiled = prepare(EXAMPLES / "map-a" / "mission.req", CompileOptions(encoding="thesis", engine="dd"))
    program = storm.parse_prism(compiled.prism_text)
    props = parse_requirements(compiled.mission, program)
    built = storm.build(program, props, engine="dd", dd_memory_mb=1024)
    assert built.stats.states == 13_277_741


def test_thesis_layout_of_map_a_matches_listing_a1():
    text = prepare(EXAMPLES / "map-a" / "mission.req", CompileOptions(encoding="thesis")).prism_text
    assert "const int N = 4;" in text
    assert "r0 : [0..7] init 1;" in text and "r1 : [0..7] init 2;" in text
    for i in range(8):
        assert f"visits{i} : [0..N] init 0;" in text or f"visits{i} : [0..4] init 0;" in text
    # Listing A.1 lines 24 and 122: a move, and a risky move with its reward
    assert "[r0_p0_p1] !finished & r0 = 0 & visits1 < N -> (r0'=1) & (visits1'=visits1 + 1);" in text
    assert "[r1_p3_p4] true : 0.2;" in text
    done = next(line for line in text.splitlines() if line.strip().startswith("[done]"))
    assert all(f"visits{i} >= 3" in done for i in range(8))
    assert "!(r0 = 3 | r0 = 4)" in done and "!(r1 = 3 | r1 = 4)" in done


def test_compact_encoding_merges_the_two_map_a_robots():
    text = prepare(EXAMPLES / "map-a" / "mission.req", CompileOptions()).prism_text
    assert "robot_1 : [0..7] init 1;" in text and "robot_2 : [0..7] init 2;" in text
    assert "[robot_p3_p4]" in text


def _normalised(files):
    """Timings are the only content that may differ between runs."""
    out = {}
    for name, data in files.items():
        if name == "results.json":
            doc = json.loads(data)
            doc["model"]["build_seconds"] = 0
            for r in doc["requirements"]:
                r["check_seconds"] = 0
            data = json.dumps(doc, sort_keys=True)
        elif name == "pareto.json":
            doc = json.loads(data)
            doc["seconds"] = 0
            for v in doc["vertices"]:
                v["storm_check"].pop("seconds", None)
            data = json.dumps(doc, sort_keys=True)
        elif name == "report.md":
            data = re.sub(r"in [0-9.]+ s", "in _ s", data)
        out[name] = data
    return out


@pytest.mark.slow
def test_outputs_are_deterministic():
    path = EXAMPLES / "search-rescue" / "mission-map.req"
    a = output_files(verify(prepare(path, CompileOptions())))
    b = output_files(verify(prepare(path, CompileOptions())))
    assert sorted(a) == ["graph.json", "graph.png", "graph.svg", "masks/masks.json", "masks/masks.npz",
                         "model.jani", "model.prism", "pareto.json", "pareto.png", "pareto.svg", "policies/P1.json", "policies/P2.json", "policies/P3.json",
                         "properties.props", "report.md", "results.json", "routes.png", "routes.svg"]
    assert _normalised(a) == _normalised(b)


@pytest.mark.slow
def test_generated_files_say_what_produced_them():
    files = output_files(verify(prepare(SMALL[0], CompileOptions(policies=False))))
    assert files["model.prism"].startswith("// Search and rescue (compact encoding)\n// Generated by amarlc")
    assert "// locations: 0 = S, 1 = A" in files["model.prism"]
    props = files["properties.props"]
    assert '// G1: At least 4 of the 6 flags shall be collected.\n' in props
    assert '\n"G1": Pmax=? [F "G1"];\n' in props
    jani = json.loads(files["model.jani"])
    assert jani["metadata"]["author"].startswith("amarlc")


DAMAGE_DOMAIN = """domain "damage"
locations a b c d
cost battery
agent type robot
agent r1: robot at a
agent r2: robot at b
agents may stop
route a -> b: battery 2
route b -> a: battery 2
route a -> c: battery 5, risk 0.1, damage 0.2
route c -> d: battery 1
route d -> c: battery 1, damage 0.05
"""

DAMAGE_MISSION = """mission "damage" uses "damage.domain"
G1: Every location shall be visited at least once.
R1: Minimise the expected battery until the mission is over.
R2: What is the maximum expected risk until the mission is over?
R3: What is the maximum probability that eventually the mission is complete?
R4: No robot shall ever be damaged with probability at least 0.5.
R5: What is the minimum probability that the mission is over within 6 steps?
"""


def test_dd_engine_answers_rewards_until_the_mission_is_over(write):
    """The dd engine used to fail on every formula that names the mission's end ("Cannot translate the given
    expression, because it contains the variable 'stuck' for which no DD counterpart is known": the "end" and
    "stuck" labels name a PRISM formula, which Storm's dd builder does not substitute); it now gives the sparse
    engine's values on a domain with damage."""
    write("damage.domain", DAMAGE_DOMAIN)
    path = write("m.req", DAMAGE_MISSION)
    sparse = verify(prepare(path, CompileOptions(engine="sparse", policies=False)))
    dd = verify(prepare(path, CompileOptions(engine="dd", policies=False)))
    a = {r.requirement.id: r for r in sparse.results}
    b = {r.requirement.id: r for r in dd.results}
    assert a.keys() == b.keys()
    for key in a:
        assert b[key].error is None, (key, b[key].error)
        assert b[key].value == pytest.approx(a[key].value, abs=1e-6), key
    assert a["R3"].value < 1  # damage makes completion uncertain


def test_dd_engine_substitutes_a_user_models_formulas_in_labels(write):
    """A user's PRISM model whose label names a formula, checked with both engines."""
    write("f.prism", """mdp
module m
  s : [0..3] init 0;
  [a] s=0 -> 1/2:(s'=1) + 1/2:(s'=2);
  [b] s=0 -> 1:(s'=3);
  [] s>0 -> 1:(s'=s);
endmodule
formula high = s >= 2;
label "high" = high & s < 3;
rewards "r"
  [a] true : 2;
  [b] true : 1;
endrewards
""")
    path = write("m.req", 'mission "f" uses model "f.prism"\nQ1: What is the maximum probability that "high" '
                 'eventually holds?\nQ2: What is the minimum expected r until "high" holds?\n')
    for engine in ("sparse", "dd"):
        got = {r.requirement.id: r for r in verify(prepare(path, CompileOptions(engine=engine))).results}
        assert got["Q1"].error is None and got["Q1"].value == pytest.approx(0.5), engine
        assert got["Q2"].value == float("inf"), engine  # no policy reaches "high" surely
