"""The stochastic engine's upper bound for the greatest probability of completing (amarlc.search.damage, the
`probability` objective's heuristic) is admissible: on random small missions with damage, in every state of the
model Storm builds, it is at least Storm's Pmax of completing from that state (both encodings). The missions have
1 to 3 robots and visit caps, so the parts added for the patrol (the last undamaged agent's bound with its exits and
its last move, the visits that no longer fit under the caps, no agent left) are exercised where they are sharper than
the relaxation alone; an unsound part shows up as a state whose bound is below Storm's value."""

from __future__ import annotations

from test_search_damage import _random_models, _write

from amarlc.ir.formula import Atom


def test_the_bound_for_the_probability_of_completing_is_above_storms_value_in_every_state(tmp_path):
    informative = zero = one_left = 0
    for st, states, where in _random_models(tmp_path, _write, range(16), 'Pmax=? [F "done"]'):
        bound = st.probability(Atom("done")).heuristic
        for state, value in states():
            h = bound(state)
            assert h >= value - 1e-9, (where, state, h, value)
            if h < 1.0 and value > 0:
                informative += 1
            if h == 0.0 and st._active(state) > 0:
                zero += 1  # proved impossible while an agent can still move
            if st._active(state) == 1 and 0 < value and abs(h - value) <= 1e-9 < 1.0 - h:
                one_left += 1  # the last agent's bound is exact below 1
    assert informative > 100, informative
    assert zero > 100, zero
    assert one_left > 20, one_left
