"""Issue 15's events, modes, durations and nested time bounds: every new sentence form against Storm's value of the
published formula, written by hand in Storm's syntax, on the PRISM case studies' Knuth-Yao die (a DTMC) and shared
coin (an MDP), and on a small domain with the formula written over the requirement's own labels.

The published shapes: FRET's trigger on a rising edge, the scope's first state counting (probabilistic FRET's
`(c => phi) & G((!c & X c) => X phi)`, Mavridou et al. 2025; Giannakopoulou et al. 2020 for FRET's semantics); its
mode scopes (in M: every stretch where M holds, clipped at its end; after M: from the first exit `M & X !M`);
Konrad and Cheng's minimum duration (every rising edge of P followed by k P-states, as X-chains here); a run of k
consecutive P-states `F (P & X P & ...)`; Dwyer's response, nested in a bounded window (`G<=k (P => F<=j S)`).
Storm takes no `=>` in path formulas, so implications are written `!a | b`."""

from __future__ import annotations

import shutil
import textwrap

import pytest
from helpers import EXAMPLES, SMALL_DOMAIN, die_diagnostic
from helpers import storm_value as _storm

from amarlc.pipeline import CompileOptions, prepare, verify


def _results(tmp_path, example: str, header: str, cases):
    for f in (EXAMPLES / example).glob("*.prism"):
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / "m.req").write_text(header + "\n" + "\n".join(f"{rid}: {text}" for rid, text, _ in cases) + "\n")
    checked = verify(prepare(tmp_path / "m.req", CompileOptions()))
    return {r.requirement.id: r for r in checked.results}


def _edge(c: str, phi: str) -> str:
    """FRET's rising-edge trigger (probabilistic FRET's form): (c => phi) & G((!c & X c) => X phi)."""
    return f"((!({c})) | {phi}) & (G ((!((!({c})) & (X ({c})))) | (X {phi})))"


def _in_mode(m: str, phi: str) -> str:
    """FRET's 'in M': phi from the first state of every stretch of M."""
    return f"((!({m})) | {phi}) & (G ((!((!({m})) & (X ({m})))) | (X {phi})))"


def _after_mode(m: str, phi: str) -> str:
    """Probabilistic FRET's 'after M': (!(M & X !M) U ((M & X !M) & X phi)) | G !(M & X !M)."""
    leave = f"(({m}) & (X !({m})))"
    return f"((!{leave}) U ({leave} & (X {phi}))) | (G !{leave})"


def _chain(p: str, k: int) -> str:
    """p in this state and the next k - 1: p & X p & X X p ..."""
    return "(" + " & ".join("(" + "X (" * i + f"{p}" + ")" * i + ")" for i in range(k)) + ")"


