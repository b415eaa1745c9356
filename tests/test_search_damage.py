"""The stochastic search engine (amarlc.search.stochastic) against Storm's plain answer: random small missions whose
risky routes can damage a robot, each checked with `--engine search` and with Storm's sparse engine on the whole
model (amarlc's own encodings), every requirement's value and verdict compared, including missions where damage
makes completion uncertain; the policy each answer reports is re-checked by Storm (its value is the one reported)
and the proven interval contains Storm's optimum. Also: the explored model is Storm's (the same reachable states),
and map A with damage is answered by the search engine."""

from __future__ import annotations

import json
import math
import random
import sys

import pytest
from helpers import EXAMPLES
from test_search import _same
from test_search_quotient import _reachable

from amarlc import pipeline
from amarlc.options import CompileOptions
from amarlc.search import engine
from amarlc.search.explicit import compile_model
from amarlc.search.recheck import recheck_all
from amarlc.verify import verify as check_requirements


def _domain(rng: random.Random, n: int) -> tuple[str, list[str]]:
    """A random connected domain of n locations with a hot zone whose routes have risk and damage."""
    locs = [f"l{i}" for i in range(n)]
    hot = rng.sample(locs[1:], rng.randint(1, 2))
    edges = {tuple(sorted((locs[i], locs[rng.randrange(i)]))) for i in range(1, n)}  # a spanning tree
    for _ in range(rng.randint(0, n)):
        a, b = rng.sample(locs, 2)
        edges.add(tuple(sorted((a, b))))
    k = rng.randint(1, 3)
    lines = [f'domain "random {n}"', "locations " + " ".join(locs), "kind point: " + " ".join(locs),
             f"zone hot: {' '.join(hot)}", "cost battery", "agent type robot"]
    for i in range(k):
        lines.append(f"agent r{i}: robot at {rng.choice([x for x in locs if x not in hot])}")
    lines.append(rng.choice(["agents must move", "agents may stop"]))
    for a, b in sorted(edges):
        risky = a in hot or b in hot
        extra = f", risk 0.1, damage {rng.choice(['0.02', '0.1', '0.3'])}" if risky else ""
        if not risky and rng.random() < 0.2:
            extra = ", damage 0.05"
        lines.append(f"route {a} <-> {b}: battery {rng.randint(1, 4)}{extra}")
    return "\n".join(lines) + "\n", locs


def _mission(rng: random.Random, locs: list[str]) -> str:
    need = rng.randint(1, 2)
    lines = ['mission "random" uses "random.domain"',
             f"G1: Every point shall be visited at least {need} times."]
    if rng.random() < 0.8:
        lines.append(f"G2: No point shall be visited more than {need + rng.randint(0, 1)} times.")
    if rng.random() < 0.7:
        lines.append("G3: When the mission is complete, no robot shall be in a hot zone.")
    lines += ["Q1: What is the maximum probability that eventually the mission is complete?",
              f"R1: The mission shall be complete with probability at least {rng.choice(['0.5', '0.8', '0.95'])}.",
              "R2: Minimise the expected battery until the mission is over.",
              "R3: Minimise the expected risk until the mission is over."]
    lines += rng.sample([
        f"R4: r0 shall eventually be at {rng.choice(locs)}.",
        "R5: Minimise the expected battery until the mission is complete.",
        "R6: r0 shall never be in a hot zone.",
        'R7: PCTL Pmax=? [F "G1"]',
    ], 2)
    return "\n".join(lines) + "\n"


def _write(folder, seed: int):
    rng = random.Random(seed)
    domain, locs = _domain(rng, rng.randint(3, 5))
    (folder / "random.domain").write_text(domain)
    path = folder / "random.req"
    path.write_text(_mission(rng, locs))
    return path


def _check(path, **options):
    return check_requirements(pipeline.prepare(path, CompileOptions(pictures=False, masks=False, **options)))


