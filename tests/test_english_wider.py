"""Issue 15, the English layer wider: the phrasings people write ("with probability 1", "shall not exceed c",
"5 percent", "When X, ...", "Until X, ...", enter / avoid / leave a place, "X and Y" in trade-offs, imperative
goals, the initial-state condition), each checked against Storm's value of the published formula on a real
model (the PRISM case studies' die and shared coin, or a small domain with the formula written in PCTL)."""

from __future__ import annotations

import random
import shutil
import textwrap
import zlib

import pytest
import reference as ref
from helpers import EXAMPLES, SMALL_DOMAIN, die_diagnostic
from helpers import storm_value as _storm
from semantics_wider import KINDS, agree, compare_extra

from amarlc import storm
from amarlc.diagnostics import AmarlcError
from amarlc.ir.pctl import storm_text
from amarlc.pipeline import CompileOptions, prepare, verify


def _compiled(tmp_path, example: str, header: str, lines: list[str]):
    for f in (EXAMPLES / example).glob("*.prism"):
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / "m.req").write_text(header + "\n" + "\n".join(lines) + "\n")
    checked = verify(prepare(tmp_path / "m.req", CompileOptions()))
    return {r.requirement.id: r for r in checked.results}


DIE = 'mission "die" uses model "die.prism"'
# (id, sentence, the published / equivalent formula, the verdict expected)
DIE_CASES = [
    ("A1", '"done" shall eventually hold with probability 1.', 'P=? [F "done"]', True),
    ("A2", 'The expected coin_flips until "done" holds shall not exceed 4.', 'R{"coin_flips"}=? [F "done"]', True),
    ("A3", 'The expected coin_flips until "done" holds shall exceed 4.', 'R{"coin_flips"}=? [F "done"]', False),
    ("A4", "The probability that {s = 7 & d = 3} shall be at least 5 percent.", "P=? [F s=7 & d=3]", True),
    ("A5", "The probability that {s = 7 & d = 3} shall be at least 17 per cent.", "P=? [F s=7 & d=3]", False),
    ("A6", "The probability that {s = 7} holds within 3 steps shall not exceed 0.5.", "P=? [F<=3 s=7]", False),
    ("A7", "When {s = 2}, {s = 7 & d < 4} shall eventually hold.", "P=? [G (s=2 => F (s=7 & d<4))]", False),
    ("A8", 'Until "done", {s < 5} shall always hold.', 'P=? [s<5 W "done"]', False),
    ("A9", "Until {s = 7}, {d = 0} shall always hold.", "P=? [d=0 W s=7]", True),
    ("B1", "Initially, {s = 0}.", "P=? [F<=0 s=0]", True),
    ("B2", "In the initial state, {d = 0 & s = 0}.", "P=? [F<=0 d=0 & s=0]", True),
    ("B3", "{s = 7} shall hold initially.", "P=? [F<=0 s=7]", False),
    ("B4", "{s = 7 & d = 6} shall eventually hold with probability 0.", "P=? [F s=7 & d=6]", False),
]


def _storm_weak_until(tmp_path, model, constants, formula):
    """Storm has no W: a W b is (a U b) | G a, as the published formula is read."""
    if " W " in formula:
        inner = formula[len("P=? ["):-1]
        a, b = inner.split(" W ")
        formula = f"P=? [({a} U {b}) | (G {a})]"
    return _storm(tmp_path, model, constants, formula)


def test_die_phrasings_against_storm(tmp_path):
    got = _compiled(tmp_path, "knuth-yao", DIE, [f"{rid}: {text}" for rid, text, _, _ in DIE_CASES])
    for rid, text, formula, verdict in DIE_CASES:
        f = formula.replace("G (s=2 => F (s=7 & d<4))", "G (!(s=2) | F (s=7 & d<4))")
        expected = _storm_weak_until(tmp_path, "die.prism", {}, f)
        assert got[rid].value == pytest.approx(expected, abs=1e-6), (rid, text, got[rid].requirement.formula)
        assert got[rid].satisfied is verdict, (rid, text, got[rid].value)


