"""The compiled sweeps of a least cost (amarlc.search.sweeps, which `stochastic.solve` runs once its greedy graph is
closed) against the Python passes they replace (`_Graph.backup` state by state, from the last explored to the first):
on the graphs the search explores for random small missions with damage and map A with damage, with every expanded
state's flag raised (and with random flags), every lower and upper bound, greedy choice and flag is the same, to the
bit, after one pass, a few, and until the passes settle; also when the flat arrays were grown in two steps (states
expanded between two sweeps)."""

from __future__ import annotations

import random

from test_search_stochastic_exact import _graphs

from amarlc.search import stochastic
from amarlc.search.sweeps import Flat, sweep


def _python_passes(g, passes: int, settled: float) -> None:
    """`solve`'s passes as Python runs them."""
    for _ in range(passes):
        swept = 0.0
        for i in range(len(g.keys) - 1, -1, -1):
            if g.dirty[i]:
                c = g.backup(i)
                if c > swept:
                    swept = c
        if swept <= settled:
            break


def _state(g):
    return [list(g.lo), list(g.hi), list(g.best), list(g.dirty)]


def _bits(state) -> list:
    """The bounds' bits (a bound may be numpy's float64 or Python's: the same value), the choices and the flags."""
    lo, hi, best, dirty = state
    return [[float(x).hex() for x in lo], [float(x).hex() for x in hi], best, dirty]


def _restore(g, state) -> None:
    for target, values in zip((g.lo, g.hi, g.best, g.dirty), state):
        target[:] = values


def test_the_compiled_sweeps_leave_the_python_passes_bounds_choices_and_flags(tmp_path):
    compared = 0
    for g, _, seed in _graphs(tmp_path, range(6)):
        assert g.obj.kind == "cost"
        rng = random.Random(str(seed))
        for raised, passes in [("all", 1), ("all", 3), ("all", 50), ("random", 50)]:
            for i, cs in enumerate(g.choices):
                if cs is not None:
                    g.dirty[i] = True if raised == "all" else rng.random() < 0.3
            start = _state(g)
            _python_passes(g, passes, 1e-9)
            expected = _state(g)
            _restore(g, start)
            flat = Flat()
            half = [cs if rng.random() < 0.5 else None for cs in g.choices]  # grown before the rest was expanded
            flat.grow(half[: len(half) // 2])
            sweep(flat, g.lo, g.hi, g.best, g.dirty, g.choices, passes, 1e-9)
            got = _state(g)
            assert _bits(got) == _bits(expected), (seed, raised, passes)
            compared += sum(1 for cs in g.choices if cs)
    assert compared > 1000, compared


def test_solve_with_and_without_the_compiled_sweeps_is_the_same(tmp_path, monkeypatch):
    """The whole search, its sweeps compiled from the first state (FLAT_SWEEP 0) or never: the same interval,
    policy and value."""
    results = {}
    for threshold in (0, 10**9):
        monkeypatch.setattr(stochastic, "FLAT_SWEEP", threshold)
        results[threshold] = []
        (tmp_path / str(threshold)).mkdir()
        for g, root, seed in _graphs(tmp_path / str(threshold), range(4)):
            results[threshold].append((seed, g.lo[root], g.hi[root], list(g.lo), list(g.best), g.expanded))
    assert results[0] == results[10**9]
