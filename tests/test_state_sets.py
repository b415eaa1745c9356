"""The least, greatest and average value over a set of states (Storm's filters min, max, avg over the initial
states, every reachable state, or the reachable states where a condition holds), against stormpy's own value in
each state of the published formula, the states picked and the aggregate taken here (not by amarlc): on the
Knuth-Yao die, the shared coin (K = 2), a model with three initial states and a small domain; and the located
errors. tests/semantics_wider.py ("over_states") checks the same on random trees against the reference semantics."""

from __future__ import annotations

import json
import shutil
import textwrap

import pytest
import stormpy
from helpers import EXAMPLES, SMALL_DOMAIN
from test_ctmc import MODEL as QUEUE

from amarlc import storm
from amarlc.diagnostics import AmarlcError
from amarlc.options import CompileOptions
from amarlc.pipeline import prepare
from amarlc.report.documents import requirement_entry
from amarlc.report.terminal import explanation_text
from amarlc.verify import verify

DIE = 'mission "die" uses model "die.prism"'
COIN = 'mission "coin" uses model "coin.prism" with K = 2'
THREE = """
mdp
module m
  x : [0..4];
  [a] x=0 -> 0.5:(x'=3) + 0.5:(x'=4);
  [b] x=0 -> (x'=4);
  [a] x=1 -> 0.25:(x'=3) + 0.75:(x'=4);
  [a] x=2 -> (x'=4);
  [] x>=3 -> true;
endmodule
init x<=2 endinit
label "goal" = x=3;
"""


def _mission(tmp_path, header: str, lines: list[str], model: tuple[str, str] | None = None):
    for example in ("knuth-yao", "shared-coin"):
        for f in (EXAMPLES / example).glob("*.prism"):
            shutil.copy(f, tmp_path / f.name)
    if model is not None:
        (tmp_path / model[0]).write_text(model[1])
    (tmp_path / "m.req").write_text(header + "\n" + "\n".join(lines) + "\n")
    return tmp_path / "m.req"


def _checked(tmp_path, header, lines, model=None, engine="auto"):
    checked = verify(prepare(_mission(tmp_path, header, lines, model), CompileOptions(engine=engine)))
    return {r.requirement.id: r for r in checked.results}, checked


def _storm_per_state(path, constants: dict, formula: str) -> tuple[list[dict], list[float], list[int]]:
    """Storm's value of `formula` in every reachable state (stormpy directly), with each state's valuation and the
    initial states. The model is built with a second property, so that no target is made absorbing, and its size
    is checked against the model built for no property at all (every reachable state)."""
    mf = storm.load_model_file(path, constants)
    props = stormpy.parse_properties(f"{formula}; true", mf.description)
    m = stormpy.build_model(mf.description, [], options=stormpy.BuilderOptions(props, build_full=True))
    assert m.nr_states == stormpy.build_model(mf.description).nr_states
    values = list(stormpy.model_checking(m, props[0], only_initial_states=False).get_value_vector())
    valuations = [json.loads(str(m.state_valuations.to_json(s))) for s in range(m.nr_states)]
    return valuations, values, list(m.initial_states)


def _aggregate(op: str, values: list[float]) -> float:
    return {"min": min, "max": max, "avg": lambda v: sum(v) / len(v)}[op](values)


def test_the_die_over_reachable_states_and_states_where(tmp_path):
    got, _ = _checked(tmp_path, DIE, [
        'F1: What is the minimum, over all reachable states, of the probability that "done" eventually holds?',
        "F2: What is the average, over all states where {s < 7}, of the probability that {s = 7 & d = 6} eventually "
        "holds?",
        "F3: What is the maximum, over all the states where {s > 0 & s < 7}, of the probability that {s = 7 & d = 6} "
        "eventually holds?",
        'F4: What is the mean, over all reachable states, of the expected coin_flips until "done" holds?',
    ])
    die = tmp_path / "die.prism"
    vals, done, _ = _storm_per_state(die, {}, 'P=? [F "done"]')
    assert got["F1"].value == pytest.approx(min(done)) == pytest.approx(1)
    assert got["F1"].state_set.count == len(vals) == 13
    vals, six, _ = _storm_per_state(die, {}, "P=? [F s=7 & d=6]")
    below = [v for x, v in zip(vals, six) if x["s"] < 7]
    assert got["F2"].value == pytest.approx(_aggregate("avg", below)) and got["F2"].state_set.count == len(below) == 7
    inner = [v for x, v in zip(vals, six) if 0 < x["s"] < 7]
    assert got["F3"].value == pytest.approx(max(inner)) == pytest.approx(2 / 3)
    vals, flips, _ = _storm_per_state(die, {}, 'R{"coin_flips"}=? [F "done"]')
    assert got["F4"].value == pytest.approx(_aggregate("avg", flips))
    assert got["F2"].requirement.formula == "filter(avg, P=? [F (s = 7 & d = 6)], (s < 7))"