def test_die_values_are_the_known_ones(tmp_path):
    got = _compiled(tmp_path, "knuth-yao", DIE, [f"{rid}: {text}" for rid, text, _, _ in DIE_CASES])
    assert got["A2"].value == pytest.approx(11 / 3)
    assert got["A4"].value == pytest.approx(1 / 6)
    assert got["A6"].value == pytest.approx(0.75)  # the published F<=3 s=7
    assert got["B1"].requirement.formula == "P=? [F<=0 (s = 0)]"
    assert "initially" in got["B1"].requirement.readback
    assert "holds holds" not in got["A8"].requirement.readback
    assert got["A7"].value == pytest.approx(0.5) and got["A8"].value == pytest.approx(0.5)
    assert got["A8"].requirement.readback.endswith('{s < 5} holds until "done" holds, or forever if that never happens')


def test_with_probability_1_under_every_policy_on_the_shared_coin(tmp_path):
    header = 'mission "coin" uses model "coin.prism" with K = 2'
    got = _compiled(tmp_path, "shared-coin", header, [
        'C1: "finished" shall eventually hold with probability 1 under every policy.',
        'C2: The probability that "finished" and "all_coins_equal_1" eventually hold shall not exceed 60 percent '
        "under every policy.",
    ])
    assert got["C1"].requirement.formula.startswith("Pmin=?")
    assert got["C1"].value == pytest.approx(_storm(tmp_path, "coin.prism", {"K": "2"}, 'Pmin=? [F "finished"]'))
    assert got["C1"].satisfied
    published = _storm(tmp_path, "coin.prism", {"K": "2"}, 'Pmax=? [F "finished" & "all_coins_equal_1"]')
    assert got["C2"].requirement.formula.startswith("Pmax=?")  # at most, for every policy: the maximum
    assert got["C2"].value == pytest.approx(published, abs=1e-6)
    assert got["C2"].satisfied is (published <= 0.6 + 1e-9)


DOMAIN = textwrap.dedent(SMALL_DOMAIN).lstrip("\n")


def _domain(tmp_path, lines: list[str]):
    (tmp_path / "small.domain").write_text(DOMAIN)
    (tmp_path / "m.req").write_text('mission "small" uses "small.domain"\n' + "\n".join(lines) + "\n")
    return verify(prepare(tmp_path / "m.req", CompileOptions()))


def test_enter_avoid_leave_a_place(tmp_path):
    """Each new phrasing against Storm's value of the formula over the same place said the established way
    (its label is written in PCTL: Storm's own value of the formula)."""
    checked = _domain(tmp_path, [
        "G1: Every location shall be visited at least once.",
        "E1: r0 shall enter zone hot.",
        "P1: r0 shall eventually be in zone hot.",
        'Q1: PCTL Pmax=? [F "P1_p"]',
        "E2: No robot shall enter a hot zone with probability at least 0.5.",
        "P2: No robot shall ever be in a hot zone with probability at least 0.5.",
        'Q2: PCTL Pmax=? [G !"P2_p"]',
        "E3: r0 shall avoid c with probability at least 0.5 under every policy.",
        "P3: r0 shall never be at c with probability at least 0.5 under every policy.",
        'Q3: PCTL Pmin=? [G !"P3_p"]',
        "E4: r1 shall leave a within 3 steps.",
        "P4: r1 shall always be at a.",
        'Q4: PCTL Pmax=? [F<=3 !"P4_p"]',
        'Q5: PCTL Pmin=? [F<=1 !"P4_p"]',
        "E5: r1 shall leave a within 1 steps under every policy.",
    ])
    got = {r.requirement.id: r for r in checked.results}
    for new, old, pctl in (("E1", "P1", "Q1"), ("E2", "P2", "Q2"), ("E3", "P3", "Q3"), ("E4", None, "Q4"),
                           ("E5", None, "Q5")):
        assert got[new].value == pytest.approx(got[pctl].value, abs=1e-9), new
        if old is not None:
            assert got[new].requirement.formula.replace(new, old) == got[old].requirement.formula
    assert got["E1"].satisfied and got["E4"].satisfied
    assert got["E5"].value == pytest.approx(0.0)  # r0 may move first: r1 need not leave in one step
    assert "r1 is not in a" in got["E4"].requirement.readback