M13 = "s=1|s=3"
DIE = 'mission "die" uses model "die.prism"'
DIE_CASES = [
    # events
    ("E1", "When {s = 1} becomes true, {s = 3} shall hold within 1 steps with probability at least 0.9.",
     f"P=? [{_edge('s=1', '(P>=0.9 [F<=1 s=3])')}]"),
    ("E2", "Whenever {s = 1 | s = 3} becomes true, {s = 3} shall hold within 1 steps.",
     f"P=? [{_edge(M13, '(F<=1 s=3)')}]"),
    ("E2h", "Whenever {s = 1 | s = 3} holds, {s = 3} shall hold within 1 steps.", f"P=? [G (!({M13}) | F<=1 s=3)]"),
    ("E3", "Whenever the mode switches to {s = 1 | s = 3}, {s = 7} shall hold within 3 steps.",
     f"P=? [{_edge(M13, '(F<=3 s=7)')}]"),
    # modes
    ("M1", "In mode {s = 1 | s = 3}, {s = 3} shall eventually hold.",
     f"P=? [{_in_mode(M13, f'(({M13}) U (s=3 & ({M13})))')}]"),
    ("M2", "In mode {s = 1 | s = 3}, {s = 1} shall always hold.", f"P=? [G (!({M13}) | s=1)]"),  # FRET: G(M => P)
    ("M3", "After mode {s = 1 | s = 3}, {d = 1} shall eventually hold within 2 steps.",
     f"P=? [{_after_mode(M13, '(F<=2 d=1)')}]"),
    ("M4", "Before mode {s = 7}, {s = 3} shall eventually hold.", "P=? [!(s=7) U (s=3 & !(s=7))]"),
    # durations
    ("D1", "{s = 1 | s = 3} shall hold for at least 3 steps.", f"P=? [{_edge(M13, _chain(f'({M13})', 3))}]"),
    ("D2", "{s = 1 | s = 3} shall eventually hold for 4 consecutive steps.", f"P=? [F {_chain(f'({M13})', 4)}]"),
    # nested time bounds and a leading time phrase
    ("N1", "Within 4 steps, whenever {s = 1} holds, {s = 3} shall hold within 1 steps.",
     "P=? [!(F<=4 !(!(s=1) | F<=1 s=3))]"),
    ("N2", "During the first 3 steps, {s < 3} shall always hold with probability at most 0.5.",
     "P=? [!(F<=3 !(s<3))]"),
    # questions with an event, a scope and a duration
    ("Q1", "What is the probability that, when {s = 1} becomes true, {s = 3} holds within 1 steps?",
     f"P=? [{_edge('s=1', '(F<=1 s=3)')}]"),
    ("Q2", "What is the probability that, in mode {s = 1 | s = 3}, {s = 1} shall always hold?",
     f"P=? [G (!({M13}) | s=1)]"),
    ("Q3", "What is the probability that {s = 1 | s = 3} holds for 4 consecutive steps?",
     f"P=? [F {_chain(f'({M13})', 4)}]"),
    # questions take any pattern's time bound and scope (before: a question had neither a scope nor a time bound
    # after a pattern other than existence and a response's reply)
    ("Q4", "What is the probability that {s < 7} always holds during the first 3 steps?", "P=? [!(F<=3 !(s<7))]"),
    ("Q5", "What is the probability that, before {s = 7}, {s = 3} eventually holds within 3 steps?",
     "P=? [!(s=7) U<=3 (s=3 & !(s=7))]"),
    ("Q6", "What is the probability that, between {s = 1} and {s = 7}, {s = 3} eventually holds?",
     "P=? [G (!(s=1 & !(s=7) & (F s=7)) | (!(s=7) U (s=3 & !(s=7))))]"),
    ("Q7", "What is the probability that {s < 7} holds until {s = 7} within 4 steps?", "P=? [s<7 U<=4 s=7]"),
    # phrasings that were E0101 with the generic hint: 'When the mode switches to', 'the mode changes to', 'Upon P
    # becoming true', a leading duration
    ("E4", "When the mode switches to {s = 1 | s = 3}, {s = 7} shall hold within 3 steps.",
     f"P=? [{_edge(M13, '(F<=3 s=7)')}]"),
    ("E5", "Whenever the mode changes to {s = 1 | s = 3}, {s = 7} shall hold within 3 steps.",
     f"P=? [{_edge(M13, '(F<=3 s=7)')}]"),
    ("E6", "Upon {s = 1} becoming true, {s = 3} shall hold within 1 steps with probability at least 0.9.",
     f"P=? [{_edge('s=1', '(P>=0.9 [F<=1 s=3])')}]"),
    ("D3", "For at least 3 steps, {s = 1 | s = 3} shall hold.", f"P=? [{_edge(M13, _chain(f'({M13})', 3))}]"),
    # more patterns in a mode, checked against FRET's shape with the segment closed by !M written by hand
    ("M5", "In mode {s < 7}, {s = 3} shall precede {s = 4}.",
     f"P=? [{_in_mode('s<7', '((!(s=4) U ((s=3) | !(s<7))) | (G !(s=4)))')}]"),
    ("M6", "In mode {s < 7}, whenever {s = 1} holds, {s = 3} shall eventually hold within 2 steps with probability "
     "at least 0.4.", "P=? [" + _in_mode("s<7", "(P>=1 [!((s<7) U ((s=1) & (s<7) & !(P>=0.4 [(s<7) U<=2 ((s=3) & "
                                                "(s<7))])))])") + "]"),
]


