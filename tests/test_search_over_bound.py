"""The stochastic engine's lower bound for costs until the mission is over (amarlc.search.damage.over_bound) is
admissible: on random small missions with damage, in every state of the model Storm builds, it is at most Storm's
least expected battery and risk until the mission is over from that state (both encodings); and, summed over
those states, at least a quarter of Storm's battery and a twentieth of its risk. The pattern database
(over_pattern, which the search takes the larger of with over_bound) likewise, with every location's visits kept
(then Storm's value) and with few kept (the others' only as their total)."""

from __future__ import annotations

import math
import random

from test_search_damage import _storm_states, _write

from amarlc import pipeline
from amarlc.ir.formula import Atom
from amarlc.options import CompileOptions


def test_the_bound_for_costs_until_over_is_below_storms_value_in_every_state(tmp_path):
    informative = mixed = patterns = forgot = 0
    partial = {"battery": [0.0, 0.0], "risk": [0.0, 0.0]}  # the same, few locations kept
    before = {"battery": 0.0, "risk": 0.0}
    kept = set()
    alone = {"battery": [0.0, 0.0], "risk": [0.0, 0.0]}  # the pattern database's bound alone (over_pattern)
    exact = {"battery": 0, "risk": 0}  # states where it is Storm's value
    total = {"battery": [0.0, 0.0], "risk": [0.0, 0.0]}  # per structure: the bounds' sum and Storm's values'
    for seed, encoding in [(seed, encoding) for seed in range(12) for encoding in ("compact", "thesis")]:
        folder = tmp_path / f"{seed}-{encoding}"
        folder.mkdir()
        path = _write(folder, seed)
        text = path.read_text()
        if "at least 1 times" in text and "more than 2 times" in text:  # caps that differ per location (the
            path.write_text(text + "G9: l1 shall be visited at most 1 times.\n")  # thesis's counters share a range)
            mixed += 1
        prepared = pipeline.prepare(path, CompileOptions(engine="search", pictures=False, masks=False,
                                                         encoding=encoding))
        search = prepared.source.search_input()[0]
        st = None
        for structure in ("battery", "risk"):
            st, states = _storm_states(search, f'R{{"{structure}"}}min=? [F "end"]', st)
            bound = st.cost(structure, Atom("end")).heuristic
            pattern = st.over_pattern(structure)
            patterns += pattern is not None
            # the same with room for few locations' visits: the others' only as their total
            agents = (2 * len(search.problem.locations)) ** len(search.problem.agents)
            smalls = [b for b in (st.over_pattern(structure, size=n * agents) for n in (12, 150)) if b is not None]
            forgot += sum(len(b.pattern) < len(search.problem.locations) for b in smalls)
            kept.update(len(b.pattern) for b in smalls)
            old = st.over_bound(structure)
            for state, storm_value in states():
                h = bound(state)
                assert h <= storm_value + 1e-9 * max(1.0, abs(storm_value)) or math.isinf(storm_value), (
                    seed, structure, state, h, storm_value, path.read_text(), (folder / "random.domain").read_text())
                for small in smalls:
                    assert small(state) <= storm_value + 1e-9 * max(1.0, abs(storm_value)) or math.isinf(
                        storm_value), (seed, structure, small.pattern, state, small(state), storm_value)
                    if 0 < storm_value < math.inf:
                        partial[structure][0] += small(state)
                        partial[structure][1] += storm_value
                if 0 < storm_value < math.inf:
                    before[structure] += old(state)
                if pattern is not None and 0 < storm_value < math.inf:
                    alone[structure][0] += pattern(state)
                    alone[structure][1] += storm_value
                    exact[structure] += abs(pattern(state) - storm_value) <= 1e-9 * max(1.0, storm_value)
                if 0 < h < math.inf:
                    informative += 1
                if 0 < storm_value < math.inf:
                    total[structure][0] += h
                    total[structure][1] += storm_value
    assert informative > 100, informative  # the bound is not zero everywhere
    assert mixed >= 2, mixed
    # and sharp: the damaging moves paid first, the damage events binomial, the moves out of the caps filled
    # (before, (1 - d)^K times the least damage-free cost: 0.10 of Storm's values for battery, 0.02 for risk)
    ratios = {structure: h / v for structure, (h, v) in total.items()}
    assert ratios["battery"] >= 0.25 and ratios["risk"] >= 0.05, ratios
    # the pattern database (over_pattern) applies to most of them (not with `agents may stop`, nor where a move
    # is not counted under a cap), keeps every location's visits on these small missions and is then Storm's
    # value in every state; with few locations kept (the others' visits only as their total: 0 to 5 here) it is
    # still admissible, and sharper than over_bound alone (0.31 of Storm's battery, 0.06 of its risk)
    assert patterns >= 24 and forgot >= 24 and {0, 1} <= kept and max(kept) >= 3, (patterns, forgot, kept)
    assert ratios["battery"] >= 0.99 and ratios["risk"] >= 0.99, ratios
    assert all(alone[s][0] >= 0.99 * alone[s][1] for s in alone), alone
    assert all(partial[s][0] >= 0.4 * partial[s][1] for s in partial), partial