def test_imperative_goals_are_the_goals_they_say(tmp_path):
    imperative = _domain(tmp_path, ["G1: Visit every location at least once.", "G2: Visit b twice.",
                                    "G3: Collect at least 2 of the 3 flags."])
    said = _domain(tmp_path, ["G1: Every location shall be visited at least once.", "G2: b shall be visited twice.",
                              "G3: At least 2 of the 3 flags shall be collected."])
    a = {g.id: g.condition for g in imperative.mission.goals}
    b = {g.id: g.condition for g in said.mission.goals}
    assert a == b and len(a) == 3
    va = {r.requirement.id: r.value for r in imperative.results}
    vb = {r.requirement.id: r.value for r in said.results}
    assert va == pytest.approx(vb)


def test_and_in_trade_offs(tmp_path):
    checked = _domain(tmp_path, ["G1: Every location shall be visited at least once.",
                                 "T1: Trade off battery and risk.", "T2: Trade off battery against risk."])
    t = {r.id: r for r in checked.mission.requirements}
    assert t["T1"].formula == t["T2"].formula == 'multi(R{"battery"}min=? [F "done"], R{"risk"}min=? [F "done"])'


@pytest.mark.parametrize("tail, needle, fragment", [
    ("with probability 1.5", "1.5", "between 0 and 1, got 1.5"),
    ("with probability -0.1", "-0.1", "between 0 and 1, got -0.1"),
    ("with probability at least -0.1", "-0.1", "between 0 and 1, got -0.1"),
    ("with probability at least 150 percent", "150", "between 0 and 1, got 1.5"),
    ("with probability 0.5", "0.5", "'at least 0.5'"),
    ("with probability of 1.5", "1.5", "between 0 and 1, got 1.5"),
])
def test_probability_out_of_range_gets_the_range_error(tmp_path, tail, needle, fragment):
    line = f'K1: "done" shall eventually hold {tail}.'
    d = die_diagnostic(tmp_path, line)
    assert d.code == "E0502" and fragment in d.message + (d.hint or ""), (d.message, d.hint)
    assert (d.span.line, d.span.column) == (2, line.index(needle) + 1)


# --- expected steps without a reward structure (Storm's T operator) ----------------------------------------------


def test_expected_number_of_steps_is_storms_T(tmp_path):
    got = _compiled(tmp_path, "knuth-yao", DIE, [
        'T1: What is the expected number of steps until "done" holds?',
        'T2: The expected number of steps until "done" holds shall not exceed 4.'])
    assert got["T1"].requirement.formula == 'T=? [F "done"]'
    # every step of the die flips one coin: the published R{"coin_flips"}=? [F "done"] is the same number, 11/3
    published = _storm(tmp_path, "die.prism", {}, 'R{"coin_flips"}=? [F "done"]')
    assert got["T1"].value == pytest.approx(published) == pytest.approx(11 / 3)
    assert got["T2"].satisfied
    header = 'mission "coin" uses model "coin.prism" with K = 2'
    got = _compiled(tmp_path, "shared-coin", header, [
        'T3: What is the maximum expected number of rounds until "finished" holds?',
        'T4: What is the maximum expected steps until "finished" holds?'])  # the model's own "steps" still wins
    assert got["T3"].requirement.formula == 'Tmax=? [F "finished"]'
    assert got["T4"].requirement.formula == 'R{"steps"}max=? [F "finished"]'
    published = _storm(tmp_path, "coin.prism", {"K": "2"}, 'R{"steps"}max=? [F "finished"]')
    assert got["T3"].value == pytest.approx(published)


def test_a_reward_sentence_reads_is_after_its_until_condition(tmp_path):
    """'... until "done" is at most 4' did not parse: the horizon's optional 'is true' took the 'is'."""
    got = _compiled(tmp_path, "knuth-yao", DIE, [
        'T1: The expected coin_flips until "done" is at most 4.',
        'T2: The expected coin_flips until "done" is reached shall be at most 3.',
        'T3: What is the expected coin_flips until "done" is true?'])
    published = _storm(tmp_path, "die.prism", {}, 'R{"coin_flips"}=? [F "done"]')
    assert all(got[r].requirement.formula == 'R{"coin_flips"}=? [F "done"]' for r in ("T1", "T2", "T3"))
    assert got["T3"].value == pytest.approx(published) == pytest.approx(11 / 3)
    assert got["T1"].satisfied is True and got["T2"].satisfied is False