def _in_interval(r, storm_value, context) -> None:
    """A search answer with a proven interval: Storm's optimum is in it, and the value is the policy's as Storm
    re-checks it."""
    optimum = float(storm_value)
    assert r.lower - 1e-6 <= optimum <= r.upper + 1e-6 or (math.isinf(optimum) and math.isinf(r.upper)), (
        r.requirement.id, r.lower, r.upper, optimum, context)
    assert r.recheck is not None and _same(r.recheck.value, r.value), (r.requirement.id, context)


def _storm_states(search, formula: str, st=None):
    """The Stochastic view of a search input (`st`, or made) and, for every state of the whole model Storm builds
    for `formula`, (the state as the engine's tuple, Storm's value there). A variable Storm's valuation leaves out
    (one constant over the model, such as the counts encoding's damaged agents in a place no damaging route leads
    to) keeps its initial value."""
    from amarlc import storm
    from amarlc.search.damage import Stochastic

    st = st or Stochastic(search.problem, search.problem.encoded)
    program = storm.parse_prism(search.model_text)
    prop = storm.parse_property(program, formula)
    built = storm.build(program, [prop], full=True)
    values = storm.state_values(built, prop)
    m = built.model
    init = dict(zip(st.model.names, st.model.init))

    def states():
        for s in range(m.nr_states):
            v = json.loads(str(m.state_valuations.to_json(s)))
            yield tuple(int(v.get(n, init[n])) for n in st.model.names), values[s]
    return st, states


def _random_models(tmp_path, write, seeds, formula: str):
    """For each seed and both encodings, the random mission `write(folder, seed)` makes: (its Stochastic view, its
    states with Storm's value for `formula` as `_storm_states` gives them, what to print when an assertion fails:
    the seed, the encoding, the mission and its domain)."""
    for seed in seeds:
        for encoding in ("compact", "thesis"):
            folder = tmp_path / f"{seed}-{encoding}"
            folder.mkdir()
            path = write(folder, seed)
            prepared = pipeline.prepare(path, CompileOptions(engine="search", pictures=False, masks=False,
                                                             encoding=encoding))
            st, states = _storm_states(prepared.source.search_input()[0], formula)
            yield st, states, (seed, encoding, path.read_text(), (folder / "random.domain").read_text())


def _compare(tmp_path, seeds, encodings=("compact",)) -> tuple[int, int]:
    """Every seed's requirements by search and by Storm; (answered by search, with completion uncertain)."""
    searched = uncertain = 0
    for seed in seeds:
        for encoding in encodings:
            folder = tmp_path / f"{seed}-{encoding}"
            folder.mkdir()
            path = _write(folder, seed)
            context = f"seed {seed} ({encoding}):\n{path.read_text()}\n{(folder / 'random.domain').read_text()}"
            by_search = _check(path, engine="search", encoding=encoding)
            by_storm = _check(path, engine="sparse", encoding=encoding)
            plain = {r.requirement.id: r for r in by_storm.results}
            for r in by_search.results:
                if r.value is None and r.engine == "":
                    continue
                storm = plain[r.requirement.id]
                assert r.satisfied == storm.satisfied, (r.requirement.id, r.value, storm.value, r.method, context)
                if r.engine != "search":
                    assert _same(r.value, storm.value), (r.requirement.id, context)
                    continue
                searched += 1
                if r.lower is not None:
                    _in_interval(r, storm.value, context)
                assert _same(r.value, storm.value), (r.requirement.id, r.value, storm.value, r.method, context)
            q1 = plain["Q1"].value
            if 0 < q1 < 1:
                uncertain += 1
    return searched, uncertain


def test_the_stochastic_engine_answers_what_storm_answers_on_small_missions_with_damage(tmp_path):
    searched, uncertain = _compare(tmp_path, range(4))
    assert searched >= 4 * 5 and uncertain >= 1, (searched, uncertain)


