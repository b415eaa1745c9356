"""The stochastic front's penalised bounds (amarlc.search.penalised) are admissible: on random small missions with
damage, in every state of the model Storm builds where the mission is not over yet, the pattern database of
k x battery + a tie-break per move + l if the mission ends stuck is at most Storm's least expected value of that sum
until the mission is over from that state (with every location's visits kept, and with few kept: the others' only
as their total), and equal to it where every location is kept; and its Lagrangian bound of the lexicographic
corner (`lexicographic_bound`) is at most Storm's corner (amarlc.storm.lexicographic_corner) at the initial state,
and is it on most of these missions."""

from __future__ import annotations

import math

import pytest

from stormpy.developer import storage
from test_search_damage import _storm_states, _write

from amarlc import pipeline, storm
from amarlc.ir.formula import Atom
from amarlc.options import CompileOptions
from amarlc.search.penalised import lexicographic_bound, penalised_pattern
from amarlc.search.stochastic import LEX_TOLERANCE

TIE = 1e-7
PENALTIES = (0.0, 3.0, 40.0)


def _penalised_values(st, built, program, k: float, penalty: float) -> list[float]:
    """Storm's least expected k x battery + TIE per move + penalty x P(ending stuck) until "end", in every state."""
    moves = {a for a in st.model.actions if a not in ("done", "end", "stop")}
    vector = (k * storm.reward_vector(built, "battery") + TIE * storm.choice_vector(built, moves)
              + penalty * storm.entry_vector(built, "stuck"))
    m = built.model
    name = f"__penalised_{len(m.reward_models)}"
    m.add_reward_model(name, storage.SparseRewardModel(optional_state_action_reward_vector=list(vector)))
    return storm.state_values(built, storm.parse_property(program, f'R{{"{name}"}}min=? [F "end"]'))


@pytest.mark.parametrize("seeds", [pytest.param(6, id="fast"), pytest.param(40, marks=pytest.mark.slow, id="slow")])
def test_the_penalised_bounds_are_below_storms_values_in_every_state(tmp_path, seeds):
    compared = applied = exact_everywhere = 0
    corners = sharp = 0
    few = [0.0, 0.0]  # with few locations kept: the bounds' sum and Storm's values'
    for seed in range(seeds):
        folder = tmp_path / str(seed)
        folder.mkdir()
        path = _write(folder, seed)
        context = (seed, path.read_text(), (folder / "random.domain").read_text())
        prepared = pipeline.prepare(path, CompileOptions(engine="search", pictures=False, masks=False))
        search = prepared.source.search_input()[0]
        st, states = _storm_states(search, 'R{"battery"}min=? [F "end"]')
        search_model = st.model
        program = storm.parse_prism(search.model_text)
        built = storm.build(program, [storm.parse_property(program, 'R{"battery"}min=? [F "end"]')], full=True)
        agents = (2 * len(st.problem.locations)) ** len(st.problem.agents)
        full = penalised_pattern(st, {"battery": 1.0}, PENALTIES, TIE)
        if full is None:
            continue  # `agents may stop`, or a move not counted under a cap: not applied (over_pattern's cases)
        applied += 1
        small = penalised_pattern(st, {"battery": 1.0}, PENALTIES, TIE, size=12 * agents)
        listed = list(states())
        over = search_model.labels["end"]
        for n, penalty in enumerate(PENALTIES):
            values = _penalised_values(st, built, program, 1.0, penalty)
            exact = True
            for (state, _), storm_value in zip(listed, values):
                if over(state):
                    continue  # the mission is over: the search's target, worth 0 (the penalty is paid on entering)
                compared += 1
                for bound in [full[n]] + ([small[n]] if small is not None else []):
                    b = bound(state)
                    assert b <= storm_value + 1e-9 * max(1.0, abs(storm_value)) or math.isinf(storm_value), (
                        penalty, bound.pattern, state, b, storm_value, context)
                if math.isinf(storm_value):
                    continue
                exact = exact and (len(full[n].pattern) < len(st.problem.locations)
                                   or abs(full[n](state) - storm_value) <= 1e-9 * max(1.0, storm_value))
                if small is not None and len(small[n].pattern) < len(st.problem.locations):
                    few[0] += small[n](state)
                    few[1] += storm_value
            exact_everywhere += exact
        # the lexicographic corner at the initial state: Storm's, against the Lagrangian bound of each penalty
        completes = st.probability(Atom("done")).heuristic
        moves = {a for a in search_model.actions if a not in ("done", "end", "stop")}
        vector = storm.reward_vector(built, "battery") + TIE * storm.choice_vector(built, moves)
        corner = storm.lexicographic_corner(built, program, vector, "done", "end")
        if corner.policy is None or abs(completes(search_model.init) - corner.pmax) > 1e-9:
            continue  # no tight policy ends the mission, or the relaxation's probability is not the greatest
        corners += 1
        slack = (full[0].moves + 1) * (LEX_TOLERANCE + 1e-15) + 1e-12
        best = -math.inf
        for n, penalty in enumerate(PENALTIES):
            b = lexicographic_bound(full[n], penalty, completes, slack)(search_model.init)
            assert b <= corner.policy.value + 1e-6 * max(1.0, corner.policy.value), (penalty, b, corner, context)
            best = max(best, b)
        sharp += abs(best - corner.policy.value) <= 1e-5 * max(1.0, corner.policy.value)
    # applied where over_pattern is (not with `agents may stop`: 18 of 40 here), then Storm's value in every state
    # with every location kept; with few kept, 0.43 of Storm's values summed; the corner's bound is Storm's corner on
    # 4 of the 5 missions whose relaxation gives the greatest probability
    assert applied >= seeds // 4 and compared > 50 * seeds, (applied, compared)
    assert exact_everywhere == len(PENALTIES) * applied, (exact_everywhere, applied)
    assert few[0] >= 0.3 * few[1], few
    assert corners >= seeds // 10 and sharp >= corners // 2 and (seeds < 40 or sharp >= 3), (corners, sharp)
