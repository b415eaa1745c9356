"""The stochastic front by the search engine (amarlc.synthesis.front.StochasticSearchScalarisation) against
Storm's: on random small missions with damage, the front found with `--engine search` (each weighted sum by the
stochastic engine, never Storm's whole model) has the vertices of the front found on Storm's whole model (values
within Storm's precision), its corner points are Storm's optima, and each vertex's values are Storm's on the chain
its policy induces."""

from __future__ import annotations

import random

import pytest
from test_stochastic_synthesis import _random_mission

from amarlc import storm
from amarlc.pipeline import CompileOptions, prepare, verify
from amarlc.synthesis.front import LEX_BUDGET, StochasticSearchScalarisation


def _points(front) -> list[tuple[float, ...]]:
    return sorted(tuple(round(v.values[o.name], 6) for o in front.objectives) for v in front.vertices)


def _fronts(mission, seeds):
    rng = random.Random(23)
    for _ in range(seeds):
        domain, body = _random_mission(rng)
        m = mission(domain, body)
        by_storm = verify(prepare(m, CompileOptions(engine="sparse", storm_check=False, pictures=False)))
        by_search = verify(prepare(m, CompileOptions(engine="search", storm_check=False, pictures=False)))
        yield domain, by_storm, by_search


@pytest.mark.parametrize("seeds", [pytest.param(4, id="fast"), pytest.param(12, marks=pytest.mark.slow, id="slow")])
def test_the_search_engines_stochastic_front_is_storms(mission, seeds):
    compared = 0
    for domain, by_storm, by_search in _fronts(mission, seeds):
        if by_storm.front is None or not by_storm.front.vertices:
            continue
        f = by_search.front
        assert f is not None and f.stochastic, domain
        assert f.method == StochasticSearchScalarisation.BASE, (f.method, domain)  # every sum settled: exact
        assert _points(f) == _points(by_storm.front), domain
        assert f.selected is not None or by_storm.front.selected is None, domain
        program = storm.parse_prism(by_storm.prism_text)
        built = by_storm.checked.built
        pmax = storm.check(built, storm.parse_property(program, 'Pmax=? [F "done"]')).value
        rmin = storm.check(built, storm.parse_property(program, 'R{"battery"}min=? [F "end"]')).value
        assert max(v.values["completion"] for v in f.vertices) == pytest.approx(pmax, abs=1e-6), domain
        assert min(v.values["battery"] for v in f.vertices) == pytest.approx(rmin, abs=1e-6), domain
        compared += 1
    assert compared >= seeds // 2, compared


def test_a_front_whose_sums_did_not_settle_says_it_is_an_inner_approximation():
    """Where a weighted search runs out of budget its vertex is only the best policy found: the method (report.md,
    pareto.json, the terminal's note) says so, and how many sums it concerns."""
    backend = StochasticSearchScalarisation.__new__(StochasticSearchScalarisation)
    backend.searched = [(5_000, False), (120, True), (5_000, False)]
    assert "2 weighted sums of 3 did not settle" in backend.method and "inner approximation" in backend.method
    backend.searched = [(120, True)]
    assert backend.method == StochasticSearchScalarisation.BASE


def _lexicographic_corner(by_storm) -> tuple[float, float]:
    """Storm's lexicographic corner on its whole model: the policy minimising the probability of failing plus 1e-9 x
    the battery until over (a weight below any trade of the mission's completion levels against its battery), and
    its completion probability and battery on the chain it induces."""
    program = storm.parse_prism(by_storm.prism_text)
    built = by_storm.checked.built
    combo = storm.entry_vector(built, "stuck") + 1e-9 * storm.reward_vector(built, "battery")
    chain = storm.induced_chain(built, storm.minimise(built, program, combo, "end"))
    return (storm.check(chain, storm.parse_property(program, 'P=? [F "done"]')).value,
            storm.check(chain, storm.parse_property(program, 'R{"battery"}=? [F "end"]')).value)


