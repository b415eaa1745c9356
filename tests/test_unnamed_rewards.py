"""A model's unnamed reward structure (`rewards ... endrewards`, issue 27): "the expected reward until ...", "the
expected total reward" and their minimum, maximum, bounded and instantaneous forms, emitted as Storm's `R` without a
name. Values against Storm's value of the published property text on the PRISM case studies' own models
(brp with N = 16, MAX = 2; the asynchronous leader election with N = 3, K = 20; read from stormpy's copies), and
against the reference semantics (tests/reference.py) on random trees whose one reward structure is unnamed; the
refusals (no unnamed structure, several structures, a cost bound) located and registered; completion and hover."""

from __future__ import annotations

import random
import re
import textwrap
from pathlib import Path

import pytest
import reference as ref
import stormpy
import stormpy.examples.files

from amarlc.diagnostics import AmarlcError
from amarlc.pipeline import CompileOptions, prepare, verify

# The PRISM case studies' models as stormpy installs them (stormpy/examples/files, not copied into amarlc):
# dtmc/brp.pm is PRISM's prism-examples/dtmcs/brp/brp.pm with one label added ("target", which the tests do not
# use); mdp/leader3.nm is prism-examples/mdps/leader_async/leader3.nm without its reward structure, which
# LEADER_ROUNDS puts back as PRISM publishes it (one unnamed structure counting rounds).
STORMPY_FILES = Path(stormpy.examples.files.testfile_dir)
BRP = (STORMPY_FILES / "dtmc" / "brp.pm").read_text()
LEADER_ROUNDS = """
// reward - expected number of rounds (equals the number of times a process receives a counter)
rewards
	[c12] true : 1;
endrewards
"""
LEADER3 = (STORMPY_FILES / "mdp" / "leader3.nm").read_text() + LEADER_ROUNDS
MODELS = {"brp.pm": BRP, "leader3.nm": LEADER3}
# the published properties (prism-examples/dtmcs/brp/brp.pctl and mdps/leader_async/leader.pctl), as written there
PUBLISHED = {"brp": 'R=? [ F "deadlock" ]', "leader min": 'Rmin=? [ F "elected" ]',
             "leader max": 'Rmax=? [ F "elected" ]', "leader pmin": 'Pmin=? [ F<=K "elected" ]',
             "leader pmax": 'Pmax=? [ F<=K "elected" ]'}


def _storm(model: str, formula: str, folder: Path, constants: str = "") -> float:
    """Storm's value of a published formula in the initial state, straight from stormpy (no amarlc involved)."""
    path = folder / f"published-{model}"
    path.write_text(MODELS[model])
    program = stormpy.parse_prism_program(str(path))
    if constants:
        program, _ = stormpy.instantiate_constants(program, constants)
    prop = stormpy.parse_properties(formula, program)[0]
    built = stormpy.build_model(program, [prop])
    result = stormpy.model_checking(built, prop, only_initial_states=True)
    return float(result[built.initial_states[0]].value)


def _mission(tmp_path: Path, model_text: str, name: str, mission: str) -> Path:
    (tmp_path / name).write_text(model_text)
    (tmp_path / "m.req").write_text(textwrap.dedent(mission).lstrip("\n"))
    return tmp_path / "m.req"


def _check(tmp_path: Path, model_text: str, name: str, mission: str):
    checked = verify(prepare(_mission(tmp_path, model_text, name, mission), CompileOptions()))
    return {r.requirement.id: r for r in checked.results}


def _refused(tmp_path: Path, model_text: str, line: str):
    """The one diagnostic of a mission whose second line is `line`, over `model_text`."""
    path = _mission(tmp_path, model_text, "m.nm", f'mission "m" uses model "m.nm"\n{line}\n')
    with pytest.raises(AmarlcError) as err:
        prepare(path, CompileOptions())
    (d,) = err.value.diagnostics
    return d


# --- the published models ---------------------------------------------------------------------------------------

