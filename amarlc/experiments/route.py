"""A route potential for the runner's learners: each agent's own optimal value in the runner's model of its
moves under the strict masks, alone (docs/adapt.md, "What is copied into them"; `amarlc train
--route-potential`, and `--reuse-as policy-route` over the old greedy policy).

The masks already say which abstract moves an agent's selected policy makes; the world arrays say, node by
node, where each action leads, what it costs, where the flags are and how likely a move is to damage the
agent. Solving that one-agent problem (value iteration over the node and mask state pairs it can reach x
the subsets of its own flags, compiled; the partner standing still) gives each state a value phi: what the
agent could get if it had the map, its flags (the ones its masks let it reach) less the battery it spends
on the way. Used as the potential of potential-based shaping (Ng, Harada and Russell 1999), phi keeps the
optimal policies of the mission's own rewards; made as its equivalent initialisation (Wiewiora 2003), it is
added to every allowed entry of every state's row before training (states never met get a row of their
own), and the learners explore none of those states (reuse_exploit=1): they are greedy on these values.

The model is the loop's, step for step (`loop._take_action`, `_end_step`, `_finish_step`): an action's
successor and gate, its battery (the idle battery when staying), a move's damage drawn when it is committed
and the mask state it leads to, the flags on entering a node. It leaves out what one agent cannot know
alone: its partner (whose flags it counts as never collected), its battery running out, the step limit,
damage deferred to arrival (here charged on commit), and the completion reward, which comes when the whole
team is done: an agent with the shorter task would count it at its own last flag, long before it comes,
and learn that down, its greedy choice flipping meanwhile (measured on the changed grid: docs/adapt.md).
So phi is what an agent's own part is worth, not the true values; any phi keeps the optimal policies, a
closer one only learns faster.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numba import njit

from amarlc.experiments.run import RunError, npz
from amarlc.marl.config import TrainConfig
from amarlc.marl.episodes import Tables, allowed_at, mask_arrays, state_keys, width_of
from amarlc.marl.interface import MASK_STRICT
from amarlc.marl.world import World
from amarlc.output import dumps, write_atomic

SIZE_LIMIT = 4_000_000  # entries (nodes x mask states x actions x 2 outcomes x flag sets) value iteration may hold
# (about ten arrays of them, 8 bytes an entry: some 300 MB at most)
ITERATIONS = 5_000  # value iteration stops earlier once no value moves by more than TOLERANCE
TOLERANCE = 1e-9


def check(w: World, algo: str) -> None:
    """Refuse (RunError) a world or learner the route potential does not model."""
    if algo != "iql":
        raise RunError(f"the route potential is for IQL's per-agent tables, not {algo}")
    if w.mask_mode != MASK_STRICT:
        raise RunError("the route potential follows the selected policy's strict masks: train with strict masks")
    if (w.need > 0).any():
        raise RunError("the route potential models a team's progress as the flags collected; this mission also "
                       "counts visits (a 'visited' goal): use --reuse-as policy")
    for i in range(w.n_agents):
        size = int(w.node_count[i]) * int(w.comp_states[w.comp_of[i]]) * w.n_actions * 2 << len(w.flag_names)
        if size > SIZE_LIMIT:
            raise RunError(f"the route potential of {w.agents[i]} would hold {size:,} entries (more than "
                           f"{SIZE_LIMIT:,}): too many nodes, mask states or flags; use --reuse-as policy")


class _Model:
    """Agent i's moves under its strict masks, as arrays over (node, mask state, action, outcome)."""

    def __init__(self, w: World, i: int, config: TrainConfig):
        masks = mask_arrays(w)
        c, col = int(w.comp_of[i]), int(w.col_of[i])
        N, M, K = int(w.node_count[i]), int(w.comp_states[c]), w.n_actions
        self.allowed = np.zeros((N, M, K), bool)
        self.to = np.zeros((N, M, K, 2), np.int64)  # the node reached
        self.mask = np.zeros((N, M, K, 2), np.int64)  # the mask state reached
        self.prob = np.zeros((N, M, K, 2))
        self.reward = np.zeros((N, M, K, 2))  # battery and damage (flags and completion come with the flags)
        self.dead = np.zeros((N, M, K, 2), bool)  # damaged: the agent acts no more
        mstate = masks.comp_initial.copy()
        for q in range(M):
            mstate[c] = q
            for u in range(N):
                allowed = allowed_at(w, masks, i, u, mstate).astype(bool)
                self.allowed[u, q] = allowed
                for k in np.flatnonzero(allowed):
                    v = int(w.succ[i, u, k])
                    j, g = int(w.commit[i, u, k]), 0
                    if w.gate.shape[3] > 1 and w.gate[i, u, k, 1] >= 0:  # the first gate the mask allows
                        g = next(g for g in range(w.gate.shape[3]) if w.gate[i, u, k, g] >= 0
                                 and masks.allowed[c, q, col, w.gate[i, u, k, g]])
                        j = int(w.gate[i, u, k, g])
                    used = config.idle_battery if v == u and k == 0 else float(w.battery[i, u, k])
                    d = float(w.route_damage[i, j]) if j > 0 else 0.0
                    for o, p in ((0, 1.0 - d), (1, d)):
                        q2 = int(w.nxt[c, q, col, j, o]) if j > 0 else q
                        self.to[u, q, k, o], self.mask[u, q, k, o] = v + g, q if q2 < 0 else q2
                        self.prob[u, q, k, o] = p
                        self.reward[u, q, k, o] = -config.battery_weight * used - (config.damage_penalty if o else 0.0)
                        self.dead[u, q, k, o] = o == 1
        self.flags = w.node_flags[i, :N].astype(np.int64)
        self.reach = np.zeros((N, M), bool)  # the (node, mask state) pairs the agent can be in
        self.goals = self._reachable_flags(int(w.start[i]), int(masks.comp_initial[c]))

    def _reachable_flags(self, start: int, q0: int) -> int:
        """The flags at the nodes the masks let the agent reach (its part of the mission); marks `reach`."""
        seen, order, flags = {(start, q0)}, [(start, q0)], 0
        for u, q in order:
            self.reach[u, q] = True
            flags |= int(self.flags[u])
            for k in np.flatnonzero(self.allowed[u, q]):
                for o in (0, 1):
                    if self.prob[u, q, k, o] > 0:  # damaged too: it acts until it arrives
                        nxt = (int(self.to[u, q, k, o]), int(self.mask[u, q, k, o]))
                        if nxt not in seen:
                            seen.add(nxt)
                            order.append(nxt)
        return flags