def test_the_corner_most_likely_to_complete_is_lexicographic(mission):
    """The front's extreme of the completion probability is the greatest probability of completing and, among the
    policies that keep it, the least battery (amarlc.search.stochastic.lexicographic), as Storm finds it on its
    whole model, even where a policy a little more likely to fail is much cheaper: a weighted sum with the battery
    at EPSILON (the front's extremes before) took the shortcut whose damage fails one run in 100,000 for 11 battery
    less, a corner that completed with 0.99999 while the mission can be completed surely."""
    domain = ("locations l0 l1 l2\ncost battery\nagent r0 at l0\nagents must move\n"
              "route s: l0 -> l2: battery 1, damage 0.00001\n"
              "route a: l0 -> l1: battery 6\nroute b: l1 -> l2: battery 6\nroute c: l2 -> l0: battery 1\n")
    body = ("G1: l2 shall be visited.\nG2: No location shall be visited more than 2 times.\n"
            "G3: When the mission is complete, no robot shall be in l2.\n"
            "T1: Trade off the probability of completing against battery.\n")
    m = mission(domain, body)
    by_storm = verify(prepare(m, CompileOptions(engine="sparse", storm_check=False, pictures=False)))
    by_search = verify(prepare(m, CompileOptions(engine="search", storm_check=False, pictures=False)))
    completion, battery = _lexicographic_corner(by_storm)
    assert completion == pytest.approx(1.0, abs=1e-9)
    corner = max(by_search.front.vertices, key=lambda v: (v.values["completion"], -v.values["battery"]))
    assert corner.values["completion"] == pytest.approx(completion, abs=1e-9)
    assert corner.values["battery"] == pytest.approx(battery, abs=1e-6)


@pytest.mark.parametrize("seeds", [pytest.param(4, id="fast"), pytest.param(12, marks=pytest.mark.slow, id="slow")])
def test_the_corner_is_storms_lexicographic_corner_on_random_missions(mission, seeds):
    """On the random small missions with damage, the vertex most likely to complete has Storm's lexicographic corner's
    values (the greatest probability of completing, then the least battery among the policies keeping it)."""
    compared = 0
    for domain, by_storm, by_search in _fronts(mission, seeds):
        if by_storm.front is None or not by_storm.front.vertices:
            continue
        completion, battery = _lexicographic_corner(by_storm)
        corner = max(by_search.front.vertices, key=lambda v: (v.values["completion"], -v.values["battery"]))
        assert corner.values["completion"] == pytest.approx(completion, abs=1e-9), domain
        assert corner.values["battery"] == pytest.approx(battery, abs=1e-6), domain
        compared += 1
    assert compared >= seeds // 2, compared


@pytest.mark.slow
def test_map_a_with_damage_has_an_exact_front(tmp_path):
    """bench/scale.py's map A with damage (24 million states for Storm; the front by the stochastic search): the vertex
    most likely to complete completes with Storm's greatest probability (bench/scale-damage-baseline.json) and the
    search settles within LEX_BUDGET on the least battery among the policies that keep that probability, 55.6209
    (what the same search reached before with the relaxation's bound after 130,695 expansions; within 8,000 it had
    proven only [52.50, 57.575]), which is the vertex's battery on its chain (Storm's): the penalised pattern
    database's Lagrangian bound (amarlc.search.penalised) is 54.61 at the start against 52.40. And the whole front
    is exact."""
    import json
    import sys
    from pathlib import Path

    from amarlc.synthesis import scalarisation, wanted
    from amarlc.synthesis.dichotomic import FrontBuilder
    from amarlc.verify import verify as check_requirements

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
    import scale

    pmax = json.loads(scale.DAMAGE_CACHE.read_text())["values"][0]
    prepared = prepare(scale.map_a_damage(tmp_path), CompileOptions(storm_check=False, pictures=False))
    backend = scalarisation(check_requirements(prepared, wanted(prepared)), prepared.source.encoded)
    assert isinstance(backend, StochasticSearchScalarisation)
    corner = FrontBuilder(backend).solve([1.0, 1e-4], first=0)
    probability, lower, value = backend.corner.probability, backend.corner.lower, backend.corner.value
    assert backend.corner.costs == ("battery",) and probability == pytest.approx(pmax, abs=1e-9)
    assert corner.values["completion"] == pytest.approx(pmax, abs=1e-9)
    assert lower is not None and lower - 1e-6 <= corner.values["battery"] <= value + 1e-6
    assert backend.corner.settled and backend.corner.expanded <= LEX_BUDGET
    assert corner.values["battery"] == pytest.approx(55.6209, abs=1e-4)
    assert value - lower <= 1e-5 * value
    assert "inner approximation" not in backend.method and "not settled" not in backend.method
    # the whole front: every weighted sum settles within FRONT_BUDGET (warm-started from the sums before it), so each
    # vertex is optimal for its weights; the cheapest is Storm's least battery until over (the cached baseline), and
    # between the extremes a policy completing with 0.960016 for 54.4579 (before, an inner approximation of two)
    points = FrontBuilder(backend).run()
    assert backend.searched and all(settled for _, settled in backend.searched), backend.searched
    assert "inner approximation" not in backend.method
    values = sorted((round(p.values["completion"], 6), round(p.values["battery"], 4)) for p in points)
    battery = json.loads(scale.DAMAGE_CACHE.read_text())["values"][1]
    assert values == [(0.0, pytest.approx(battery, abs=1e-4)), (0.960016, 54.4579), (pytest.approx(pmax), 55.6209)]
