"""over_bound's inner loop (amarlc.search.damage.Stochastic.over_bound), compiled with numba: the least cost, over
a shortlist of placements where a team may end blocked, of filling the caps of the places their routes lead to
given where the agents stand now. It runs once for every state the stochastic search meets (a hundred thousand
on a patrol of six robots): in numpy, its twenty small array operations cost more than the rest of the bound."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def standing(rows: np.ndarray, ends: np.ndarray, alone: np.ndarray, apart: np.ndarray, idx: np.ndarray,
             w: np.ndarray, missing: np.ndarray, room: np.ndarray, beta: np.ndarray, here: np.ndarray) -> float:
    """min over r in idx of: rows[r] . w (the missing visits of the union, each at its cheapest move in), plus
    beta[y] times the moves out of the union that must follow (in an alone place y of the union: its missing
    visits and the agents there now, less those that end there; in an apart place out of it: the agents there now,
    less those that end there); a placement whose agents cannot arrive within the visits left (in the union: its
    missing visits) is skipped. math.inf if none is possible."""
    best = math.inf
    n = rows.shape[1]
    for t in range(idx.shape[0]):
        r = idx[t]
        v = 0.0
        possible = True
        for y in range(n):
            e = ends[r, y]
            h = here[y]
            if rows[r, y] > 0:
                if e - h > missing[y]:
                    possible = False
                    break
                v += w[y]
                if alone[r, y] > 0:
                    x = missing[y] + h - e
                    if x > 0:
                        v += x * beta[y]
            else:
                if e - h > room[y]:
                    possible = False
                    break
                if apart[r, y] > 0:
                    x = h - e
                    if x > 0:
                        v += x * beta[y]
        if possible and v < best:
            best = v
    return best


@njit(cache=True)
def anywhere(rows: np.ndarray, ends: np.ndarray, alone: np.ndarray, w: np.ndarray, missing: np.ndarray,
             harm: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Per placement r, its cost wherever the agents stand: rows[r] . w plus beta[y] times, in each alone place y of
    the union, its missing visits less the agents that may end there (ends[r, y], and harm[y] damaged ones); in
    one pass (numpy's would make five arrays of the placements' size)."""
    out = np.empty(rows.shape[0])
    n = rows.shape[1]
    for r in range(rows.shape[0]):
        v = 0.0
        for y in range(n):
            if rows[r, y] > 0:
                v += w[y]
                if alone[r, y] > 0:
                    x = missing[y] - ends[r, y] - harm[y]
                    if x > 0:
                        v += x * beta[y]
        out[r] = v
    return out