def test_brp_expected_reward_until_deadlock_is_storms_value_of_the_published_property(tmp_path):
    """brp.pctl's `R=? [ F "deadlock" ]` (N = 16, MAX = 2): the one property of the bounded retransmission protocol
    that could not be said, its reward structure being unnamed."""
    published = PUBLISHED["brp"]
    got = _check(tmp_path, BRP, "brp.pm", """
        mission "brp" uses model "brp.pm" with N = 16, MAX = 2
        B1: What is the expected reward until "deadlock" holds?
        B2: The expected reward until "deadlock" holds shall be at most 1.1.
    """)
    storm = _storm("brp.pm", published, tmp_path, "N=16,MAX=2")
    assert storm == pytest.approx(1.03068804, abs=1e-6)  # as Storm gave it when this test was written
    for rid in ("B1", "B2"):
        assert got[rid].error is None and got[rid].value == pytest.approx(storm, rel=1e-9), rid
        assert got[rid].requirement.formula == 'R=? [F "deadlock"]'
    assert got["B2"].satisfied is True
    assert "the model's reward" in got["B1"].requirement.readback


def test_leader_async_min_and_max_expected_rounds_are_storms_values_of_the_published_properties(tmp_path):
    """leader.pctl's `Rmin=? [ F "elected" ]` and `Rmax=? [ F "elected" ]` (N = 3), and, for K = 20, its
    `Pmin=? [ F<=K "elected" ]` and `Pmax=? [ F<=K "elected" ]` said as "within 20 steps"."""
    got = _check(tmp_path, LEADER3, "leader3.nm", """
        mission "leader" uses model "leader3.nm"
        L1: What is the minimum expected reward until "elected" holds?
        L2: What is the maximum expected reward until "elected" holds?
        L3: Minimise the expected reward until "elected" holds.
        L4: What is the minimum probability that "elected" holds within 20 steps?
        L5: What is the maximum probability that "elected" holds within 20 steps?
    """)
    published = {"L1": PUBLISHED["leader min"], "L2": PUBLISHED["leader max"], "L3": PUBLISHED["leader min"],
                 "L4": PUBLISHED["leader pmin"].replace("<=K", "<=20"),
                 "L5": PUBLISHED["leader pmax"].replace("<=K", "<=20")}
    for rid, formula in published.items():
        storm = _storm("leader3.nm", formula, tmp_path)
        assert got[rid].error is None and got[rid].value == pytest.approx(storm, rel=1e-9), rid
        assert got[rid].requirement.formula == re.sub(r"\[ (.*) \]", r"[\1]", formula), rid
    assert got["L1"].value == pytest.approx(10 / 3, rel=1e-6)  # the published result for N = 3 (PRISM's case study)


# --- every form, against the reference semantics on random trees ------------------------------------------------

FORMS = {  # the reference's kind, the unnamed structure, the question
    "reach": ("reach", "cost", 'What is the {d}expected reward until "p" holds?'),
    "cumulative": ("cumulative", "cost", "What is the {d}expected reward within {k} steps?"),
    "instant": ("instant", "level", "What is the {d}expected reward at step {k}?"),
    "total": ("total", "cost", "What is the {d}expected total reward?"),
    "in_total": ("total", "cost", "What is the {d}expected reward in total?"),
}


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("seed", range(4))
def test_unnamed_wording_matches_the_reference_on_random_trees(tmp_path, form, seed):
    """The English through amarlc and Storm, on a random tree MDP or DTMC whose only reward structure is unnamed
    (the reference's "cost" per action, or "level" per state), against tests/reference.py's expected reward."""
    kind, structure, question = FORMS[form]
    rng = random.Random(2700 + seed)
    mdp = seed % 2 == 0
    tree = ref.random_tree(rng, mdp=mdp)
    direction = rng.choice(["max", "min"]) if mdp else None
    k = rng.randint(1, 3)
    said = {"max": "maximum ", "min": "minimum ", None: ""}[direction]
    got = _check(tmp_path, ref.to_prism(tree, mdp, unnamed=structure), "t.nm", f"""
        mission "tree" uses model "t.nm"
        Q1: {question.format(d=said, k=k)}
    """)["Q1"]
    if kind == "total":  # the leaves loop without a reward: the total is the reward within the tree's depth
        expected = ref.expected_reward(tree, "cumulative", direction, "p", tree.size)
    else:
        expected = ref.expected_reward(tree, kind, direction, "p", k)
    assert got.error is None, got.error
    assert got.requirement.formula.startswith("R" + (direction or "") + "=?"), got.requirement.formula
    if expected == ref.INF:
        assert got.value == float("inf")
    else:
        assert got.value == pytest.approx(float(expected), abs=1e-9), got.requirement.formula


# --- refusals ---------------------------------------------------------------------------------------------------