def test_a_bounded_value_over_the_initial_states(tmp_path):
    got, _ = _checked(tmp_path, DIE, [
        "B1: The average, over all initial states, of the probability that {s = 7 & d = 6} eventually holds shall be "
        "at least 0.5.",
        "B2: The average, over all initial states, of the probability that {s = 7 & d = 6} eventually holds shall be "
        "at most 0.2.",
        'B3: The least, over all states where {s = 3}, of the expected coin_flips until "done" holds shall be at most '
        "2.",
    ])
    _, six, inits = _storm_per_state(tmp_path / "die.prism", {}, "P=? [F s=7 & d=6]")
    assert got["B1"].value == pytest.approx(six[inits[0]]) == pytest.approx(1 / 6)
    assert got["B1"].satisfied is False and got["B2"].satisfied is True
    vals, flips, _ = _storm_per_state(tmp_path / "die.prism", {}, 'R{"coin_flips"}=? [F "done"]')
    at3 = [v for x, v in zip(vals, flips) if x["s"] == 3]
    assert got["B3"].value == pytest.approx(min(at3)) == pytest.approx(7 / 3) and got["B3"].satisfied is False


def test_the_shared_coin(tmp_path):
    got, _ = _checked(tmp_path, COIN, [
        'C1: What is the average, over all states where {coin1 = 1}, of the maximum probability that "finished" and '
        '"all_coins_equal_1" eventually hold?',
        'C2: What is the maximum, over all reachable states, of the maximum expected steps until "finished" holds?',
        'C3: What is the minimum, over all states where "agree", of the minimum probability that "finished" and '
        '"all_coins_equal_1" eventually hold?',
    ])
    coin = tmp_path / "coin.prism"
    vals, best, _ = _storm_per_state(coin, {"K": "2"}, 'Pmax=? [F "finished" & "all_coins_equal_1"]')
    ones = [v for x, v in zip(vals, best) if x["coin1"] == 1]
    assert got["C1"].value == pytest.approx(_aggregate("avg", ones)) and got["C1"].state_set.count == len(ones)
    vals, steps, _ = _storm_per_state(coin, {"K": "2"}, 'R{"steps"}max=? [F "finished"]')
    assert got["C2"].value == pytest.approx(max(steps)) and got["C2"].state_set.count == len(vals)
    vals, worst, _ = _storm_per_state(coin, {"K": "2"}, 'Pmin=? [F "finished" & "all_coins_equal_1"]')
    agree = [v for x, v in zip(vals, worst) if x["coin1"] == x["coin2"]]
    assert got["C3"].value == pytest.approx(min(agree))


def test_three_initial_states(tmp_path):
    """One aggregate over the initial states (not one value per initial state): 0.5, 0.25 and 0 at the best."""
    got, _ = _checked(tmp_path, 'mission "three" uses model "three.prism"', [
        'I1: What is the minimum, over all initial states, of the maximum probability that "goal" eventually holds?',
        'I2: What is the maximum, over all initial states, of the maximum probability that "goal" eventually holds?',
        'I3: What is the average, over all initial states, of the maximum probability that "goal" eventually holds?',
        'I4: What is the average, over all initial states, of the minimum probability that "goal" eventually holds?',
    ], model=("three.prism", THREE))
    _, best, inits = _storm_per_state(tmp_path / "three.prism", {}, 'Pmax=? [F "goal"]')
    _, worst, _ = _storm_per_state(tmp_path / "three.prism", {}, 'Pmin=? [F "goal"]')
    at = [best[s] for s in inits]
    assert sorted(at) == pytest.approx([0, 0.25, 0.5])
    assert (got["I1"].value, got["I2"].value, got["I3"].value) == pytest.approx((min(at), max(at), sum(at) / 3))
    assert got["I4"].value == pytest.approx(sum(worst[s] for s in inits) / 3) == pytest.approx(1 / 12)
    assert got["I3"].state_set.count == 3 and got["I3"].initial is None


