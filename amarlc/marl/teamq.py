"""Team-Q (Littman 2001): one learner over the joint state and the joint action of the whole team.

    Q(S,A) <- Q(S,A) + alpha * (R + gamma * max_{A' in M(S')} Q(S',A') - Q(S,A))

R is the team's reward (the sum of the agents' rewards). A joint action is the mixed-radix
number sum_i a_i K^i; it is allowed when every agent's part is allowed by its own mask. One
table and one argmax with a shared random tie-break: the agents cannot pick parts of two
different optima (the coordination problem of independent argmaxes).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def joint_allowed(allowed, j, K):
    """Whether every agent's part of joint action j is allowed (allowed: agents x K)."""
    for i in range(allowed.shape[0]):
        if not allowed[i, j % K]:
            return False
        j //= K
    return True


@njit(cache=True)
def best_value(Q, row, allowed, K):
    if row < 0:
        return 0.0
    best = -np.inf
    for j in range(Q.shape[1]):
        if joint_allowed(allowed, j, K) and Q[row, j] > best:
            best = Q[row, j]
    return best if best > -np.inf else 0.0


@njit(cache=True)
def update(Q, row, a, r, next_row, next_allowed, terminal, alpha, gamma, K):
    target = r
    if not terminal:
        target += gamma * best_value(Q, next_row, next_allowed, K)
    Q[row, a] += alpha * (target - Q[row, a])


@njit(cache=True)
def random_joint(allowed, K):
    """Every agent picks uniformly among its allowed actions (uniform over allowed joint actions)."""
    j, scale = 0, 1
    for i in range(allowed.shape[0]):
        n = 0
        for k in range(K):
            n += allowed[i, k] != 0
        pick = int(np.random.random() * n)
        for k in range(K):
            if allowed[i, k]:
                if pick == 0:
                    j += k * scale
                    break
                pick -= 1
        scale *= K
    return j


@njit(cache=True)
def choose(Q, row, allowed, epsilon, K):
    """Epsilon-greedy on the joint action, inside the masks."""
    if row < 0 or np.random.random() < epsilon:
        return random_joint(allowed, K)
    best = -np.inf
    choice, ties = 0, 0
    for j in range(Q.shape[1]):
        if not joint_allowed(allowed, j, K):
            continue
        v = Q[row, j]
        if v > best:
            best, choice, ties = v, j, 1
        elif v == best:
            ties += 1
            if np.random.random() * ties < 1.0:
                choice = j
    return choice