def test_a_time_bound_after_a_reward_sentence_is_a_located_error(tmp_path):
    """'... shall be at most 4 within 5 steps' was checked as if the time bound were not there."""
    line = 'T1: The expected coin_flips until "done" shall be at most 4 within 5 steps.'
    d = die_diagnostic(tmp_path, line)
    assert d.code == "E0503" and "belongs to the reward" in d.message and d.span.column == line.index("within") + 1


def test_expected_steps_on_a_domain(tmp_path):
    checked = _domain(tmp_path, ["G1: Every location shall be visited at least once.",
                                 "T1: What is the minimum expected number of steps until the mission is complete?",
                                 'Q1: PCTL Tmin=? [F "done"]'])
    got = {r.requirement.id: r for r in checked.results}
    assert got["T1"].requirement.formula == 'Tmin=? [F "done"]'
    assert got["T1"].value == pytest.approx(got["Q1"].value) and got["T1"].value >= 4  # four locations, two agents


@pytest.mark.parametrize("line, needle, fragment", [
    ("T1: What is the expected number of steps within 5 steps?", "expected", "until a condition"),
    ('T1: Minimise the expected number of steps until "done" holds.', "expected", "number of steps is neither"),
])
def test_expected_steps_errors(tmp_path, line, needle, fragment):
    d = die_diagnostic(tmp_path, line)
    assert d.code == "E0506" and fragment in d.message and d.span.column == line.index(needle) + 1


# --- reward-bounded reachability --------------------------------------------------------------------------------


def test_reward_bounded_reachability_on_the_shared_coin(tmp_path):
    header = 'mission "coin" uses model "coin.prism" with K = 2'
    got = _compiled(tmp_path, "shared-coin", header, [
        'B1: What is the maximum probability that "finished" eventually holds before the steps used exceed 40?',
        'B2: The probability that "finished" eventually holds before the steps exceed 60 shall be at least 0.5 under '
        "every policy.",
    ])
    assert got["B1"].requirement.formula == 'Pmax=? [F{"steps"}<=40 "finished"]'
    # independent: the model's "steps" reward is 1 per transition, so it is the step-bounded probability
    assert got["B1"].value == pytest.approx(_storm(tmp_path, "coin.prism", {"K": "2"}, 'Pmax=? [F<=40 "finished"]'))
    assert got["B2"].value == pytest.approx(_storm(tmp_path, "coin.prism", {"K": "2"}, 'Pmin=? [F<=60 "finished"]'))
    assert got["B2"].satisfied and "before the" in got["B1"].requirement.readback


def test_reward_bounded_reachability_on_a_domain(tmp_path):
    checked = _domain(tmp_path, [
        "G1: Every location shall be visited at least once.",
        "B1: The probability that the mission is complete before the battery used exceeds 7 shall be at least 0.5.",
        'Q1: PCTL Pmax=? [F{"battery"}<=7 "done"]',
        'Q2: PCTL Pmax=? [F{"battery"}<=5 "done"]',
        "B2: What is the maximum probability that the mission is complete before the battery exceeds 5?",
    ])
    got = {r.requirement.id: r for r in checked.results}
    assert got["B1"].value == pytest.approx(got["Q1"].value) and got["B2"].value == pytest.approx(got["Q2"].value)
    assert got["Q1"].value == pytest.approx(1.0) and got["Q2"].value == pytest.approx(0.0)  # a-b-c-d costs 6 at least


