"""The stochastic search's sweeps over every explored state (amarlc.search.stochastic.solve, once its greedy graph is
closed), compiled with numba for a least expected cost: on map A with damage, two thirds of the search's Bellman
backups are in these sweeps (443,000 of 680,000 in `amarlc compile`), each a Python loop over the state's choices.

`Flat` keeps the explored graph's expanded states as flat arrays (each state's choices, each choice's reward and
outcomes), grown between sweeps by the states expanded since; `sweep` copies the bounds into arrays, runs the
passes in one compiled call and copies them back into the graph's lists (the same list objects). The kernel is
`_Graph.backup` and `_Graph._backup`'s least-cost branch statement by statement (the same sums in the same order,
the same comparisons and tie-breaks, the same dirty flags), so every bound, greedy choice and flag is bit for bit
what the Python loop leaves (tests/test_search_sweeps.py compares them)."""

from __future__ import annotations

import itertools
import math
import operator

import numpy as np
from numba import njit


class Flat:
    """A graph's expanded states as arrays: state i's choices are first[i]:last[i] (none where it is not expanded
    or absorbing); choice c's reward paid[c] and outcomes start[c]:start[c + 1] (probability, successor)."""

    def __init__(self):
        self.converted = np.zeros(0, np.bool_)
        self.first = np.zeros(0, np.int64)
        self.last = np.zeros(0, np.int64)
        self.paid = np.zeros(0)
        self.start = np.zeros(1, np.int64)
        self.probability = np.zeros(0)
        self.successor = np.zeros(0, np.int64)
        self.owner = np.zeros(0, np.int64)  # the state each outcome's choice belongs to (the parents' edges)

    def grow(self, choices: list) -> None:
        """Add the states expanded since the last call (a state's choices never change once it is expanded)."""
        n = len(choices)
        expanded = np.fromiter(map(operator.is_not, choices, itertools.repeat(None)), np.bool_, n)
        converted = np.zeros(n, np.bool_)
        converted[:len(self.converted)] = self.converted
        first = np.zeros(n, np.int64)
        first[:len(self.first)] = self.first
        last = np.zeros(n, np.int64)
        last[:len(self.last)] = self.last
        paid: list[float] = []
        ends: list[int] = []
        probability: list[float] = []
        successor: list[int] = []
        owner: list[int] = []
        c = len(self.paid)
        o = len(self.successor)
        for i in np.flatnonzero(expanded & ~converted).tolist():
            cs = choices[i]
            first[i] = c
            for _, r, outs in cs:
                paid.append(r)
                for p, j in outs:
                    probability.append(p)
                    successor.append(j)
                    owner.append(i)
                o += len(outs)
                ends.append(o)
            c += len(cs)
            last[i] = c
        self.converted = expanded
        self.first, self.last = first, last
        self.paid = np.concatenate([self.paid, np.array(paid, dtype=float)])
        self.start = np.concatenate([self.start, np.array(ends, dtype=np.int64)])
        self.probability = np.concatenate([self.probability, np.array(probability, dtype=float)])
        self.successor = np.concatenate([self.successor, np.array(successor, dtype=np.int64)])
        self.owner = np.concatenate([self.owner, np.array(owner, dtype=np.int64)])


def sweep(flat: Flat, lo: list[float], hi: list[float], best: list[int], dirty: list[bool], choices: list,
          passes: int, settled: float) -> None:
    """Up to `passes` passes over every state from the last explored to the first, each backing up the states
    whose flag says a successor changed (`_Graph.backup`, least cost), until a pass changes no lower bound by more
    than `settled`; the graph's lists updated in place."""
    flat.grow(choices)
    n = len(lo)
    lows = np.array(lo, dtype=float)
    highs = np.array(hi, dtype=float)
    greedy = np.array(best, dtype=np.int64)
    flags = np.array(dirty, dtype=np.bool_)
    parent_start, parents = _parents(flat.successor, flat.owner, n)
    _sweeps(lows, highs, greedy, flags, flat.first, flat.last, flat.paid, flat.start, flat.probability,
            flat.successor, parent_start, parents, passes, settled)
    lo[:] = lows.tolist()
    hi[:] = highs.tolist()
    best[:] = greedy.tolist()
    dirty[:] = flags.tolist()


@njit(cache=True)
def _parents(successor: np.ndarray, owner: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per state j, the states with a choice that can lead to j (`_Graph.parents`: one entry per such outcome):
    parents[start[j]:start[j + 1]]."""
    start = np.zeros(n + 1, np.int64)
    for e in range(successor.shape[0]):
        start[successor[e] + 1] += 1
    for j in range(n):
        start[j + 1] += start[j]
    fill = start[:-1].copy()
    out = np.empty(successor.shape[0], np.int64)
    for e in range(successor.shape[0]):
        j = successor[e]
        out[fill[j]] = owner[e]
        fill[j] += 1
    return start, out


@njit(cache=True)
def _sweeps(lo, hi, best, dirty, first, last, paid, start, probability, successor, parent_start, parents,
            passes: int, settled: float) -> None:
    inf = math.inf
    n = lo.shape[0]
    for _ in range(passes):
        swept = 0.0
        for i in range(n - 1, -1, -1):
            if not dirty[i]:
                continue
            dirty[i] = False
            if first[i] == last[i]:
                continue  # not expanded, or absorbing: `backup` returns 0
            before_lo = lo[i]
            before_hi = hi[i]
            best_lo = inf
            best_hi = inf
            tie_hi = inf
            arg = -1
            for k in range(last[i] - first[i]):
                c = first[i] + k
                ql = paid[c]
                qh = paid[c]
                for e in range(start[c], start[c + 1]):
                    ql += probability[e] * lo[successor[e]]
                    qh += probability[e] * hi[successor[e]]
                if arg < 0 or ql < best_lo - 1e-12 or (ql <= best_lo + 1e-12 and qh < tie_hi):
                    if ql >= best_lo - 1e-12:
                        best_lo = best_lo if best_lo < ql else ql  # Python's min(ql, best_lo)
                    else:
                        best_lo = ql
                    tie_hi = qh
                    arg = k
                if qh < best_hi:
                    best_hi = qh
            old = lo[i]
            if best_lo > old:
                lo[i] = best_lo
            if best_hi < hi[i]:
                hi[i] = best_hi
            best[i] = arg
            change = lo[i] - old
            if change != change:
                change = 0.0 if math.isinf(old) else inf
            if lo[i] != before_lo or hi[i] != before_hi:
                for e in range(parent_start[i], parent_start[i + 1]):
                    dirty[parents[e]] = True
            if change > swept:
                swept = change
        if swept <= settled:
            break