def test_die_forms_against_storm(tmp_path):
    got = _results(tmp_path, "knuth-yao", DIE, DIE_CASES)
    for rid, _, formula in DIE_CASES:
        published = _storm(tmp_path, "die.prism", {}, formula)
        r = got[rid]
        assert r.value == pytest.approx(published, abs=1e-9), (rid, r.requirement.formula, formula)
        if r.requirement.verdict is not None and r.requirement.id[0] != "Q":
            assert r.satisfied is (published >= 1 - 1e-9 if rid != "N2" else published <= 0.5)
    # the values, by hand: a stretch of s in {1, 3} starts at 1 (half the runs) and goes 1, 3, 1, 3, ...
    assert got["E2"].value == pytest.approx(0.75)  # the entry at s = 1 is answered by s = 3 next, half the time
    assert got["E2h"].value == pytest.approx(2 / 3)  # every s = 1 must be: the event reading differs
    assert got["D1"].value == pytest.approx(0.625)  # 1/2 never enter + 1/2 * P(1, 3, 1) = 1/2 + 1/8
    assert got["D2"].value == pytest.approx(1 / 16) == pytest.approx(got["Q3"].value)
    assert 0 < got["M1"].value < 1 and 0 < got["M3"].value < 1 and 0 < got["N1"].value < 1
    assert got["E4"].value == got["E5"].value == pytest.approx(got["E3"].value)
    assert got["D3"].value == pytest.approx(0.625) and got["E6"].value == pytest.approx(got["E1"].value)
    # universality in a mode is emitted as FRET's G(M -> P) (every M-state lies in a stretch: the same value)
    assert got["M2"].requirement.formula == "P=? [G (!(s = 1 | s = 3) | (s = 1))]", got["M2"].requirement.formula


