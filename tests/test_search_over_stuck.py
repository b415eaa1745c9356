"""The stochastic engine's lower bound for costs until the mission is over counts where the agents stand
(amarlc.search.damage.over_bound: an agent in a place with no route into the union of the places it may end
blocked next to must still leave it; a placement whose agents cannot arrive within the visits left is none; and,
for teams, the least-cost flows of the damage-free runs that end done or stuck, `_ending_flows`): on small patrols
(a ring with a chord, a hot zone whose routes damage, two to four robots) and on random missions of up to four
robots, in every state of the model Storm builds, the bound is at most Storm's least expected battery until the
mission is over from that state; on the patrols, summed over those states, it is sharper than the same bound that
ignores where the agents stand (which the front's weighted sums still take), and within 4 % of Storm's optimum at
the start (the tests fail on the bound before the flows). The compiled flows are checked against enumeration, and
the search with them answers two patrols exactly."""

from __future__ import annotations

import math
import random

import pytest

from amarlc import pipeline
from amarlc.options import CompileOptions
from test_search_damage import _storm_states

FORMULA = 'R{"battery"}min=? [F "end"]'


def _patrol(folder, n: int, k: int, need: int, cap: int, damage: str):
    """A ring of n points with a chord, k robots spread over it, two hot points whose routes damage."""
    pts = [f"p{i}" for i in range(n)]
    hot = {pts[n // 2 - 1], pts[n // 2]}
    routes = [(pts[i], pts[(i + 1) % n], 2 + (i % 3 == 0)) for i in range(n)] + [(pts[0], pts[n // 2], 3)]
    lines = [f'domain "ring {n}"', "locations " + " ".join(pts), "kind point: " + " ".join(pts),
             "zone hot: " + " ".join(sorted(hot)), "cost battery", "agent type robot"]
    lines += [f"agent r{i}: robot at p{(i * n) // k % n}" for i in range(k)]
    lines += [f"route {a} <-> {b}: battery {c}" + (f", risk 0.05, damage {damage}" if a in hot or b in hot else "")
              for a, b, c in routes]
    (folder / "ring.domain").write_text("\n".join(lines) + "\n")
    path = folder / "ring.req"
    path.write_text('mission "ring" uses "ring.domain"\n'
                    f"G1: Every point shall be visited at least {need} times.\n"
                    f"G2: No point shall be visited more than {cap} times.\n"
                    "G3: When the mission is complete, no robot shall be in a hot zone.\n"
                    "R1: Minimise the expected battery until the mission is over.\n")
    return path


def _random(folder, seed: int):
    """A random connected domain of 4-5 places, 2-4 robots, visits capped (so that a team can get stuck)."""
    rng = random.Random(seed)
    n = rng.randint(4, 5)
    locs = [f"l{i}" for i in range(n)]
    hot = rng.sample(locs[1:], rng.randint(1, 2))
    edges = {tuple(sorted((locs[i], locs[rng.randrange(i)]))) for i in range(1, n)}
    for _ in range(rng.randint(0, n)):
        edges.add(tuple(sorted(rng.sample(locs, 2))))
    lines = [f'domain "random {n}"', "locations " + " ".join(locs), "kind point: " + " ".join(locs),
             f"zone hot: {' '.join(hot)}", "cost battery", "agent type robot"]
    lines += [f"agent r{i}: robot at {rng.choice(locs)}" for i in range(rng.randint(2, 4))]
    for a, b in sorted(edges):
        damage = f", damage {rng.choice(['0.02', '0.3'])}" if a in hot or b in hot else ""
        lines.append(f"route {a} <-> {b}: battery {rng.randint(1, 4)}{damage}")
    (folder / "random.domain").write_text("\n".join(lines) + "\n")
    path = folder / "random.req"
    path.write_text('mission "random" uses "random.domain"\n'
                    "G1: Every point shall be visited at least 1 times.\n"
                    f"G2: No point shall be visited more than {rng.randint(1, 2)} times.\n"
                    + ("G3: When the mission is complete, no robot shall be in a hot zone.\n" if rng.random() < 0.5
                       else "")
                    + "R1: Minimise the expected battery until the mission is over.\n")
    return path


def _states(path, encoding: str = "compact"):
    """The Stochastic view of a mission and, for every state of the whole model Storm builds, (the state as the
    engine's tuple, Storm's least expected battery until over there)."""
    prepared = pipeline.prepare(path, CompileOptions(engine="search", pictures=False, masks=False, encoding=encoding))
    return _storm_states(prepared.source.search_input()[0], FORMULA)


def _admissible(bound, value, state, context) -> None:
    assert bound <= value + 1e-9 * max(1.0, abs(value)) or math.isinf(value), (state, bound, value, context)


def _patrols_against_storm(tmp_path, cases) -> tuple[dict, dict]:
    """Per patrol (n, k, need, cap, damage): the bound below Storm's value in every state; (its sum over the states
    against Storm's, and the same bound that ignores where the agents stand), and its ratio at the initial state."""
    sharp, start = {}, {}
    for n, k, need, cap, damage in cases:
        folder = tmp_path / f"{n}x{k}-{need}{cap}-{damage}"
        folder.mkdir()
        st, states = _states(_patrol(folder, n, k, need, cap, damage))
        bound = st.over_bound("battery", standing=True)
        before = st.over_bound("battery")  # where the agents stand not weighed (the bound as it was)
        total = [0.0, 0.0, 0, 0.0]
        for state, value in states():
            b = bound(state)
            _admissible(b, value, state, folder.name)
            if 0 < value < math.inf:
                total[0] += b
                total[1] += value
                total[2] += 1
                total[3] += before(state)
            if state == st.model.init:
                start[folder.name] = b / value
        assert total[2] > 100, (folder.name, total)
        sharp[folder.name] = (total[0] / total[1], total[3] / total[1])
    return sharp, start


def test_the_bound_where_the_agents_stand_is_below_storms_value_on_small_patrols(tmp_path):
    sharp, start = _patrols_against_storm(tmp_path, [(5, 2, 1, 2, "0.02"), (5, 3, 1, 2, "0.3"), (6, 2, 1, 2, "0.3"),
                                                     (5, 2, 2, 3, "0.02")])
    # where the agents stand counts: the same bound that ignores it gives 0.38, 0.26, 0.43, 0.47 of Storm's values
    # summed over these patrols' states; with the flows (over_bound's _ending_flows) 0.91, 0.78, 0.75, 0.93 (mean
    # 0.84; before them, where the agents stand weighed by placements: 0.48, 0.38, 0.55, 0.55, mean 0.49)
    mean = sum(new for new, _ in sharp.values()) / len(sharp)
    assert mean >= 0.8 and mean >= sum(old for _, old in sharp.values()) / len(sharp) + 0.3, sharp
    # and where the search starts, with the patrol's small damage: within 4 % of Storm's optimum
    assert all(start[name] >= 0.96 for name in start if name.endswith("0.02")), start


@pytest.mark.slow
def test_the_flow_bound_is_below_storms_value_on_patrols_of_three_and_four_robots(tmp_path):
    """Rings of 6 with 4 robots (visits 1 to 2) and 3 robots (visits 2 to 3): 23,035 and 50,121 states."""
    sharp, start = _patrols_against_storm(tmp_path, [(6, 4, 1, 2, "0.02"), (6, 3, 2, 3, "0.02")])
    assert all(new >= 0.9 for new, _ in sharp.values()), sharp
    assert all(ratio >= 0.96 for ratio in start.values()), start


def test_the_flows_are_the_least_cost_flows_by_enumeration():
    """amarlc.search.placements._ending_flow (successive shortest paths, compiled) against every integral flow of
    small random networks: routes taken 0 to 3 times, entries between lo and room, each location left as often as
    entered give or take the agents standing there and ending there (up to `spare` of them where harmed)."""
    import itertools

    import numpy as np

    from amarlc.search import placements

    rng = random.Random(3)
    checked = feasible = 0
    for _ in range(60):
        L = rng.randint(2, 3)
        arcs = sorted({(a, b) for a in range(L) for b in range(L) if a != b and rng.random() < 0.7})
        if not arcs:
            continue
        cost = [rng.choice([1.0, 2.0, 3.0]) for _ in arcs]
        room = [rng.randint(0, 3) for _ in range(L)]
        lo = [rng.randint(0, r) if rng.random() < 0.6 else 0 for r in room]
        here = [rng.randint(0, 2) for _ in range(L)]
        ends = [rng.random() < 0.5 for _ in range(L)]
        harmed = [rng.random() < 0.5 for _ in range(L)]
        spare = rng.randint(0, 1)
        best = math.inf
        for mult in itertools.product(range(4), repeat=len(arcs)):
            into = [sum(m for m, (_, b) in zip(mult, arcs) if b == y) for y in range(L)]
            out = [sum(m for m, (a, _) in zip(mult, arcs) if a == y) for y in range(L)]
            if any(not lo[y] <= into[y] <= room[y] for y in range(L)):
                continue
            left = [into[y] + here[y] - out[y] for y in range(L)]  # the agents that end at y
            if any(v < 0 for v in left):
                continue
            # the agents ending where neither allowed end: at most `spare` in all, each where harmed
            if any(v > 0 and not ends[y] and not (spare and harmed[y]) for y, v in enumerate(left)):
                continue
            if sum(v for y, v in enumerate(left) if not ends[y]) > spare:
                continue
            best = min(best, sum(m * c for m, c in zip(mult, cost)))
        got = placements._ending_flow(L, np.array([a for a, _ in arcs]), np.array([b for _, b in arcs]),
                                      np.array(cost), np.array(room), np.array(lo), np.array(ends), np.array(here),
                                      np.array(harmed), spare)
        checked += 1
        feasible += best < math.inf
        assert got == best, (arcs, cost, room, lo, here, ends, harmed, spare, got, best)
    assert checked >= 50 and feasible >= 15, (checked, feasible)


def test_the_bound_where_the_agents_stand_is_below_storms_value_on_random_teams(tmp_path):
    checked = teams = 0
    for seed in range(10):
        folder = tmp_path / str(seed)
        folder.mkdir()
        path = _random(folder, seed)
        teams += path.parent.joinpath("random.domain").read_text().count("agent r") >= 3
        for encoding in ("compact", "thesis"):
            st, states = _states(path, encoding)
            bound = st.over_bound("battery", standing=True)
            cheap, _ = st.over_bound_parts("battery", standing=True)  # the search's heuristic with lazy flows
            for state, value in states():
                context = (seed, encoding, path.read_text(), (folder / "random.domain").read_text())
                _admissible(bound(state), value, state, context)
                _admissible(cheap(state), value, state, context)
                checked += 1
    assert checked > 1000 and teams >= 3, (checked, teams)


def test_the_compiled_placement_loops_are_numpys():
    """amarlc.search.placements (numba, for many placements) gives what damage's numpy loops give (few)."""
    import numpy as np

    from amarlc.search import damage, placements

    rng = np.random.default_rng(7)
    for _ in range(50):
        n, L = int(rng.integers(1, 60)), int(rng.integers(2, 9))
        rows = (rng.random((n, L)) < 0.4).astype(float)
        ends = rng.integers(0, 3, (n, L)).astype(float)
        alone = rows * (rng.random((n, L)) < 0.5)
        apart = (1 - rows) * (rng.random((n, L)) < 0.5)
        w, missing, beta = rng.random(L) * 5, rng.integers(0, 4, L).astype(float), rng.random(L) * 3
        room = np.where(rng.random(L) < 0.2, np.inf, rng.integers(0, 4, L).astype(float))
        harm, here = rng.integers(0, 2, L).astype(float), rng.integers(0, 3, L).astype(float)
        idx = rng.permutation(n)[: int(rng.integers(1, n + 1))].astype(np.int32)
        b = damage._standing(rows, ends, alone, apart, idx, w, missing, room, beta, here)
        for packed in (float, np.uint8):  # the compiled loops read bytes (damage.COMPILED_PLACEMENTS)
            r, e, a_, p_ = (x.astype(packed) for x in (rows, ends, alone, apart))
            assert np.allclose(placements.anywhere(r, e, a_, w, missing, harm, beta),
                               damage._anywhere(rows, ends, alone, w, missing, harm, beta))
            a = placements.standing(r, e, a_, p_, idx, w, missing, room, beta, here)
            assert a == b or abs(a - b) <= 1e-9 * max(1.0, abs(b)), (a, b)


@pytest.mark.slow
def test_five_robots_least_battery_until_over_is_planned(tmp_path):
    """bench/scale.py's stochastic patrol 8 x 5, "Minimise the expected battery until the mission is over": with the
    flow bounds (over_bound's _ending_flows) the search proves its policy optimal, 38.7847 (Storm's re-check of its
    chain agrees). Before them: the damage-free plans replanned after each damage (engine._seed) 40.88, the proven
    lower end 33.52; before those, the search's own policy 62.16 in [30.08, 62.16]."""
    from test_search_damage import _scale

    from amarlc.search import engine
    from amarlc.search.recheck import recheck_all

    mission = _scale().damage_family(8, 5, tmp_path)
    prepared = pipeline.prepare(mission, CompileOptions(engine="search"))
    search = prepared.source.search_input()[0]
    reqs = [r for r in prepared.mission.requirements if r.id == "R2"]
    report = engine.answer(search.problem, reqs, 10**8)
    r2 = report.answers["R2"]
    chain = recheck_all(search.model_text, search.encoded.ir, report.runs, reqs)[r2.run]
    assert abs(chain.values["R2"] - r2.value) <= 1e-6 * r2.value, (chain.values["R2"], r2.value)
    assert r2.lower <= r2.value <= 39.0 and r2.value - r2.lower <= 1e-4 * r2.value, (r2.lower, r2.value, r2.upper)


@pytest.mark.slow
def test_a_ring_of_six_with_four_robots_is_answered_exactly(tmp_path):
    """A ring of 6 (bench/scale.py's patrol with visits 2 to 3), four robots: the least expected battery until the
    mission is over by the stochastic engine, its interval closed, equal to Storm's optimum on the whole model
    (175,117 states), 27.9568. Before the flow bounds: the same policy, the interval [24.68, 27.9568]."""
    from test_search_damage import _scale

    from amarlc import storm
    from amarlc.search import engine

    mission = _scale().damage_family(6, 4, tmp_path)
    mission.write_text(mission.read_text().replace("at least 3 times", "at least 2 times")
                       .replace("more than 4 times", "more than 3 times"))
    prepared = pipeline.prepare(mission, CompileOptions(engine="search", pictures=False, masks=False))
    search = prepared.source.search_input()[0]
    reqs = [r for r in prepared.mission.requirements if r.id == "R2"]
    r2 = engine.answer(search.problem, reqs, 10**8).answers["R2"]
    program = storm.parse_prism(search.model_text)
    prop = storm.parse_property(program, FORMULA)
    built = storm.build(program, [prop], full=True)
    optimum = storm.state_values(built, prop)[built.model.initial_states[0]]
    assert abs(r2.value - optimum) <= 1e-6 * optimum, (r2.value, optimum)
    assert r2.value - r2.lower <= 1e-5 * optimum, (r2.lower, r2.value)