@pytest.mark.slow
def test_the_stochastic_engine_answers_what_storm_answers_on_random_missions_with_damage(tmp_path):
    """Both encodings (the engine explores the model amarlc generates, whichever layout it has)."""
    seeds = range(4, 24)
    searched, uncertain = _compare(tmp_path, seeds, encodings=("compact", "thesis"))
    assert searched >= 2 * 5 * len(seeds) and uncertain >= len(seeds) // 3, (searched, uncertain)


def test_the_explored_model_is_storms(tmp_path):
    """Every state of the model explored from its commands, breadth first, is a state Storm builds, and no more."""
    for seed in range(3):
        folder = tmp_path / str(seed)
        folder.mkdir()
        for encoding in ("compact", "thesis"):
            prepared = pipeline.prepare(_write(folder, seed), CompileOptions(encoding=encoding))
            seen = _reachable(compile_model(prepared.source.encoded.ir))
            checked = check_requirements(prepared)
            assert len(seen) == checked.size.states, (seed, encoding)


def _scale():
    """bench/scale.py, which builds map A with damage (its table's mission)."""
    sys.path.insert(0, str(EXAMPLES.parent / "bench"))
    import scale

    return scale


def test_map_a_with_damage_is_answered_by_search_with_storms_recheck(tmp_path):
    """Map A with `damage 0.02` after every `risk 0.1`: the greatest probability of completing, and its verdict,
    by the stochastic engine, the policy re-checked by Storm; Storm's sparse engine on the whole model (24 million
    states, bench/scale-damage-baseline.json) finds 0.98."""
    _scale().map_a_damage_domain(tmp_path)
    path = tmp_path / "mission.req"
    path.write_text('mission "map A with damage" uses "map-a-damage.domain"\n'
                    "G1: Every patrol point shall be visited at least 3 times.\n"
                    "G2: No patrol point shall be visited more than 4 times.\n"
                    "G3: When the mission is complete, no robot shall be in an irradiated zone.\n"
                    "Q1: What is the maximum probability that eventually the mission is complete?\n"
                    "R1: The mission shall be complete with probability at least 0.95.\n")
    prepared = pipeline.prepare(path, CompileOptions(engine="search"))
    search = prepared.source.search_input()[0]
    reqs = [r for r in prepared.mission.requirements if r.id in ("mission", "Q1", "R1")]
    report = engine.answer(search.problem, reqs, 10**8)
    chains = recheck_all(search.model_text, search.encoded.ir, report.runs, reqs)
    q1 = report.answers["Q1"]
    assert q1.lower <= q1.value <= q1.upper and q1.upper - q1.lower <= 1e-6
    assert _same(chains[q1.run].values["Q1"], q1.value) and _same(q1.value, 0.98)
    assert report.answers["R1"].value is True or reqs[2].satisfied_by(report.answers["R1"].value) is True
    # the mission row is judged at the completion probability R1 asks for (0.95), not at 1 (issue 23's synthesis)
    assert reqs[0].bound is not None and reqs[0].satisfied_by(report.answers["mission"].value) is True


@pytest.mark.slow
def test_every_row_of_map_a_with_damage_is_answered_by_search_with_storms_values(tmp_path):
    """The whole mission of bench/scale.py's map A with damage table: every row by the stochastic engine (no Storm
    model of 24 million states), and the greatest probability of completing, the battery and the risk until the
    mission is over equal to Storm's sparse engine on the whole model (bench/scale-damage-baseline.json, measured
    once by the bench); the costs' proven intervals contain them. Before: the costs until over ran out of budget."""
    import json

    scale = _scale()
    storm_values = json.loads(scale.DAMAGE_CACHE.read_text())["values"]
    checked = _check(scale.map_a_damage(tmp_path), engine="search")
    rows = {r.requirement.id: r for r in checked.results}
    assert all(r.engine == "search" for r in rows.values() if r.requirement.checked), {
        rid: r.engine for rid, r in rows.items()}
    for rid, value in zip(("Q1", "R2", "R3"), storm_values):
        r = rows[rid]
        assert _same(r.value, value), (rid, r.value, value)
        assert _same(r.recheck.value, value) and r.lower - 1e-9 <= value <= r.upper + 1e-9, (rid, r.lower, r.upper)
    assert rows["R1"].satisfied and rows["mission"].satisfied and rows["G1"].satisfied


