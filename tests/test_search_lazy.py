"""Lazy evaluation of a sharper bound in the stochastic search (amarlc.search.stochastic.Objective.refine: taken only
for a state about to be expanded, `_Graph.sharpen`, and in the closing and planning helpers): on small patrols whose
whole model Storm builds, the search with the cheap bound as its heuristic and over_bound's flows as its refine
(damage.Stochastic.over_bound_parts) proves Storm's optimum, as the search with the flows from the start does; a
probability with a trivial heuristic and the relaxation's bound as its refine proves Storm's Pmax; and a refine that
is never sharper changes nothing (the same policy, expansions and interval)."""

from __future__ import annotations

import math
from dataclasses import replace

from amarlc import pipeline
from amarlc.ir.formula import Atom
from amarlc.options import CompileOptions
from amarlc.search import stochastic
from test_search_damage import _storm_states
from test_search_over_stuck import FORMULA, _patrol

PATROLS = [(5, 2, 1, 2, "0.02"), (5, 3, 1, 2, "0.3"), (6, 2, 1, 2, "0.3")]


def _mission(tmp_path, case, formula: str = FORMULA):
    folder = tmp_path / "-".join(map(str, case))
    folder.mkdir()
    prepared = pipeline.prepare(_patrol(folder, *case), CompileOptions(engine="search", pictures=False, masks=False))
    st, states = _storm_states(prepared.source.search_input()[0], formula)
    optimum = next(v for s, v in states() if s == st.model.init)
    return st, optimum


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-6 * max(1.0, abs(b))


def test_the_lazy_flows_give_storms_optimum_on_small_patrols(tmp_path):
    sharpened = 0
    for case in PATROLS:
        st, optimum = _mission(tmp_path, case)
        cheap, sharp = st.over_bound_parts("battery", standing=True)
        assert sharp is not None  # (teams of 2 and 3 on 5-6 points: the flows apply)
        target = st.cost("battery", Atom("end")).target
        eager = stochastic.Objective("cost", target, sharp, "battery")
        lazy = stochastic.Objective("cost", target, cheap, "battery", refine=sharp)
        for objective in (eager, lazy):
            graphs = []
            real = stochastic._Graph

            class Keep(real):  # the graph `solve` made, to count the states the refine sharpened
                def __init__(self, *a, **k):
                    super().__init__(*a, **k)
                    graphs.append(self)

            stochastic._Graph = Keep
            try:
                solved = stochastic.solve(st.model, objective, 20_000)
            finally:
                stochastic._Graph = real
            assert solved.converged, (case, solved.lower, solved.upper)
            assert _close(solved.lower, optimum) and _close(solved.value, optimum), (case, solved, optimum)
            assert solved.lower <= optimum + 1e-9 * optimum, (case, solved.lower, optimum)  # sound
            value = stochastic.evaluate(st.model, solved.policy, objective)
            assert _close(value, optimum), (case, value, optimum)
            if objective is lazy:
                sharpened += graphs[0].sharpened
                # the cheap bound is below the flows somewhere (else the test would not test laziness)
                assert any(cheap(s) < sharp(s) - 1e-9 for s in graphs[0].keys), case
    assert sharpened > 0


def test_a_lazy_upper_bound_gives_storms_greatest_probability(tmp_path):
    for case in PATROLS[:2]:
        st, optimum = _mission(tmp_path, case, 'Pmax=? [F "done"]')
        sharp = st.probability(Atom("done"))
        lazy = replace(sharp, heuristic=lambda s: 1.0, refine=sharp.heuristic)
        for objective in (sharp, lazy):
            solved = stochastic.solve(st.model, objective, 20_000)
            assert solved.converged and _close(solved.upper, optimum), (case, solved.lower, solved.upper, optimum)
            assert optimum <= solved.upper + 1e-9, (case, solved.upper, optimum)  # sound
            assert _close(stochastic.evaluate(st.model, solved.policy, objective), optimum), case


def test_a_refine_never_sharper_changes_nothing(tmp_path):
    for case in PATROLS[:2]:
        st, _ = _mission(tmp_path, case)
        plain = st.cost("battery", Atom("end"))
        for objective in (plain, st.probability(Atom("done"))):
            same = replace(objective, refine=objective.heuristic)  # equal, so never sharper
            low = replace(objective, refine=lambda s: -math.inf if objective.kind == "cost" else math.inf)
            first = stochastic.solve(st.model, objective, 3_000, decided=lambda lo, hi: True)
            for other in (same, low):
                again = stochastic.solve(st.model, other, 3_000, decided=lambda lo, hi: True)
                assert (again.policy, again.expanded, again.lower, again.upper, again.value) == \
                    (first.policy, first.expanded, first.lower, first.upper, first.value), case
            # and the damage-free plans (lazy A*) and the closing helper likewise
            if objective.kind == "cost":
                assert stochastic.replanned(st.model, same) == stochastic.replanned(st.model, objective)
                assert stochastic.completed(st.model, same, {}, 3_000) == \
                    stochastic.completed(st.model, objective, {}, 3_000)


def test_the_lazy_flows_wired_through_the_objective(tmp_path, monkeypatch):
    """damage.LAZY_FLOWS on: the least battery until over takes over_bound's cheap bound as its heuristic and the flows
    as its refine (over_bounds), and the search still proves Storm's optimum; off (the default), no refine."""
    from amarlc.search import damage

    st, optimum = _mission(tmp_path, PATROLS[0])
    assert st.cost("battery", Atom("end")).refine is None
    monkeypatch.setattr(damage, "LAZY_FLOWS", True)
    objective = st.cost("battery", Atom("end"))
    assert objective.refine is not None
    solved = stochastic.solve(st.model, objective, 20_000)
    assert solved.converged and _close(solved.lower, optimum) and _close(solved.value, optimum), (solved, optimum)
    assert objective.bound(st.model.init) >= objective.heuristic(st.model.init)
