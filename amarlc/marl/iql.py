"""Independent Q-learning with masks: each agent learns Q_i(s_i, a_i) over its own state and actions.

    Q(s,a) <- Q(s,a) + alpha * (r + gamma * max_{a' in M(s')} Q(s',a') - Q(s,a))

The bootstrap maximum runs over the actions the mask allows in s' only: values of forbidden
actions never leak into allowed ones (tabular-marl.md, section 3). These functions are the
whole rule; `loop.py` calls them, and the tests call them on hand-computed cases.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def best_value(Q, row, allowed):
    """max over allowed actions of Q[row] (0 for a state never seen)."""
    if row < 0:
        return 0.0
    best = -np.inf
    for k in range(allowed.shape[0]):
        if allowed[k] and Q[row, k] > best:
            best = Q[row, k]
    return best if best > -np.inf else 0.0


@njit(cache=True)
def update(Q, row, a, r, next_row, next_allowed, terminal, alpha, gamma):
    """One Q-learning step; `terminal` drops the bootstrap (the episode or the agent is finished)."""
    target = r
    if not terminal:
        target += gamma * best_value(Q, next_row, next_allowed)
    Q[row, a] += alpha * (target - Q[row, a])


@njit(cache=True)
def uniform(allowed):
    """A uniformly random allowed action."""
    n = 0
    for k in range(allowed.shape[0]):
        n += allowed[k] != 0
    pick = int(np.random.random() * n)
    for k in range(allowed.shape[0]):
        if allowed[k]:
            if pick == 0:
                return k
            pick -= 1
    return 0


@njit(cache=True)
def greedy(values, row, allowed):
    """argmax of values[row] over allowed actions, ties broken at random (uniform for an unseen state)."""
    if row < 0:
        return uniform(allowed)
    best = -np.inf
    choice, ties = 0, 0
    for k in range(allowed.shape[0]):
        if not allowed[k]:
            continue
        v = values[row, k]
        if v > best:
            best, choice, ties = v, k, 1
        elif v == best:
            ties += 1
            if np.random.random() * ties < 1.0:
                choice = k
    return choice


@njit(cache=True)
def choose(Q, row, allowed, epsilon):
    """Epsilon-greedy inside the mask."""
    if np.random.random() < epsilon:
        return uniform(allowed)
    return greedy(Q, row, allowed)