@pytest.mark.parametrize("points, robots", [(12, 1), (12, 2), (8, 3)])
def test_the_stochastic_patrol_is_answered_exactly_by_search_with_storms_recheck(tmp_path, points, robots):
    """bench/scale.py's stochastic patrol (ring with chords, `damage 0.02` on the routes of the hot zone): the
    greatest probability of completing is proved exactly (the interval closes, within Storm's precision) and the
    found policy's chain, built and checked by Storm, gives that value. The hot zone needs six arrivals, each fatal
    if damaged, so no team does better than 0.98^6, and the search proves a policy reaches it. Before the trials,
    12 x 1 found no policy within the budget and 12 x 2 and 8 x 3 stopped with an open interval."""
    mission = _scale().damage_family(points, robots, tmp_path)
    prepared = pipeline.prepare(mission, CompileOptions(engine="search"))
    search = prepared.source.search_input()[0]
    reqs = [r for r in prepared.mission.requirements if r.id in ("Q1", "R1")]
    report = engine.answer(search.problem, reqs, 10**8)
    chains = recheck_all(search.model_text, search.encoded.ir, report.runs, reqs)
    q1 = report.answers["Q1"]
    assert q1.lower <= q1.value <= q1.upper and q1.upper - q1.lower <= 1e-6 * q1.upper, (q1.lower, q1.upper)
    assert _same(chains[q1.run].values["Q1"], q1.value) and abs(q1.value - 0.98 ** 6) <= 1e-6, q1.value
    assert reqs[1].satisfied_by(report.answers["R1"].value) is True


@pytest.mark.slow
@pytest.mark.parametrize("points, robots, exact", [(8, 2, True), (12, 2, True), (8, 4, False), (12, 6, False)])
def test_the_stochastic_patrols_least_battery_until_over_is_answered_by_search(tmp_path, points, robots, exact):
    """bench/scale.py's stochastic patrol, "Minimise the expected battery until the mission is over": answered by
    the stochastic engine with a policy whose value Storm's re-check of its chain confirms, inside the proven
    interval, exact where the interval closes (8 x 2, and 12 x 2 since over_bound weighs where the agents stand:
    before, [35.30, 36.434] after the 20,000 expansions of an open query). Before the sharper bound for costs until over
    (damage.over_bound) and the closing of the lower bound's greedy policy (stochastic.solve), 8 x 2 and larger
    teams found no policy within the budget."""
    mission = _scale().damage_family(points, robots, tmp_path)
    prepared = pipeline.prepare(mission, CompileOptions(engine="search"))
    search = prepared.source.search_input()[0]
    reqs = [r for r in prepared.mission.requirements if r.id == "R2"]
    report = engine.answer(search.problem, reqs, 10**8)
    assert "R2" in report.answers, report.unanswered
    chains = recheck_all(search.model_text, search.encoded.ir, report.runs, reqs)
    r2 = report.answers["R2"]
    assert r2.lower <= r2.value <= r2.upper < math.inf, (r2.lower, r2.value, r2.upper)
    assert _same(chains[r2.run].values["R2"], r2.value), (chains[r2.run].values["R2"], r2.value)
    if exact:
        assert r2.upper - r2.lower <= 1e-6 * r2.upper, (r2.lower, r2.upper)