@pytest.mark.parametrize("line", [
    'B1: Whenever "finished", "all_coins_equal_1" shall eventually hold before the steps exceed 4.',
    # Storm 2.0's "p" U{"steps"}<=c "s" ignores its left side (bench/semantics.py found it): refused
    'B1: "finished" shall hold until "all_coins_equal_1" before the steps exceed 4.',
])
def test_reward_bound_on_other_patterns_is_a_located_error(tmp_path, line):
    header = 'mission "coin" uses model "coin.prism" with K = 2\n'
    (tmp_path / "coin.prism").write_text((EXAMPLES / "shared-coin" / "coin.prism").read_text())
    (tmp_path / "m.req").write_text(header + line + "\n")
    with pytest.raises(AmarlcError) as err:
        prepare(tmp_path / "m.req", CompileOptions())
    (d,) = err.value.diagnostics
    assert d.code == "E0506" and "nearest supported form" in d.message and d.span.line == 2


# --- conditional probability ------------------------------------------------------------------------------------


def test_conditional_probability(tmp_path):
    got = _compiled(tmp_path, "knuth-yao", DIE, [
        "P1: What is the probability that {d = 1} eventually holds given that {s = 7 & d < 4} is reached?",
        "P2: The probability that {d = 1} eventually holds given that {s = 7 & d < 4} is reached shall be at least "
        "0.3.",
    ])
    assert got["P1"].requirement.formula == "P=? [F (d = 1) || F (s = 7 & d < 4)]"
    # independent: P(F d=1) / P(F d<4) = (1/6) / (1/2)
    ratio = (_storm(tmp_path, "die.prism", {}, "P=? [F s=7 & d=1]")
             / _storm(tmp_path, "die.prism", {}, "P=? [F s=7 & d<4]"))
    assert got["P1"].value == pytest.approx(ratio) == pytest.approx(1 / 3)
    assert got["P2"].satisfied
    header = 'mission "coin" uses model "coin.prism" with K = 2'
    got = _compiled(tmp_path, "shared-coin", header, [
        'P3: What is the minimum probability that "all_coins_equal_1" eventually holds given that "finished" is '
        "reached?"])
    published = _storm(tmp_path, "coin.prism", {"K": "2"}, 'Pmin=? [F "all_coins_equal_1" || F "finished"]')
    assert got["P3"].value == pytest.approx(published)


def test_conditional_of_a_timed_pattern_is_a_located_error(tmp_path):
    line = "P1: What is the probability that {d = 1} holds within 3 steps given that {s = 7} is reached?"
    d = die_diagnostic(tmp_path, line)
    assert d.code == "E0506" and "conditional probability" in d.message


# --- from a set of states ------------------------------------------------------------------------------------------


def _per_state(tmp_path, model, constants, formula, variable, value):
    """Storm's value of `formula` in each reachable state where `variable` = value (independent of amarlc)."""
    import json

    import stormpy

    mf = storm.load_model_file(tmp_path / model, constants)
    props = stormpy.parse_properties(formula, mf.description)
    m = stormpy.build_model(mf.description, [], options=stormpy.BuilderOptions(props, build_full=True))
    r = stormpy.model_checking(m, props[0])
    vals = []
    for s in range(m.nr_states):
        if json.loads(str(m.state_valuations.to_json(s)))[variable] == value:
            v = r[s]
            vals.append(v[0] if isinstance(v, tuple) else v)
    return vals


def test_from_every_and_some_state_where(tmp_path):
    header = 'mission "coin" uses model "coin.prism" with K = 2'
    got = _compiled(tmp_path, "shared-coin", header, [
        'S1: From every state where {coin1 = 1}, the maximum expected steps until "finished" holds shall be at most '
        "80.",
        'S2: From every state where {coin1 = 1}, the maximum expected steps until "finished" holds shall be at most '
        "70.",
        'S3: From some state where {coin1 = 1}, the probability that "all_coins_equal_1" eventually holds shall be at '
        "least 0.99.",
        'S4: From every reachable state, "finished" shall eventually hold almost surely under every policy.',
    ])
    worst = max(_per_state(tmp_path, "coin.prism", {"K": "2"}, 'R{"steps"}max=? [F "finished"]', "coin1", 1))
    assert 70 < worst <= 80
    assert got["S1"].satisfied and not got["S2"].satisfied
    best = max(_per_state(tmp_path, "coin.prism", {"K": "2"}, 'Pmax=? [F "all_coins_equal_1"]', "coin1", 1))
    assert got["S3"].satisfied is (best >= 0.99)
    assert got["S4"].satisfied
    assert got["S2"].requirement.formula == 'Pmin=? [G (!(coin1 = 1) | R{"steps"}max<=70 [F "finished"])]'