def test_on_a_domain_against_storm_per_state(tmp_path):
    (tmp_path / "small.domain").write_text(textwrap.dedent(SMALL_DOMAIN).lstrip("\n"))
    got, checked = _checked(tmp_path, 'mission "small" uses "small.domain"', [
        "G1: Every location shall be visited at least once.",
        "F1: What is the maximum, over all states where r0 is at c, of the minimum expected battery until the mission "
        "is complete?",
        "F2: What is the average, over all reachable states, of the maximum probability that the mission is complete "
        "eventually holds?",
    ])
    built = checked.built.model
    label = checked.built.model.labeling.get_states("F1_states")
    program = checked.program
    for rid, formula, op, where in (("F1", 'R{"battery"}min=? [F "done"]', "max", label),
                                    ("F2", 'Pmax=? [F "done"]', "avg", None)):
        prop = stormpy.parse_properties(formula, program)[0]
        values = stormpy.model_checking(built, prop, only_initial_states=False).get_value_vector()
        states = [s for s in range(built.nr_states) if where is None or where.get(s)]
        assert got[rid].value == pytest.approx(_aggregate(op, [values[s] for s in states]))
        assert got[rid].state_set.count == len(states) > 0
        assert got[rid].engine == "storm (sparse)"  # the search engine gives no per-state values
    # every state the domain's model has: nothing left out at build time
    assert got["F2"].state_set.count == built.nr_states


def test_results_json_and_explain(tmp_path):
    got, checked = _checked(tmp_path, DIE, [
        "F1: What is the minimum, over all states where {s < 7}, of the probability that {s = 7} eventually holds?",
        "F2: What is the average, over all states where {s > 7}, of the probability that {s = 7} eventually holds?",
    ])
    entry = requirement_entry(got["F1"])
    assert entry["state_set"] == {"aggregate": "least", "states": "(s < 7)", "count": 7, "least": pytest.approx(1),
                                  "greatest": pytest.approx(1), "condition": "{s < 7} holds"}
    assert entry["value"] == pytest.approx(1) and entry["formula"] == "filter(min, P=? [F (s = 7)], (s < 7))"
    empty = requirement_entry(got["F2"])  # an empty set: no value, said so, no error
    assert empty["value"] is None and "error" not in empty and empty["state_set"]["count"] == 0
    assert "the set of states is empty" in empty["note"] and checked.exit_code == 0
    said = "the least, over all reachable states where {s < 7} holds, of the probability that eventually {s = 7} holds"
    assert got["F1"].requirement.readback == said and entry["readback"] == said
    assert " ".join(explanation_text(checked.mission).split()).count(said) == 1  # `amarlc explain`


def test_the_dd_engine_says_use_sparse(tmp_path):
    got, checked = _checked(tmp_path, DIE, [
        'F1: What is the minimum, over all reachable states, of the probability that "done" eventually holds?',
        'K1: "done" shall eventually hold almost surely.'], engine="dd")
    assert got["F1"].value is None and "--engine sparse" in got["F1"].error
    assert got["K1"].satisfied is True and checked.exit_code == 3


