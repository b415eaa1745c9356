"""Models with several initial states: a requirement holds only if it holds in every one (the first
initial state passing is not enough), on both engines; questions report the least and the greatest
value, and each initial state's value where the engine gives them."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from amarlc import storm
from amarlc.cli import app
from amarlc.pipeline import CompileOptions, prepare, verify

# From s=0 the goal is reached with probability 0.5 at best (0.8 from s=1, 0 from s=4); the first
# initial state Storm lists is s=0 or s=1 depending on its order, so the test does not rely on it.
MODEL = """mdp
module m
  s : [0..4];
  [a] s=0 -> 0.5:(s'=2) + 0.5:(s'=3);
  [b] s=0 -> 1:(s'=3);
  [a] s=1 -> 0.8:(s'=2) + 0.2:(s'=3);
  [a] s=4 -> 1:(s'=3);
  [a] s=2 | s=3 -> 1:(s'=s);
endmodule
init s=0 | s=1 | s=4 endinit
label "goal" = s=2;
rewards "cost" [a] s<2 : 1; [b] true : 2; endrewards
"""

MISSION = """mission "several starts" uses model "m.prism"

Q1: What is the maximum probability that "goal" eventually holds?
B1: The maximum probability that "goal" eventually holds shall be at least 0.4.
B2: The maximum probability that "goal" eventually holds shall be at most 0.6.
B3: The maximum probability that "goal" eventually holds shall be at most 0.9.
"""


@pytest.fixture
def mission(tmp_path):
    (tmp_path / "m.prism").write_text(MODEL)
    (tmp_path / "mission.req").write_text(MISSION)
    return tmp_path / "mission.req"


def _storm_values(path, formula):
    """Storm's own value in each initial state, on the sparse engine, without amarlc in between."""
    mf = storm.load_model_file(str(path), {})
    prop = storm.parse_property(mf.description, formula)
    built = storm.build(mf.description, [prop])
    import stormpy
    result = stormpy.model_checking(built.model, prop, only_initial_states=True)
    return sorted(float(result[s].value) if hasattr(result[s], "value") else float(result[s])
                  for s in built.model.initial_states)


@pytest.mark.parametrize("engine", ["sparse", "dd"])
def test_a_requirement_holds_only_in_every_initial_state(mission, engine):
    checked = verify(prepare(mission, CompileOptions(engine=engine)))
    got = {r.requirement.id: r for r in checked.results}
    each = _storm_values(mission.parent / "m.prism", 'Pmax=? [F "goal"]')
    assert each == pytest.approx([0.0, 0.5, 0.8])
    # B1 (at least 0.4) holds from s=0 and s=1 but fails from s=4; B2 (at most 0.6) fails from s=1
    assert got["B1"].satisfied is False and got["B1"].value == pytest.approx(0.0)
    assert got["B2"].satisfied is False and got["B2"].value == pytest.approx(0.8)
    assert got["B3"].satisfied is True
    assert got["Q1"].satisfied is None and got["Q1"].value is None  # no single value to report
    q1 = got["Q1"].initial
    assert (q1.count, q1.least, q1.greatest) == (3, pytest.approx(0.0), pytest.approx(0.8))
    if engine == "sparse":
        assert sorted(q1.values) == pytest.approx(each)
    assert [w.code for w in checked.checked.warnings] == ["W0602"]
    assert checked.exit_code == 1


def test_results_json_and_the_cli_say_so(mission):
    out = mission.parent / "out"
    result = CliRunner().invoke(app, ["compile", str(mission), "-o", str(out)])
    assert result.exit_code == 1, result.output
    assert "warning[W0602]" in result.output and "3 initial states" in result.output
    doc = json.loads((out / "results.json").read_text())
    q1 = next(r for r in doc["requirements"] if r["id"] == "Q1")
    assert q1["value"] is None
    assert q1["initial_states"]["count"] == 3
    assert sorted(q1["initial_states"]["values"]) == pytest.approx([0.0, 0.5, 0.8])
    assert q1["initial_states"]["least"] == pytest.approx(0.0)
    assert q1["initial_states"]["greatest"] == pytest.approx(0.8)


def test_one_initial_state_is_unchanged(tmp_path):
    (tmp_path / "m.prism").write_text(MODEL.replace("init s=0 | s=1 | s=4 endinit", "init s=1 endinit"))
    (tmp_path / "mission.req").write_text(MISSION)
    checked = verify(prepare(tmp_path / "mission.req", CompileOptions()))
    got = {r.requirement.id: r for r in checked.results}
    assert got["Q1"].value == pytest.approx(0.8) and got["Q1"].initial is None
    assert checked.checked.warnings == ()


def test_a_pctl_filter_is_computed_not_silently_ignored(tmp_path):
    """stormpy.model_checking evaluates the formula inside filter(...) and ignores the filter: it was refused
    (E0605); amarlc now aggregates the per-state values itself. The reachable states s=0,1,4 (initial), 2, 3 have
    Pmax [F goal] = 0.5, 0.8, 0, 1, 0: the average is 0.46, which no initial state has. Other filters stay
    refused."""
    (tmp_path / "m.prism").write_text(MODEL)
    text = ('mission "f" uses model "m.prism"\nF1: PCTL filter(avg, Pmax=? [F "goal"], true)\n'
            'F2: PCTL filter(min, Pmax=? [F "goal"], "init")\n')
    (tmp_path / "mission.req").write_text(text)
    got = {r.requirement.id: r for r in verify(prepare(tmp_path / "mission.req", CompileOptions())).results}
    assert got["F1"].value == pytest.approx(0.46) and got["F2"].value == pytest.approx(0.0)
    (tmp_path / "mission.req").write_text('mission "f" uses model "m.prism"\n'
                                          'F1: PCTL filter(forall, Pmax>=0.5 [F "goal"], true)\n')
    result = CliRunner().invoke(app, ["check", str(tmp_path / "mission.req")])
    assert result.exit_code == 2 and "error[E0605]" in result.output and "mission.req:2:17" in result.output


def test_the_dd_engine_says_it_cannot_compute_a_conditional_probability(tmp_path):
    # (Storm computes conditional probabilities on MDPs with one initial state only)
    (tmp_path / "m.prism").write_text(MODEL.replace("init s=0 | s=1 | s=4 endinit", "init s=1 endinit"))
    (tmp_path / "mission.req").write_text('mission "c" uses model "m.prism"\n'
                                          'C1: PCTL Pmax=? [F "goal" || F s>=2]\n')
    checked = verify(prepare(tmp_path / "mission.req", CompileOptions(engine="dd")))
    assert checked.results[0].error and "--engine sparse" in checked.results[0].error
    sparse = verify(prepare(tmp_path / "mission.req", CompileOptions(engine="sparse")))
    assert sparse.results[0].error is None and sparse.results[0].value == pytest.approx(0.8)


def test_an_infinite_expected_number_of_steps_is_explained(tmp_path):
    (tmp_path / "m.prism").write_text("dtmc\nmodule m s : [0..2] init 0; [] s=0 -> 0.5:(s'=1) + 0.5:(s'=2);"
                                      " [] s>0 -> 1:(s'=s); endmodule\nlabel \"goal\" = s=1;\n")
    (tmp_path / "mission.req").write_text('mission "i" uses model "m.prism"\n'
                                          'T1: What is the expected number of steps until "goal" holds?\n')
    r = verify(prepare(tmp_path / "mission.req", CompileOptions())).results[0]
    assert r.value == float("inf")
    assert any("reached with probability 0.5" in n and "number of steps" in n for n in r.notes), r.notes
