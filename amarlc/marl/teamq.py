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

from amarlc.marl import iql, mt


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


@njit(cache=True, inline="always")
def joint_list_into(allowed, K, out):
    """The allowed joint actions in increasing order, into out[:count] (the loop's; returns count): the work is
    proportional to how many there are, where a mask costs K^n entries to build and to scan."""
    c = 0
    for a in range(K):  # agent 0's part (the lowest digit)
        if allowed[0, a]:
            out[c] = a
            c += 1
    scale = K
    for i in range(1, allowed.shape[0]):  # then each further agent's digit, its blocks written last to first
        n_i = 0
        for a in range(K):
            n_i += allowed[i, a] != 0
        rank = n_i
        for a in range(K - 1, -1, -1):
            if allowed[i, a]:
                rank -= 1
                for x in range(c):
                    out[rank * c + x] = out[x] + a * scale
        c *= n_i
        scale *= K
    return c


@njit(cache=True, inline="always")
def greedy_list(Q, row, joint, count, rng):
    """`iql.greedy_at` over the joint actions joint[:count] (increasing: the same ties, the same draws)."""
    if row < 0:  # uniform (`iql.uniform_at`: one draw)
        pick = int(mt.random(rng) * count)
        return joint[pick] if count > 0 else 0
    best = -np.inf
    choice, ties = 0, 0
    for x in range(count):
        j = joint[x]
        v = Q[row, j]
        if v > best:
            best, choice, ties = v, j, 1
        elif v == best:
            ties += 1
            if mt.random(rng) * ties < 1.0:
                choice = j
    return choice


@njit(cache=True, inline="always")
def best_list(Q, row, joint, count):
    """`iql.best_value_at` over the joint actions joint[:count]."""
    if row < 0:
        return 0.0
    best = -np.inf
    for x in range(count):
        if Q[row, joint[x]] > best:
            best = Q[row, joint[x]]
    return best if best > -np.inf else 0.0


@njit(cache=True, inline="always")
def choose_list(Q, row, allowed, epsilon, K, joint, jn, rng):
    """`choose_into` with the joint actions as a list (`joint_list_into`): jn[0] their count, jn[1] 1 when
    joint[:jn[0]] already holds those of `allowed` (the loop's update listed them for the state it moved to)."""
    if row < 0 or mt.random(rng) < epsilon:
        return random_joint(allowed, K, rng)
    if jn[1] == 0:
        jn[0] = joint_list_into(allowed, K, joint)
        jn[1] = 1
    return greedy_list(Q, row, joint, jn[0], rng)


@njit(cache=True, inline="always")
def update_list(Q, row, a, r, next_row, next_allowed, terminal, alpha, gamma, K, joint, jn):
    """`update_into` with the joint actions of `next_allowed` listed into joint (for `choose_list` next)."""
    target = r
    jn[1] = 0
    if not terminal:
        jn[0] = joint_list_into(next_allowed, K, joint)
        jn[1] = 1
        target += gamma * best_list(Q, next_row, joint, jn[0])
    Q[row, a] += alpha * (target - Q[row, a])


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
def random_joint(allowed, K, rng):
    """Every agent picks uniformly among its allowed actions (uniform over allowed joint actions)."""
    j, scale = 0, 1
    for i in range(allowed.shape[0]):
        n = 0
        for k in range(K):
            n += allowed[i, k] != 0
        pick = int(mt.random(rng) * n)
        for k in range(K):
            if allowed[i, k]:
                if pick == 0:
                    j += k * scale
                    break
                pick -= 1
        scale *= K
    return j


@njit(cache=True, inline="always")
def choose_into(Q, row, allowed, epsilon, K, joint, rng):
    """`choose` with `joint` as room for the joint mask."""
    if row < 0 or mt.random(rng) < epsilon:
        return random_joint(allowed, K, rng)
    return iql.greedy_at(Q, row, joint_mask_into(allowed, K, joint), 0, rng)


@njit(cache=True)
def choose(Q, row, allowed, epsilon, K):
    """Epsilon-greedy on the joint action, inside the masks."""
    return choose_into(Q, row, allowed, epsilon, K, np.zeros((1, K ** allowed.shape[0]), np.int8), mt.from_numpy())