NAMED_ONLY = """mdp
module m
  s : [0..1] init 0;
  [go] s=0 -> (s'=1);
  [] s=1 -> true;
endmodule
label "done" = s=1;
rewards "energy"
  [go] true : 2;
endrewards
"""
NONE = NAMED_ONLY[:NAMED_ONLY.index("rewards")]
MIXED = NAMED_ONLY + "rewards\n  [go] true : 1;\nendrewards\n"
UNNAMED_ONLY = NONE + "rewards\n  [go] true : 1;\nendrewards\n"


@pytest.mark.parametrize("model, message, hint", [
    (NAMED_ONLY, "names the model's unnamed reward structure, and the model has none", "the expected energy"),
    (NONE, "names the model's unnamed reward structure, and the model has none", "declares no reward structure"),
    (MIXED, "several reward structures (an unnamed one and energy), and 'reward' does not say which",
     "give the unnamed one a name in the model"),
], ids=["named only", "none", "unnamed and named"])
def test_the_unnamed_wording_is_refused_where_it_is_not_one_structure(tmp_path, model, message, hint):
    line = 'R1: What is the minimum expected reward until "done" holds?'
    d = _refused(tmp_path, model, line)
    assert d.code == "E0609" and message in d.message and hint in (d.hint or ""), (d.message, d.hint)
    assert (d.span.line, d.span.column) == (2, line.index("reward until") + 1)


def test_a_named_structure_is_still_said_by_name_beside_an_unnamed_one(tmp_path):
    got = _check(tmp_path, MIXED, "m.nm", """
        mission "m" uses model "m.nm"
        R1: What is the minimum expected energy until "done" holds?
    """)
    assert got["R1"].requirement.formula == 'R{"energy"}min=? [F "done"]' and got["R1"].value == pytest.approx(2)


def test_an_unknown_structure_names_the_unnamed_one_where_it_can_be_said(tmp_path):
    d = _refused(tmp_path, UNNAMED_ONLY, 'R1: What is the minimum expected fuel until "done" holds?')
    assert d.code == "E0603" and d.hint == "its one reward structure is unnamed: say 'the expected reward ...'"
    d = _refused(tmp_path, MIXED, 'R1: What is the minimum expected fuel until "done" holds?')
    assert d.code == "E0603" and d.hint == "its reward structures: energy and an unnamed one"


def test_a_cost_bound_takes_no_unnamed_structure(tmp_path):
    line = 'R1: What is the maximum probability that "done" holds before the reward exceeds 3?'
    d = _refused(tmp_path, UNNAMED_ONLY, line)
    assert d.code == "E0609" and "cost bound" in d.message
    assert (d.span.line, d.span.column) == (2, line.index("reward exceeds") + 1)


def test_a_structure_named_reward_wins_over_the_unnamed_wording(tmp_path):
    model = NAMED_ONLY.replace('"energy"', '"reward"')
    got = _check(tmp_path, model, "m.nm", """
        mission "m" uses model "m.nm"
        R1: What is the minimum expected reward until "done" holds?
    """)
    assert got["R1"].requirement.formula == 'R{"reward"}min=? [F "done"]'


# --- the CLI, explain, completion and hover ------------------------------------------------------------------

def test_explain_shows_the_unnamed_reading_and_the_cli_refuses_with_exit_2(tmp_path):
    from typer.testing import CliRunner

    from amarlc.cli import app

    _mission(tmp_path, UNNAMED_ONLY, "m.nm", 'mission "m" uses model "m.nm"\nR1: What is the maximum expected '
             'total reward?\n')
    out = CliRunner().invoke(app, ["explain", str(tmp_path / "m.req")])
    assert out.exit_code == 0, out.output
    assert "Rmax=? [C]" in out.output and "the expected total amount of the model's reward" in out.output
    _mission(tmp_path, MIXED, "m.nm", 'mission "m" uses model "m.nm"\nR1: What is the maximum expected reward?\n')
    out = CliRunner().invoke(app, ["check", str(tmp_path / "m.req")])
    assert out.exit_code == 2 and "m.req:2:34: error[E0609]" in out.output, out.output
    assert "Traceback" not in out.output