def test_from_every_state_on_a_dtmc(tmp_path):
    got = _compiled(tmp_path, "knuth-yao", DIE, [
        "S1: From every state where {s = 1}, {d < 4 & s = 7} shall eventually hold almost surely.",
        "S2: From every state where {s > 0}, {d < 4 & s = 7} shall eventually hold with probability at least 0.5.",
    ])
    worst = min(_per_state(tmp_path, "die.prism", {}, "P=? [F d<4 & s=7]", "s", 1))
    assert got["S1"].satisfied is (worst >= 1 - 1e-9) is True
    assert not got["S2"].satisfied  # from s = 2, d < 4 never comes
    assert got["S1"].requirement.formula == "P=? [G (!(s = 1) | P>=1 [F (d < 4 & s = 7)])]"


def test_a_value_over_a_set_of_states(tmp_path):
    """Was refused with E0506 at the state set; now the least over every reachable state (tests/test_state_sets.py
    checks the aggregates against Storm's per-state values)."""
    got = _compiled(tmp_path, "knuth-yao", DIE, [
        "F1: What is the minimum, over all reachable states, of the probability that {s = 7} eventually holds?"])
    assert got["F1"].value == pytest.approx(1) and got["F1"].state_set.count == 13
    assert got["F1"].requirement.formula == "filter(min, P=? [F (s = 7)], true)"


# --- the reference semantics of these readings, against Storm on random trees ---------------------------------------


@pytest.mark.parametrize("kind", KINDS)
def test_readings_against_the_reference_semantics(kind):
    """A few random trees per reading (bench/semantics.py runs thousands): Storm's value of amarlc's formula is
    the reference value of the English reading (tests/reference.py)."""
    rng = random.Random(zlib.crc32(kind.encode()))
    for _ in range(4):
        mdp = rng.random() < 0.7
        tree = ref.random_tree(rng, depth=rng.randint(2, 3), mdp=mdp, density=rng.choice([0.2, 0.4, 0.6]))
        got, expected, formula = compare_extra(kind, rng, mdp, tree)
        assert agree(got, expected), (kind, storm_text(formula), got, expected, ref.to_prism(tree, mdp))


def test_conditional_and_from_states_on_a_domain(tmp_path):
    """On a domain the conditions become labels of the generated model: the translation must define them."""
    checked = _domain(tmp_path, [
        "G1: Every location shall be visited at least once.",
        "C1: What is the minimum probability that r0 is at c eventually holds given that r1 is at d is reached?",
        'Q1: PCTL Pmin=? [F "C1_p" || F "C1_given"]',
        "S1: From every state where r0 is at b, eventually the mission is complete with probability at least 0.5.",
        'Q2: PCTL Pmin=? [G (!"S1_states" | Pmax>=0.5 [F "done"])]',
    ])
    got = {r.requirement.id: r for r in checked.results}
    assert got["C1"].value == pytest.approx(got["Q1"].value) and got["C1"].error is None
    assert got["S1"].value == pytest.approx(got["Q2"].value) and got["S1"].satisfied
    assert {"C1_p", "C1_given"} <= {name for name, _ in checked.mission.requirement("C1").labels}


@pytest.mark.parametrize("line, needle, code, fragment", [
    ("K1: The probability that {s = 7} shall be 1.5.", "1.5", "E0502", "between 0 and 1, got 1.5"),
    ("K1: The probability that {s = 7} shall be 0.4.", "0.4", "E0502", "'at least 0.4' or 'at most 0.4'"),
    ('K1: The expected coin_flips until "done" holds shall be 4.', "4.", "E0503", "'at most 4' or 'at least 4'"),
])
def test_a_bare_number_gets_the_range_or_exactness_error(tmp_path, line, needle, code, fragment):
    d = die_diagnostic(tmp_path, line)
    assert d.code == code and fragment in d.message + (d.hint or ""), (d.message, d.hint)
    assert d.span.column == line.index(needle) + 1