def agent_values(w: World, i: int, config: TrainConfig) -> tuple[np.ndarray, np.ndarray, int]:
    """Agent i's optimal values alone, V[node, mask state, flags collected]: its flags less its battery, until it
    holds every flag its masks let it reach (0 for an agent whose masks reach none); its allowed actions [node,
    mask state, action], and those flags (a bit set)."""
    m = _Model(w, i, config)
    N, M, K = m.allowed.shape
    P = 1 << len(w.flag_names)
    if m.goals == 0:
        return np.zeros((N, M, P)), m.allowed, 0
    # only its own flags count (it reaches no other): value iteration over their subsets, then spread over P
    bits = [b for b in range(len(w.flag_names)) if m.goals >> b & 1]

    def own(x):
        return sum(((x >> b) & 1) << j for j, b in enumerate(bits))

    sets = np.arange(1 << len(bits))
    mine = np.array([own(int(f)) for f in m.flags])
    fresh = mine[m.to][..., None] & ~sets  # (N, M, K, 2, subsets): the flags picked up on arriving
    after = sets | fresh
    count = np.array([bin(f).count("1") for f in sets])
    stop = (after == sets[-1]) | m.dead[..., None]
    gain = m.reward[..., None] + config.flag_reward * count[fresh]
    V = _iterate(m.reach, m.allowed, m.to, m.mask, m.prob, gain, stop, after, config.gamma, ITERATIONS, TOLERANCE)
    V = V[:, :, [own(p & m.goals) for p in range(P)]]
    return V, m.allowed, m.goals


@njit(cache=True)
def _iterate(reach, allowed, to, mask, prob, gain, stop, after, gamma, iterations, tolerance):
    """Value iteration, in place (Gauss-Seidel): V[u, q, f] = max over allowed k of the sum over the two outcomes
    of prob * (gain + gamma * V[successor]), the successor's value 0 where the agent stops; over the (node, mask
    state) pairs the agent can reach (the others, never met, keep 0)."""
    N, M, K = allowed.shape
    P = gain.shape[4]
    V = np.zeros((N, M, P))
    for _ in range(iterations):
        delta = 0.0
        for u in range(N):
            for q in range(M):
                if not reach[u, q]:
                    continue
                for f in range(P):
                    best = -np.inf
                    for k in range(K):
                        if not allowed[u, q, k]:
                            continue
                        total = 0.0
                        for o in range(2):
                            p = prob[u, q, k, o]
                            if p > 0.0:
                                x = gain[u, q, k, o, f]
                                if not stop[u, q, k, o, f]:
                                    x += gamma * V[to[u, q, k, o], mask[u, q, k, o], after[u, q, k, o, f]]
                                total += p * x
                        if total > best:
                            best = total
                    if best == -np.inf:
                        best = 0.0
                    delta = max(delta, abs(best - V[u, q, f]))
                    V[u, q, f] = best
        if delta < tolerance:
            break
    return V