@pytest.mark.slow
def test_the_stochastic_patrols_least_battery_until_over_is_storms(tmp_path):
    """8 x 1 (Storm's sparse engine on the whole model: about 700,000 states): the engine's value for the least
    battery until over is Storm's optimum, proved (the interval closed)."""
    mission = _scale().damage_family(8, 1, tmp_path)
    by_search = {r.requirement.id: r for r in _check(mission, engine="search").results}
    by_storm = {r.requirement.id: r for r in _check(mission, engine="sparse").results}
    r2 = by_search["R2"]
    assert r2.engine == "search" and r2.upper - r2.lower <= 1e-6 * r2.upper, (r2.engine, r2.lower, r2.upper)
    assert _same(r2.value, by_storm["R2"].value), (r2.value, by_storm["R2"].value)


@pytest.mark.slow
def test_a_teams_least_battery_until_over_is_near_storms_optimum(tmp_path):
    """bench/scale.py's stochastic patrol made small enough for Storm's whole model (a ring of 6, 4 robots, every
    point at least 2 times and none more than 3: 175,117 states): the engine's least battery until the mission is
    over is a policy whose value Storm's re-check of its chain confirms, at least Storm's optimum and within 2 % of
    it, and the proven interval holds the optimum. Before the policy of damage-free plans replanned after each
    damage (engine._seed, stochastic.replanned) the engine's policy was worth 36.62, 31 % above Storm's 27.96: the
    search's lower bound's greedy policy, closed, kept the robots walking until they were stuck."""
    scale = _scale()
    mission = scale.damage_family(6, 4, tmp_path)
    mission.write_text(mission.read_text().replace("at least 3", "at least 2").replace("more than 4", "more than 3"))
    by_search = {r.requirement.id: r for r in _check(mission, engine="search").results}
    by_storm = {r.requirement.id: r for r in _check(mission, engine="sparse").results}
    r2, optimum = by_search["R2"], float(by_storm["R2"].value)
    assert r2.engine == "search", (r2.engine, r2.method)
    _in_interval(r2, optimum, "ring 6 x 4")
    assert optimum - 1e-6 <= r2.value <= 1.02 * optimum, (r2.value, optimum, r2.lower, r2.upper)
    for rid in ("Q1", "R1"):
        assert by_search[rid].satisfied == by_storm[rid].satisfied and _same(by_search[rid].value,
                                                                               by_storm[rid].value), rid


def test_the_replanned_policy_is_a_policy_of_storms_model_near_its_optimum(tmp_path):
    """stochastic.replanned (damage-free plans, replanned after each damage) on a ring of 6 with 3 robots, every
    point at least once and none more than twice (9,426 states): its exact value (stochastic.evaluate) is Storm's on
    the chain the policy induces, at least Storm's optimum on the whole model and within 3 % of it."""
    from amarlc.ir.formula import Atom
    from amarlc.search import stochastic
    from amarlc.search.damage import Stochastic
    from amarlc.search.explicit import policy_module

    mission = _scale().damage_family(6, 3, tmp_path)
    mission.write_text(mission.read_text().replace("at least 3", "at least 1").replace("more than 4", "more than 2"))
    prepared = pipeline.prepare(mission, CompileOptions(engine="search"))
    search = prepared.source.search_input()[0]
    st = Stochastic(search.problem, search.problem.encoded)
    objective = st.cost("battery", Atom("end"))
    policy = stochastic.replanned(st.model, objective)
    assert policy is not None
    value = stochastic.evaluate(st.model, policy, objective)
    _, states = _storm_states(search, 'R{"battery"}min=? [F "end"]', st)
    optimum = float(dict(states())[st.model.init])
    reqs = [r for r in prepared.mission.requirements if r.id == "R2"]
    run = engine.Run((), (), (), {}, False, policy_module(st.model, policy), len(policy))
    chain = recheck_all(search.model_text, search.encoded.ir, (run,), reqs)[0]
    assert _same(chain.values["R2"], value), (chain.values["R2"], value)
    assert optimum - 1e-9 <= value <= 1.03 * optimum, (value, optimum)