@pytest.mark.parametrize("line, needle, code, fragment", [
    ("F1: What is the minimum, over all reachable states, of the probability that {s = 7} eventually holds given "
     "that {d = 6} is reached?", "reachable", "E0506", "conditional probability"),
    ("F1: What is the average, over all states where {s < 7}, of the probability that {t = 7} eventually holds?",
     "t = 7}", "E0602", "'t' is not a variable"),
    ("F1: What is the average, over all states where {u < 7}, of the probability that {s = 7} eventually holds?",
     "u < 7}", "E0602", "'u' is not a variable"),
    ("F1: From every state where {s < 7}, what is the probability that {s = 7} eventually holds?", "From", "E0506",
     "ask for the least, the greatest or the average"),
    ("F1: What is the average, over all states where {s < 7} of the probability that {s = 7} eventually holds?",
     "of the", "E0101", "expected ','"),
])
def test_located_errors(tmp_path, line, needle, code, fragment):
    with pytest.raises(AmarlcError) as err:
        prepare(_mission(tmp_path, DIE, [line]), CompileOptions())
    (d,) = err.value.diagnostics
    assert d.code == code and fragment in d.message, (d.code, d.message)
    assert d.span.column == line.index(needle) + 1




def test_a_bounded_always_on_a_ctmc_is_checked_through_its_complement(tmp_path):
    """Storm's CSL has no time-bounded always: P>=p [G<=t P] is checked as P<=1-p [F<=t !P], so the least over the
    set becomes the greatest (the least of 1 - x is 1 - the greatest of x)."""
    got, _ = _checked(tmp_path, 'mission "queue" uses model "q.prism"', [
        "A1: The least, over all reachable states, of the probability that {n < 2} always holds shall be at least 0.1 "
        "during the first 1 time units.",
        "A2: The average, over all reachable states, of the probability that {n < 2} always holds shall be at least "
        "0.1 during the first 1 time units.",
    ], model=("q.prism", QUEUE))
    _, reach, _ = _storm_per_state(tmp_path / "q.prism", {}, "P=? [F<=1 !(n < 2)]")
    stays = [1 - v for v in reach]  # P [G<=1 n<2] in each state: 0 where n = 2
    assert min(stays) == pytest.approx(0) and got["A1"].satisfied is False
    assert got["A1"].value == pytest.approx(max(reach)) and got["A1"].requirement.formula.startswith("filter(max, ")
    assert got["A2"].value == pytest.approx(_aggregate("avg", reach))
    assert got["A2"].satisfied is (_aggregate("avg", stays) >= 0.1)


BEYOND = """dtmc
module m
  s : [0..3] init 0;
  [] s=0 -> 0.5:(s'=1) + 0.5:(s'=3);
  [] s=1 -> (s'=2);
  [] s>=2 -> true;
endmodule
label "a" = s=1;
"""


def test_the_states_beyond_a_target_are_in_the_set(tmp_path):
    """Built for one reachability property, Storm makes its target absorbing and leaves out the states beyond it
    (here s = 2, after "a"); the set's state formula is built too, so every reachable state is there."""
    got, checked = _checked(tmp_path, 'mission "beyond" uses model "b.prism"', [
        'F1: What is the average, over all reachable states, of the probability that "a" eventually holds?'],
        model=("b.prism", BEYOND))
    vals, reach, _ = _storm_per_state(tmp_path / "b.prism", {}, 'P=? [F "a"]')
    assert len(vals) == got["F1"].state_set.count == checked.built.stats.states == 4
    assert got["F1"].value == pytest.approx(_aggregate("avg", reach)) == pytest.approx((0.5 + 1 + 0 + 0) / 4)


def test_a_pctl_filter_is_the_english_form(tmp_path):
    """A user's filter(min|max|avg, query, states) gives what its English sentence gives."""
    got, _ = _checked(tmp_path, DIE, [
        "F1: What is the average, over all states where {s < 7}, of the probability that {s = 7 & d = 6} eventually "
        "holds?",
        "F2: PCTL filter(avg, P=? [F s=7 & d=6], s<7)",
        'F3: PCTL filter(max, P=? [F s=7 & d=6], "done")'])
    valuations, values, _ = _storm_per_state(tmp_path / "die.prism", {}, "P=? [F s=7 & d=6]")
    below = [v for val, v in zip(valuations, values) if val["s"] < 7]
    assert got["F2"].value == pytest.approx(got["F1"].value) == pytest.approx(_aggregate("avg", below))
    assert got["F3"].value == pytest.approx(1.0)  # the state s=7, d=6 is one where "done" holds