COIN = 'mission "coin" uses model "coin.prism" with K = 2'
COIN_CASES = [
    ("C1", "When {pc1 = 1} becomes true, {coin1 = 1} shall hold within 1 steps with probability at least 0.2.",
     f"Pmax=? [{_edge('pc1=1', '(P>=0.2 [F<=1 coin1=1])')}]"),
    ("C2", "What is the maximum probability that, when {pc1 = 1} becomes true, {coin1 = 1} holds within 1 steps?",
     f"Pmax=? [{_edge('pc1=1', '(F<=1 coin1=1)')}]"),
    ("C3", "What is the minimum probability that, in mode {pc1 = 1}, {coin1 = 1} eventually holds?",
     f"Pmin=? [{_in_mode('pc1=1', '((pc1=1) U ((coin1=1) & (pc1=1)))')}]"),
    ("C4", 'What is the maximum probability that, in mode {pc1 != 3}, "all_coins_equal_1" eventually holds?',
     "Pmax=? [" + _in_mode("pc1!=3", '((pc1!=3) U ("all_coins_equal_1" & (pc1!=3)))') + "]"),
    ("C5", "What is the minimum probability that {coin1 = 1} holds for 2 consecutive steps?",
     f"Pmin=? [F {_chain('(coin1=1)', 2)}]"),
    ("C6", 'Within 10 steps, whenever {pc1 = 2} holds, "finished" shall eventually hold within 12 steps with '
     "probability at least 0.2.", 'Pmax=? [!(F<=10 !(!(pc1=2) | P>=0.2 [F<=12 "finished"]))]'),
    # the probability before the pattern: over the whole run (after it, in a mode scope: per entry, C13)
    ("C7", "After mode {pc1 = 0}, with probability at least 0.1, {pc1 = 3} shall hold within 10 steps.",
     f"Pmax=? [{_after_mode('pc1=0', '(F<=10 pc1=3)')}]"),
    ("C8", "{coin1 = 1} shall hold for at least 2 steps under every policy with probability at least 0.01.",
     f"Pmin=? [{_edge('coin1=1', _chain('(coin1=1)', 2))}]"),
    ("C9", "Whenever the mode switches to {pc2 = 2}, {pc2 = 3} shall hold within 3 steps with probability at least "
     "0.1.", f"Pmax=? [{_edge('pc2=2', '(P>=0.1 [F<=3 pc2=3])')}]"),
    # per trigger in a mode: Table C's after-until cell with R = !M, at the start of every stretch of M
    ("C10", "In mode {pc1 != 3}, whenever {pc1 = 2}, {pc1 = 0} shall hold within 2 steps with probability at least "
     "0.5.", "Pmax=? [" + _in_mode("pc1!=3", "(P<=0 [(pc1!=3) U ((pc1=2) & (pc1!=3) & !(P>=0.5 [(pc1!=3) U<=2 "
                                             "((pc1=0) & (pc1!=3))]))])") + "]"),
    # a duration named by a model constant (K = 2): as C8 and C5 with 2
    ("C11", "{coin1 = 1} shall hold for at least K steps under every policy with probability at least 0.01.",
     f"Pmin=? [{_edge('coin1=1', _chain('(coin1=1)', 2))}]"),
    ("C12", "What is the minimum probability that {coin1 = 1} holds for K consecutive steps?",
     f"Pmin=? [F {_chain('(coin1=1)', 2)}]"),
    # probabilistic FRET's 'after M' with the probability after the pattern: at the first exit (issue 21)
    ("C13", "After mode {pc1 = 0}, {pc1 = 3} shall hold within 10 steps with probability at least 0.1.",
     f"Pmax=? [{_after_mode('pc1=0', '(!(pc1=0) & P>=0.1 [F<=10 pc1=3])')}]"),
]


def test_coin_forms_against_storm(tmp_path):
    got = _results(tmp_path, "shared-coin", COIN, COIN_CASES)
    for rid, _, formula in COIN_CASES:
        published = _storm(tmp_path, "coin.prism", {"K": "2"}, formula)
        assert got[rid].value == pytest.approx(published, abs=1e-6), (rid, got[rid].requirement.formula, formula)
    for rid in ("C1", "C2", "C3", "C4", "C5", "C7", "C8", "C9"):  # none of them trivial
        assert 0 < got[rid].value < 1, rid
    assert got["C7"].satisfied and got["C8"].satisfied and not got["C1"].satisfied  # per trigger: needs 1
    assert got["C13"].satisfied and got["C13"].requirement.reading.probability == "trigger"
    assert got["C6"].satisfied and got["C6"].requirement.reading.probability == "trigger"
    assert got["C11"].value == pytest.approx(got["C8"].value) and got["C12"].value == pytest.approx(got["C5"].value)


def test_read_backs_say_each_new_form(tmp_path):
    got = _results(tmp_path, "knuth-yao", DIE, DIE_CASES)
    says = {
        "E1": "every time it becomes true that {s = 1} holds (holding at the start counts)",
        "M1": "in every stretch of steps where {s = 1 | s = 3} holds",
        "M3": "from the first state after the first stretch where {s = 1 | s = 3} holds",
        "D1": "it goes on holding in at least 3 consecutive states",
        "D2": "there are 4 consecutive states in which {s = 1 | s = 3} holds",
        "N1": "for the first 4 steps, if {s = 1} holds then within 1 step, {s = 3} holds",
    }
    for rid, text in says.items():
        assert text in " ".join(got[rid].requirement.readback.split()), (rid, got[rid].requirement.readback)
    assert "holds holds" not in " ".join(r.requirement.readback for r in got.values())


