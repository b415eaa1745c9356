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
from amarlc.synthesis.front import StochasticSearchScalarisation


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
