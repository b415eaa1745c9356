"""A sharper, dearer bound taken when the stochastic search stops open (amarlc.search.stochastic.Objective.refine,
`_refined`: every state of the greedy graph gets it, then the backups, until the greedy graph is all refined). On
small patrols whose whole model Storm builds, with over_bound's flows as the refine (damage.FLOW_SIZE made 0, so
that they are not the bound itself, as on teams too large for them): the interval a short search ends with
contains Storm's optimum, and its lower end is at least, somewhere above, the one without the refine; a
probability's upper bound refined likewise stays above Storm's Pmax; a refine that is never sharper changes
nothing; and the objective carries the refine only where the flows are not every state's bound."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from amarlc import pipeline
from amarlc.ir.formula import Atom
from amarlc.options import CompileOptions
from amarlc.search import damage, stochastic
from test_search_damage import _storm_states
from test_search_over_stuck import FORMULA, _patrol

PATROLS = [(5, 2, 1, 2, "0.02"), (5, 3, 1, 2, "0.3"), (6, 2, 1, 2, "0.3"), (6, 3, 2, 3, "0.02")]
OPEN = lambda lo, hi: True  # noqa: E731  (an open query: whatever interval the budget leaves)


def _mission(tmp_path, case, formula: str = FORMULA):
    folder = tmp_path / "-".join(map(str, case))
    folder.mkdir()
    prepared = pipeline.prepare(_patrol(folder, *case), CompileOptions(engine="search", pictures=False, masks=False))
    st, states = _storm_states(prepared.source.search_input()[0], formula)
    st.over_pattern = lambda *a, **k: None  # over_bound alone, as on the bench's patrols (no pattern database)
    optimum = next(v for s, v in states() if s == st.model.init)
    return st, optimum


def _sound(lo: float, optimum: float, hi: float) -> bool:
    slack = 1e-9 * max(1.0, abs(optimum))
    return lo <= optimum + slack and optimum <= hi + slack


def test_the_refined_interval_holds_storms_optimum_and_is_sharper(tmp_path, monkeypatch):
    monkeypatch.setattr(damage, "FLOW_SIZE", 0)  # the flows as the refine, not the bound
    raised = 0
    for case in PATROLS:
        st, optimum = _mission(tmp_path, case)
        objective = st.cost("battery", Atom("end"))
        assert objective.refine is not None, case
        plain = replace(objective, refine=None)
        for budget in (5, 40, 200):
            with_it = stochastic.solve(st.model, objective, budget, decided=OPEN)
            without = stochastic.solve(st.model, plain, budget, decided=OPEN)
            assert _sound(with_it.lower, optimum, with_it.upper), (case, budget, with_it, optimum)
            assert with_it.lower >= without.lower - 1e-12, (case, budget, with_it.lower, without.lower)
            value = stochastic.evaluate(st.model, with_it.policy, objective)
            assert value >= optimum - 1e-9 * optimum, (case, value, optimum)
            raised += with_it.lower > without.lower + 1e-9
    assert raised >= 3, raised  # the refine raises the lower end (else the test tests nothing)


def test_a_refined_upper_bound_holds_storms_greatest_probability(tmp_path):
    for case in PATROLS[:2]:
        st, optimum = _mission(tmp_path, case, 'Pmax=? [F "done"]')
        sharp = st.probability(Atom("done"))
        loose = replace(sharp, heuristic=lambda s: 1.0, refine=sharp.heuristic)
        for budget in (3, 30):
            refined = stochastic.solve(st.model, loose, budget, decided=OPEN)
            plain = stochastic.solve(st.model, replace(loose, refine=None), budget, decided=OPEN)
            assert _sound(refined.lower, optimum, refined.upper), (case, budget, refined, optimum)
            assert refined.upper <= plain.upper + 1e-12, (case, budget, refined.upper, plain.upper)


def test_a_refine_never_sharper_changes_nothing(tmp_path):
    for case in PATROLS[:2]:
        st, _ = _mission(tmp_path, case)
        for objective in (st.cost("battery", Atom("end")), st.probability(Atom("done"))):
            first = stochastic.solve(st.model, objective, 40, decided=OPEN)
            never = -math.inf if objective.kind == "cost" else math.inf
            for other in (replace(objective, refine=objective.heuristic), replace(objective, refine=lambda s: never)):
                again = stochastic.solve(st.model, other, 40, decided=OPEN)
                assert (again.policy, again.expanded, again.lower, again.upper, again.value) == \
                    (first.policy, first.expanded, first.lower, first.upper, first.value), case


def test_the_refine_stops_at_its_count_and_repeats_itself(tmp_path, monkeypatch):
    """REFINE_STATES caps the refines by count (not seconds): a cap of a few states takes at most that many, the
    interval stays sound and between the unrefined and the fully refined ones, and two runs give the same."""
    monkeypatch.setattr(damage, "FLOW_SIZE", 0)
    st, optimum = _mission(tmp_path, PATROLS[3])
    objective = st.cost("battery", Atom("end"))
    calls = []

    def counted(s):
        calls.append(s)
        return objective.refine(s)

    full = stochastic.solve(st.model, objective, 40, decided=OPEN)
    plain = stochastic.solve(st.model, replace(objective, refine=None), 40, decided=OPEN)
    assert full.lower > plain.lower + 1e-9  # (else a cap would not show)
    monkeypatch.setattr(stochastic, "REFINE_STATES", 3)
    runs = []
    for _ in range(2):
        calls.clear()
        capped = stochastic.solve(st.model, replace(objective, refine=counted), 40, decided=OPEN)
        assert len(calls) <= 3, len(calls)
        assert _sound(capped.lower, optimum, capped.upper), (capped, optimum)
        assert plain.lower - 1e-12 <= capped.lower <= full.lower + 1e-12, (plain.lower, capped.lower, full.lower)
        runs.append((capped.lower, capped.upper, capped.value, capped.policy, list(calls)))
    assert runs[0] == runs[1]


@pytest.mark.parametrize("flow_size, refines", [(damage.FLOW_SIZE, False), (0, True)])
def test_the_refine_only_where_the_flows_are_not_the_bound(tmp_path, monkeypatch, flow_size, refines):
    monkeypatch.setattr(damage, "FLOW_SIZE", flow_size)
    st, _ = _mission(tmp_path, PATROLS[0])
    objective = st.cost("battery", Atom("end"))
    assert (objective.refine is not None) == refines
    init = st.model.init
    assert objective.bound(init) >= objective.heuristic(init)
    if refines:  # the flows are sharper than the cheap bound at the start (what the refine is for)
        assert objective.refine(init) > objective.heuristic(init)


def test_an_open_search_goes_on_while_its_interval_closes(tmp_path):
    """`solve`'s `extend`: past its budget, a search whose interval narrows fast enough goes on (a quarter of the
    budget at a time), within budget + extend, and may close on Storm's optimum; the interval stays sound, and a
    search that is not extended (its upper bound still infinite: nothing to extrapolate) ends as without it."""
    extended = 0
    for case in (PATROLS[3], (6, 3, 1, 2, "0.3")):  # they close at 1,242 and 942 expansions
        st, optimum = _mission(tmp_path, case)
        objective = replace(st.cost("battery", Atom("end")), refine=None)
        for budget in (400, 800):
            plain = stochastic.solve(st.model, objective, budget, decided=OPEN)
            longer = stochastic.solve(st.model, objective, budget, decided=OPEN, extend=2 * budget)
            assert _sound(longer.lower, optimum, longer.upper), (case, budget, longer, optimum)
            if longer.converged:
                assert longer.expanded <= 3 * budget, (case, budget, longer.expanded)
                assert abs(longer.lower - optimum) <= 1e-6 * optimum, (case, longer.lower, optimum)
                extended += not plain.converged
            elif math.isinf(plain.upper):
                assert (longer.lower, longer.upper, longer.expanded) == (plain.lower, plain.upper, plain.expanded)
    assert extended >= 2, extended  # the extension closes intervals the budget alone leaves open


def test_closing_reads_the_last_two_widths():
    closing = stochastic._closing
    assert not closing([(0, 1.0)], 10**6)  # one width: no rate
    assert not closing([(0, math.inf), (100, 2.0)], 10**6)
    assert not closing([(0, 1.0), (100, 1.0)], 10**6)  # not narrowing
    assert closing([(0, 3.0), (100, 2.0)], 200)  # 1 per 100 expansions: 2 more closes in 200
    assert not closing([(0, 3.0), (100, 2.0)], 199)