def test_on_a_domain_against_the_formula_over_its_labels(tmp_path):
    (tmp_path / "small.domain").write_text(textwrap.dedent(SMALL_DOMAIN).lstrip("\n"))
    lines = [
        "G1: Every location shall be visited at least once.",
        "E1: When r0 is at b becomes true, r1 is at b shall hold within 4 steps with probability at least 0.5.",
        "Q1: PCTL Pmax=? [" + _edge('"E1_p"', '(P>=0.5 [F<=4 "E1_s"])') + "]",
        "E2: In mode r0 is at b, eventually r1 is at c.",
        "Q2: PCTL Pmax=? [" + _in_mode('"E2_q"', '("E2_q" U ("E2_p" & "E2_q"))') + "]",
        "E3: r0 shall eventually be at a for at least 2 steps under every policy with probability at least 0.1.",
        "Q3: PCTL Pmin=? [" + _edge('"E3_p"', _chain('"E3_p"', 2)) + "]",
    ]
    (tmp_path / "m.req").write_text('mission "small" uses "small.domain"\n' + "\n".join(lines) + "\n")
    got = {r.requirement.id: r for r in verify(prepare(tmp_path / "m.req", CompileOptions())).results}
    for new, pctl in (("E1", "Q1"), ("E2", "Q2"), ("E3", "Q3")):
        assert got[new].value == pytest.approx(got[pctl].value, abs=1e-9), new
    assert "r0 is in b" in got["E2"].requirement.readback or "r0 is at b" in got["E2"].requirement.readback


def test_agent_sentences_after_a_leading_clause_on_a_domain(tmp_path):
    """'r1 shall be at c' after a trigger or a scope (was E0101 "unexpected 'shall'"): the same as the condition
    form, and against the formula written over the requirement's own labels."""
    (tmp_path / "small.domain").write_text(textwrap.dedent(SMALL_DOMAIN).lstrip("\n"))
    lines = [
        "G1: Every location shall be visited at least once.",
        "A1: When r0 is at b becomes true, r1 shall be at c within 3 steps with probability at least 0.5.",
        "B1: When r0 is at b becomes true, r1 is at c shall hold within 3 steps with probability at least 0.5.",
        "P1: PCTL Pmax=? [" + _edge('"A1_p"', '(P>=0.5 [F<=3 "A1_s"])') + "]",
        "A2: In mode r0 is at b, r1 shall never be at c.",
        "B2: In mode r0 is at b, it is never the case that r1 is at c.",
        "P2: PCTL Pmax=? [" + _in_mode('"A2_q"', '(!("A2_q" U ("A2_p" & "A2_q")))') + "]",
        "A3: Whenever the mode switches to r0 is at d, r0 shall eventually be at c.",
        "B3: Whenever the mode switches to r0 is at d, eventually r0 is at c.",
        "P3: PCTL Pmax=? [" + _edge('"A3_p"', '(F "A3_s")') + "]",
        "A4: Whenever r0 is at b, r1 shall eventually be at c under every policy with probability at least 0.1.",
        "P4: PCTL Pmin=? [G (!\"A4_p\" | (F \"A4_s\"))]",
        # 'every robot shall never be at c' means no robot is there, as it does without the scope
        "A5: In mode r0 is at b, every robot shall never be at c.",
        "B5: In mode r0 is at b, no robot shall ever be at c.",
    ]
    (tmp_path / "m.req").write_text('mission "small" uses "small.domain"\n' + "\n".join(lines) + "\n")
    got = {r.requirement.id: r for r in verify(prepare(tmp_path / "m.req", CompileOptions())).results}
    for new, same, pctl in (("A1", "B1", "P1"), ("A2", "B2", "P2"), ("A3", "B3", "P3"), ("A4", None, "P4")):
        assert got[new].value == pytest.approx(got[pctl].value, abs=1e-9), new
        if same:
            assert got[new].value == pytest.approx(got[same].value, abs=1e-9), new
            assert got[new].requirement.formula.replace(new, same) == got[same].requirement.formula, new
    assert got["A5"].requirement.formula.replace("A5", "B5") == got["B5"].requirement.formula
    assert got["A2"].requirement.reading.scope == "in_mode" and got["A1"].requirement.reading.probability == "trigger"