def test_completion_offers_the_unnamed_structure_as_reward_and_hover_explains_it(tmp_path):
    from lsprotocol import types

    from amarlc.lsp import features
    from amarlc.lsp.convert import Lines
    from amarlc.lsp.project import Project

    (tmp_path / "brp.pm").write_text(BRP)
    text = ('mission "brp" uses model "brp.pm" with N = 16, MAX = 2\n'
            'B1: What is the expected reward until "deadlock" holds?\nB2: What is the expected \n')
    project = Project()
    project.root = tmp_path
    path = str(tmp_path / "m.req")
    project.set_buffer(path, text)
    lines = Lines(text)
    index = features.Index(project)
    end = text.index("expected \n") + len("expected ")
    position = types.Position(line=2, character=end - (text.rfind("\n", 0, end) + 1))
    items = features.completion(project, index, path, lines, position).items
    offered = [i for i in items if i.kind == types.CompletionItemKind.Property]
    assert [i.label for i in offered] == ["reward"] and "unnamed reward structure" in offered[0].detail
    hover = features.hover(project, index, path, lines, types.Position(line=1, character=10), {}, [])
    assert 'R=? [F "deadlock"]' in hover.contents.value and "the model's reward" in hover.contents.value


# --- multi-objective queries and trade-offs: the same as the structure given a name ----------------------------

def test_multi_objective_queries_and_a_front_with_policies_are_those_of_the_named_structure(tmp_path):
    """On leader_async, achievability, a constrained optimisation and a trade-off whose policies come from weighted
    sums (amarlc's own reward models, kept off the model that `R` without a name is checked on), each re-checked
    with a requirement over the unnamed structure: every value as with the structure named "cost"."""
    text = LEADER3
    named = re.sub(r"^rewards(\r?)$", r'rewards "cost"\1', text, flags=re.M)
    assert named != text
    body = """
        A1: There is a policy under which the probability that "elected" eventually holds is at least 1 and the
            expected {w} until "elected" is at most 4.
        N1: What is the maximum probability that "elected" holds within 30 steps while the expected {w} within
            30 steps is at most 3?
        R1: The maximum expected {w} until "elected" holds shall be at most 3.4.
        T1: Trade off the expected {w} until "elected" holds against the expected number of steps until
            "elected" holds.
    """
    fronts, values = {}, {}
    for name, model, word in (("unnamed", text, "reward"), ("named", named, "cost")):
        folder = tmp_path / name
        folder.mkdir()
        lines = textwrap.dedent(body.format(w=word)).strip().replace("\n    ", " ")
        (folder / "l.nm").write_text(model)
        (folder / "m.req").write_text(f'mission "leader" uses model "l.nm"\n{lines}\n')
        s = verify(prepare(folder / "m.req", CompileOptions()))
        values[name] = {r.requirement.id: (r.value, r.satisfied, r.error) for r in s.results}
        (front,) = s.fronts
        assert "weighted sums" in front.method and front.vertices, name
        fronts[name] = [(v.values, dict(v.checks)) for v in front.vertices]
    assert values["unnamed"]["A1"][2] is None and values["unnamed"]["A1"][0] is True
    for rid in ("A1", "N1", "R1"):
        got, want = values["unnamed"][rid], values["named"][rid]
        assert got[1:] == want[1:] and got[0] == pytest.approx(want[0], rel=1e-6), rid
    assert len(fronts["unnamed"]) == len(fronts["named"])
    for (v, checks), (w, named_checks) in zip(fronts["unnamed"], fronts["named"]):
        assert v == pytest.approx(w, rel=1e-6) and checks.keys() == named_checks.keys()
        assert checks["R1"] == (pytest.approx(named_checks["R1"][0]), named_checks["R1"][1])


def test_storms_own_labels_init_and_deadlock_are_conditions_over_a_model(tmp_path):
    """Storm labels every model it builds with "init" and "deadlock" (brp.pctl names the latter); other unknown
    labels are still refused."""
    got = _check(tmp_path, NAMED_ONLY, "m.nm", """
        mission "m" uses model "m.nm"
        Q1: What is the maximum probability that "deadlock" eventually holds?
        Q2: What is the minimum probability that "init" always holds?
    """)
    assert got["Q1"].requirement.formula == 'Pmax=? [F "deadlock"]' and got["Q1"].value == 0  # s=1 loops
    assert got["Q2"].requirement.formula == 'Pmin=? [G "init"]' and got["Q2"].value == 0
    d = _refused(tmp_path, NAMED_ONLY, 'Q1: What is the maximum probability that "deadlocked" eventually holds?')
    assert d.code == "E0603" and d.message == 'the model has no label "deadlocked"' and d.hint == "its labels: done"