def add_potential(tables: Tables, w: World, config: TrainConfig) -> dict:
    """Shift every row of `tables` (IQL, on `w`) to its advantages (each allowed entry minus the row's best: the
    preferences kept, the old value level dropped) plus the state's route potential, and give every other
    state a row holding its potential on its allowed actions. Returns per agent the potential at its start and
    the rows added."""
    keys = state_keys(w, "iql")
    n, F = w.n_agents, len(w.flag_names)
    if keys.P != keys.fstride << F:
        raise RunError("the route potential expects the progress to be the flags collected")
    report = {}
    have = tables.arrays()
    existing = have["state_key"]
    for i in range(n):
        V, allowed, _ = agent_values(w, i, config)
        N, M, P = V.shape
        u, q, p = np.meshgrid(np.arange(N), np.arange(M), np.arange(P), indexing="ij")
        key = (((u * keys.P + p * keys.fstride) * keys.M + q) * n + i).ravel()
        order = np.argsort(key)
        key, u, q, p = key[order], u.ravel()[order], q.ravel()[order], p.ravel()[order]
        known = np.isin(key, existing)
        mine = existing % n == i
        for k, r in zip(existing[mine].tolist(), have["row"][mine].tolist()):  # advantages plus the potential
            x = int(np.searchsorted(key, k))
            ok = allowed[u[x], q[x]]
            row = tables.Q[r]
            tables.Q[r] = np.where(ok, row - row[ok].max() + V[u[x], q[x], p[x]], 0.0)
        fresh = ~known
        count = int(fresh.sum())
        while tables.Q.shape[0] < int(tables.used[0]) + count + 1:
            tables.grow()
        rows = np.arange(int(tables.used[0]), int(tables.used[0]) + count)
        tables.Q[rows] = np.where(allowed[u[fresh], q[fresh]], V[u[fresh], q[fresh], p[fresh]][:, None], 0.0)
        tables.used[0] += count
        _index(tables, key[fresh], rows)
        start = int(w.start[i])
        report[w.agents[i]] = {"rows_added": count,
                               "potential_at_start": round(float(V[start, int(w.comp_initial[w.comp_of[i]]), 0]), 6)}
    tables.copied = int(tables.used[0])  # every row was written here: reuse_exploit=1 explores none of them
    return report


def _index(tables: Tables, keys: np.ndarray, rows: np.ndarray) -> None:
    from amarlc.marl.episodes import _index_width
    from amarlc.marl.loop import index_fill

    width = _index_width(int(tables.used[1]) + len(keys))
    if width > tables.index.shape[1]:
        tables.reindex(width)
    index_fill(tables.index, keys.astype(np.int64), rows.astype(np.int64))
    tables.used[1] += len(keys)


# --- runs without reuse (amarlc train --route-potential) -------------------------------------------------------


def plan(w: World, algo: str, config: TrainConfig) -> tuple[dict, Tables]:
    """route.json's document and the starting tables of every seed (the same for all): empty tables with the
    route potential under every state (`add_potential`)."""
    check(w, algo)
    tables = Tables(algo, width_of(w, algo))
    agents = add_potential(tables, w, config)
    return {"format": "amarlc-route/1", "algorithm": algo, "agents": agents,
            "rule": "each agent alone in the runner's model of its moves under the strict masks: its flags less "
                    "its battery (no completion reward, no partner); every state's allowed actions start at its "
                    "value (potential-based shaping as its initialisation); no state is explored "
                    "(reuse_exploit=1)"}, tables


def write_plan(folder: Path, doc: dict, tables: Tables, seeds: list[int]) -> None:
    """Write `plan`'s result into a run folder made by `run.start`: reuse/seed-K.npz (read by
    `run.initial_tables`) and route.json."""
    data = npz(tables.arrays())
    for seed in seeds:
        write_atomic(folder / "reuse" / f"seed-{seed}.npz", data)
    write_atomic(folder / "route.json", dumps(doc))


def summary_text(doc: dict) -> str:
    return "route potential (every state starts at its agent's own value; none explored): " + "; ".join(
        f"{a}: {d['rows_added']:,} rows, {d['potential_at_start']:g} at the start" for a, d in doc["agents"].items())
