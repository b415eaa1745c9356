"""WoLF-PHC (Bowling and Veloso 2002): policy hill climbing with a win-or-learn-fast step size.

Per agent: Q(s,a), the current policy pi(s,.), the average policy avg(s,.) and a visit count.
After the ordinary Q-learning step at s (the state whose Q was just updated, as in the paper):

    count(s) += 1;  avg(s,.) += (pi(s,.) - avg(s,.)) / count(s)
    delta = delta_win if sum pi(s,.)Q(s,.) > sum avg(s,.)Q(s,.) else delta_lose
    move probability delta/(|M(s)|-1) (at most what an action has) from every other allowed
    action to the greedy one

With masks, pi and avg live on the allowed actions M(s) only; nothing moves when |M(s)| = 1.

As in `iql.py`, the loop calls the inlined `_at` forms (the mask is row `i` of a 2-D array).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from amarlc.marl import iql, mt


@njit(cache=True, inline="always")
def init_row_at(pi, avg, row, allowed, i):
    """Uniform current and average policy over the actions allowed[i] allows."""
    n = 0
    for k in range(allowed.shape[1]):
        n += allowed[i, k] != 0
    for k in range(pi.shape[1]):
        p = 1.0 / n if k < allowed.shape[1] and allowed[i, k] else 0.0
        pi[row, k] = p
        avg[row, k] = p


@njit(cache=True)
def step_table(delta_win, delta_lose, K):
    """The policy step delta/(|M(s)|-1) for every count of allowed actions (row 0: winning, row 1: losing; columns
    0 and 1 unused): the same divisions, done once per call of the loop instead of once per update (a division's
    latency off the update's critical path)."""
    steps = np.zeros((2, K + 1))
    for n in range(2, K + 1):
        steps[0, n] = delta_win / (n - 1)
        steps[1, n] = delta_lose / (n - 1)
    return steps


@njit(cache=True, inline="always")
def climb_at(Q, pi, avg, count, row, allowed, i, steps):
    """Steps 3-5 of WoLF-PHC at one state (after its Q was updated); `steps`: `step_table`."""
    count[row] += 1.0
    c = count[row]
    n = 0
    now, mean = 0.0, 0.0
    g, best = -1, -np.inf
    for k in range(allowed.shape[1]):  # one pass: the average, then what it and the policy are worth, the greedy
        if allowed[i, k]:
            n += 1
            avg[row, k] += (pi[row, k] - avg[row, k]) / c
            q = Q[row, k]
            now += pi[row, k] * q
            mean += avg[row, k] * q
            if q > best:  # lowest index among ties: deterministic
                best, g = q, k
    if n < 2:
        return
    moved = 0.0
    step = steps[0, n] if now > mean else steps[1, n]
    for k in range(allowed.shape[1]):
        if allowed[i, k] and k != g:
            d = min(pi[row, k], step)
            pi[row, k] -= d
            moved += d
    pi[row, g] += moved


@njit(cache=True, inline="always")
def update_at(Q, pi, avg, count, row, a, r, next_row, next_allowed, allowed, i, terminal, alpha, gamma, steps):
    """The Q step at row, then the policy step there (`steps`: `step_table`)."""
    iql.update_at(Q, row, a, r, next_row, next_allowed, i, terminal, alpha, gamma)
    climb_at(Q, pi, avg, count, row, allowed, i, steps)


@njit(cache=True, inline="always")
def choose_at(pi, row, allowed, i, epsilon, rng):
    """Sample the current policy, mixed with epsilon-uniform exploration inside the mask."""
    if row < 0 or mt.random(rng) < epsilon:
        return iql.uniform_at(allowed, i, rng)
    u = mt.random(rng)
    acc = 0.0
    last = 0
    for k in range(allowed.shape[1]):
        if allowed[i, k]:
            acc += pi[row, k]
            last = k
            if u < acc:
                return k
    return last


@njit(cache=True)
def init_row(pi, avg, row, allowed):
    init_row_at(pi, avg, row, allowed.reshape((1, allowed.shape[0])), 0)


@njit(cache=True)
def climb(Q, pi, avg, count, row, allowed, delta_win, delta_lose):
    climb_at(Q, pi, avg, count, row, allowed.reshape((1, allowed.shape[0])), 0,
             step_table(delta_win, delta_lose, allowed.shape[0]))


@njit(cache=True)
def update(Q, pi, avg, count, row, a, r, next_row, next_allowed, allowed, terminal, alpha, gamma,
           delta_win, delta_lose):
    """The Q step at row, then the policy step there; next_allowed and allowed must have the same length."""
    both = np.empty((2, allowed.shape[0]), allowed.dtype)
    both[0], both[1] = next_allowed, allowed
    iql.update_at(Q, row, a, r, next_row, both, 0, terminal, alpha, gamma)
    climb_at(Q, pi, avg, count, row, both, 1, step_table(delta_win, delta_lose, allowed.shape[0]))


@njit(cache=True)
def choose(pi, row, allowed, epsilon):
    return choose_at(pi, row, allowed.reshape((1, allowed.shape[0])), 0, epsilon, mt.from_numpy())
