"""Independent Q-learning with masks: each agent learns Q_i(s_i, a_i) over its own state and actions.

    Q(s,a) <- Q(s,a) + alpha * (r + gamma * max_{a' in M(s')} Q(s',a') - Q(s,a))

The bootstrap maximum runs over the actions the mask allows in s' only: values of forbidden
actions never leak into allowed ones (tabular-marl.md, section 3). These functions are the
whole rule; `loop.py` calls them, and the tests call them on hand-computed cases.

The loop calls the `_at` forms, which read the mask as row `i` of a 2-D array and are inlined
(`inline="always"`): no array view and no call, so no reference count per step (`amarlc.jit`);
the plain forms take the mask as a 1-D array.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from amarlc.marl import mt


@njit(cache=True, inline="always")
def best_value_at(Q, row, allowed, i):
    """max over the actions allowed[i] allows of Q[row] (0 for a state never seen)."""
    if row < 0:
        return 0.0
    best = -np.inf
    for k in range(allowed.shape[1]):
        if allowed[i, k] and Q[row, k] > best:
            best = Q[row, k]
    return best if best > -np.inf else 0.0


@njit(cache=True, inline="always")
def update_at(Q, row, a, r, next_row, next_allowed, i, terminal, alpha, gamma):
    """One Q-learning step; `terminal` drops the bootstrap (the episode or the agent is finished)."""
    target = r
    if not terminal:
        target += gamma * best_value_at(Q, next_row, next_allowed, i)
    Q[row, a] += alpha * (target - Q[row, a])


@njit(cache=True, inline="always")
def uniform_at(allowed, i, rng):
    """A uniformly random action among those allowed[i] allows."""
    n = 0
    for k in range(allowed.shape[1]):
        n += allowed[i, k] != 0
    pick = int(mt.random(rng) * n)
    for k in range(allowed.shape[1]):
        if allowed[i, k]:
            if pick == 0:
                return k
            pick -= 1
    return 0


@njit(cache=True, inline="always")
def greedy_at(values, row, allowed, i, rng):
    """argmax of values[row] over allowed actions, ties broken at random (uniform for an unseen state)."""
    if row < 0:
        return uniform_at(allowed, i, rng)
    best = -np.inf
    choice, ties = 0, 0
    for k in range(allowed.shape[1]):
        if not allowed[i, k]:
            continue
        v = values[row, k]
        if v > best:
            best, choice, ties = v, k, 1
        elif v == best:
            ties += 1
            if mt.random(rng) * ties < 1.0:
                choice = k
    return choice


@njit(cache=True, inline="always")
def choose_at(Q, row, allowed, i, epsilon, rng):
    """Epsilon-greedy inside the mask."""
    if mt.random(rng) < epsilon:
        return uniform_at(allowed, i, rng)
    return greedy_at(Q, row, allowed, i, rng)


@njit(cache=True)
def best_value(Q, row, allowed):
    return best_value_at(Q, row, allowed.reshape((1, allowed.shape[0])), 0)


@njit(cache=True)
def update(Q, row, a, r, next_row, next_allowed, terminal, alpha, gamma):
    update_at(Q, row, a, r, next_row, next_allowed.reshape((1, next_allowed.shape[0])), 0, terminal, alpha, gamma)


@njit(cache=True)
def uniform(allowed):
    return uniform_at(allowed.reshape((1, allowed.shape[0])), 0, mt.from_numpy())


@njit(cache=True)
def greedy(values, row, allowed):
    return greedy_at(values, row, allowed.reshape((1, allowed.shape[0])), 0, mt.from_numpy())


@njit(cache=True)
def choose(Q, row, allowed, epsilon):
    return choose_at(Q, row, allowed.reshape((1, allowed.shape[0])), 0, epsilon, mt.from_numpy())