ERRORS = [
    ("R1: In mode {s = 2}, {s = 7} shall hold at step 3.", "In mode", "E0506", "between k and k steps"),
    ("R1: After mode {s = 2}, {s = 7} shall hold at most 2 times.", "After mode", "E0506", "global scope"),
    ("R1: Within 3 steps, {s = 7} shall eventually hold within 4 steps.", "within 4", "E0503", "Within 20 steps"),
    ("R1: {s = 7} shall always hold for at least 2 steps.", "for at least", "E0506", "for k consecutive steps"),
    ("R1: {s = 7} shall hold for 0 consecutive steps.", "0 consecutive", "E0504", "at least 1 step"),
    ("R1: Within 30 steps, whenever {s = 1} holds, {s = 3} shall hold within 20 steps.", "Within 30", "E0511",
     "per trigger"),
    # a time bound on 'in the long run' was silently dropped (LRA of the condition), leading or after it
    ("R1: In the long run, {s = 7} shall hold within 5 steps with probability at least 0.5.", "within 5", "E0503",
     "no time bound"),
    ("R1: Within 5 steps, in the long run, {s = 7} shall hold with probability at least 0.5.", "Within 5", "E0503",
     "no time bound"),
    ("R1: Between {s = 1} and {s = 7}, when {s = 3} becomes true, {s = 1} shall hold within 2 steps with "
     "probability at least 0.5.", "Between", "E0506", "conditional probability"),
    # a scope on 'in the long run' (or on one step) was dropped: LRA=? ["done"] while explain said "scope in mode"
    ('R1: In mode {s < 7}, in the long run, "done" shall hold with probability at least 0.5.', "In mode", "E0506",
     "takes no scope"),
    ('R1: After mode {s < 7}, in the long run, "done" shall hold with probability at least 0.5.', "After mode",
     "E0506", "takes no scope"),
    ('R1: Before {s = 7}, in the long run, "done" shall hold with probability at least 0.5.', "Before", "E0506",
     "takes no scope"),
    ('R1: After {s = 1}, in the long run, "done" shall hold with probability at least 0.5.', "After", "E0506",
     "M and P shall hold"),
    ('R1: What is the probability that, in mode {s < 7}, in the long run "done" holds?', "in mode", "E0506",
     "takes no scope"),
    ('R1: After {s = 1}, "done" shall hold at step 3.', "After", "E0506", "between k and k steps"),
    ('R1: Before {s = 1}, initially {s = 0}.', "Before", "E0506", "one step of the whole run"),
    # 'for at least k consecutive steps' has two readings: both are offered
    ('R1: "done" shall hold for at least 2 consecutive steps.', "for at least", "E0506", "for k consecutive steps"),
    ('R1: {s = 1} shall hold for at least N steps.', "N steps", "E0512", "no constant"),
    # a mission goal after a scope is no pattern
    ('R1: In mode {s < 7}, every location shall be visited.', "every location", "E0506", "eventually be at s"),
]


@pytest.mark.parametrize("line, needle, code, fragment", ERRORS, ids=[e[2] + "-" + e[3][:12] for e in ERRORS])
def test_unsupported_forms_get_a_located_error(tmp_path, line, needle, code, fragment):
    d = die_diagnostic(tmp_path, line)
    assert d.code == code and fragment in d.message + (d.hint or ""), (d.message, d.hint)
    assert d.span.line == 2 and d.span.column == line.index(needle) + 1, d.span
