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

from amarlc.marl import iql


@njit(cache=True, inline="always")
def joint_allowed(allowed, j, K):
    """Whether every agent's part of joint action j is allowed (allowed: agents x K)."""
    for i in range(allowed.shape[0]):
        if not allowed[i, j % K]:
            return False
        j //= K
    return True


@njit(cache=True, inline="always")
def joint_mask_into(allowed, K, out):
    """The allowed joint actions as one mask over sum_i a_i K^i (so the single-agent rules apply), into row 0 of
    `out` (1 x K^n; the loop allocates it once): built agent by agent, with no division (`joint_allowed`'s
    answer for every j)."""
    for a in range(K):  # agent 0's part, then each further agent's K blocks, the last block (a = 0) last
        out[0, a] = 1 if allowed[0, a] else 0
    size = K
    for i in range(1, allowed.shape[0]):
        for a in range(K - 1, -1, -1):
            for j in range(size):
                out[0, a * size + j] = 1 if out[0, j] and allowed[i, a] else 0
        size *= K
    return out


@njit(cache=True)
def joint_mask(allowed, K):
    return joint_mask_into(allowed, K, np.zeros((1, K ** allowed.shape[0]), np.int8))[0]


@njit(cache=True)
def best_value(Q, row, allowed, K):
    return iql.best_value_at(Q, row, joint_mask_into(allowed, K, np.zeros((1, K ** allowed.shape[0]), np.int8)), 0)


@njit(cache=True, inline="always")
def update_into(Q, row, a, r, next_row, next_allowed, terminal, alpha, gamma, K, joint):
    """`update` with `joint` as room for the joint mask."""
    iql.update_at(Q, row, a, r, next_row, joint_mask_into(next_allowed, K, joint), 0, terminal, alpha, gamma)


@njit(cache=True)
def update(Q, row, a, r, next_row, next_allowed, terminal, alpha, gamma, K):
    update_into(Q, row, a, r, next_row, next_allowed, terminal, alpha, gamma, K,
                np.zeros((1, K ** next_allowed.shape[0]), np.int8))


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
def choose_into(Q, row, allowed, epsilon, K, joint):
    """`choose` with `joint` as room for the joint mask."""
    if row < 0 or np.random.random() < epsilon:
        return random_joint(allowed, K)
    return iql.greedy_at(Q, row, joint_mask_into(allowed, K, joint), 0)


@njit(cache=True)
def choose(Q, row, allowed, epsilon, K):
    """Epsilon-greedy on the joint action, inside the masks."""
    return choose_into(Q, row, allowed, epsilon, K, np.zeros((1, K ** allowed.shape[0]), np.int8))
