"""The loop's floor (issue 26): the fastest compiled loop for exactly the learning problem amarlc's loop solves.

    python bench/runner_floor.py [--mission M ...] [--algo A ...] [--mode strict|none ...] [--from 2000]
                                 [--to 50000] [--repeats 3] [--plain-runs 2] [--check 3000] [--dense-mb 2500]
    python bench/runner_floor.py --latency

For every world (the search-rescue grid, map B) x algorithm (IQL, Team-Q, WoLF-PHC) x masks (strict, none) it
prints, in one run, agent-steps per CPU second of

- the floor: a numba loop written for this one problem with everything amarlc's loop does for generality
  stripped (below), over the same episodes as the loop alone (`--from`..`--to`, after 0..`--from` untimed), in
  each of two table layouts (below); the faster is the row's floor;
- amarlc's loop alone (`bench/runner.py`'s `loop_rate`: `episodes.run_chunk`, tables as they grow);
- the plain-Python IQL loop (`bench/runner.py`'s `plain_iql`, the issue's baseline),

each the best of `--repeats` rounds taking turns (best: contention only adds time), the ratios floor / plain,
loop / plain and loop / floor, the time per agent-step, and the machine's latency of one dependent random read
(`chase_ns`: a pointer chase over a random cycle of cache lines) over an array the size of amarlc's tables (Q rows
used, WoLF-PHC's policies, the state index) and of each floor layout's largest array. `--latency` prints that
latency for arrays of 16 KB to 512 MB instead. A row whose floor is under 50x the plain loop cannot reach 50x on
this machine by any layout of amarlc's loop.

The floor solves the same learning problem: the same world and moves (amarlc's own arrays,
`episodes.loop_inputs`), rewards, schedule and hyperparameters, masks, episodes and number of agent-steps, and the
same generator drawn in the same order (`amarlc.marl.mt`, reseeded every episode from (seed, episode), as a resumed
run needs; the damage draw of every committed move is kept though neither world can damage a robot, so that the
values stay amarlc's). Before the timed rounds, `check` runs both for one seed of `--check` episodes and compares,
bit for bit, every Q value (WoLF-PHC: also pi, the average policy and the visits) of every state amarlc met with
the floor's, each episode's return and the total of agent-steps, and finds no value the floor has elsewhere
("equal" in the table). What is stripped:

- no hashing: a state's values are found from its mixed-radix key by arithmetic. IQL and WoLF-PHC use amarlc's own
  key ((node P + progress) M + mask state) n + agent; Team-Q numbers each agent's (node, whether it can act, mask
  state) among those its masks can reach (`team_codes`) and its key is progress x R_0 x R_1 (amarlc's key space is
  0.14-2.1 G keys under strict masks, 3-33 M here). Layout "key": the values at the key in a dense table
  (`np.zeros`: the system provides a page when it is first written; refused beyond `--dense-mb` MB of address
  space); layout "row": an int32 key -> row array and the rows in the order met (amarlc's layout, its index
  replaced by the array). Where the table is 512 KB or more, the next state's row is prefetched right after the
  choice (by key its address is arithmetic: no read before it);
- no typed dict, no interpreter for the completion condition: it is compiled for the world (`compile_condition`:
  Python source from the world's program, a global of the kernel, so numba inlines it (`kernel`)), evaluated when
  the progress changes where it reads nothing else, else every step;
- no metrics but each episode's return: no bounds, totals, risk, costs, trace, alarms, reuse; no mask modes but
  the world's (strict automata, one per agent, or none); no growth;
- every move precomputed per agent, node, mask state and action (`move_tables`: the node it leads to, the
  abstract move and the location it arrives at, the mask state after it, the flags there, the battery), packed in
  one record, and every allowed action listed, so a step reads one record and loops over the allowed actions only.

Team-Q's floor is written for two agents (both worlds have two). The kernels are compiled once per world and
algorithm (numba cannot cache them: the condition is generated), a few seconds each, inside the `check and
compile` column. Rates are per CPU second of this process (`time.process_time`).
"""

from __future__ import annotations

import argparse
import inspect
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from runner import WORLDS, compile_masks, load, loop_rate, loop_warm, plain_rate  # noqa: E402

from amarlc.experiments import run  # noqa: E402
from amarlc.jit import LoopCompiler  # noqa: E402
from amarlc.ir.cond_kernels import popcount  # noqa: E402
from amarlc.ir.cond_program import (  # noqa: E402
    AT_COUNT_AT,
    AT_COUNT_DAMAGED,
    AT_FALSE,
    AT_FLAGS,
    AT_TRUE,
    AT_VISITED,
    CMP_AT_LEAST,
    CMP_AT_MOST,
    OP_AND,
    OP_ATOM,
    OP_NOT,
)
from amarlc.marl import mt, wolf  # noqa: E402
from amarlc.marl.config import TrainConfig  # noqa: E402
from amarlc.marl.episodes import Tables, loop_inputs, metric_columns, run_chunk, width_of  # noqa: E402
from amarlc.marl.interface import MASK_NONE, MASK_STRICT  # noqa: E402
from amarlc.marl.loop import _fixed_tables, _static_condition, index_slot  # noqa: E402
from amarlc.marl.prefetch import prefetch  # noqa: E402

ALGORITHMS = ("iql", "teamq", "wolf")
# the move table's integer fields (`move_tables`)
F_NODE, F_ROUTE, F_LOC, F_M0, F_M1, F_FLAGS = range(6)


# --- the world compiled ------------------------------------------------------------------------------------------


def compile_condition(ops: np.ndarray, atoms: np.ndarray):
    """The completion condition as a compiled function of (visits, collected, node, damaged, node_loc): Python
    source built from the world's postfix program (no interpreter), `and`/`or` short-circuiting."""
    stack: list[str] = []
    for op, arg in ops.tolist():
        if op == OP_ATOM:
            kind, a, b, cmp, n = atoms[arg].tolist()
            if kind == AT_VISITED:
                stack.append(f"(visits[{a}] >= {n})")
            elif kind == AT_FLAGS:
                stack.append(f"(popcount(collected & {a}) >= {n})")
            elif kind in (AT_COUNT_AT, AT_COUNT_DAMAGED):
                agents = [i for i in range(64) if (a >> i) & 1]
                terms = [f"((({b} >> node_loc[{i}, node[{i}]]) & 1))" if kind == AT_COUNT_AT else f"damaged[{i}]"
                         for i in agents] or ["0"]
                rel = ">=" if cmp == CMP_AT_LEAST else "<=" if cmp == CMP_AT_MOST else "=="
                stack.append(f"(({' + '.join(terms)}) {rel} {n})")
            elif kind in (AT_TRUE, AT_FALSE):
                stack.append("True" if kind == AT_TRUE else "False")
            else:
                raise ValueError(f"condition atom {kind} is not in the runner's worlds")
        elif op == OP_NOT:
            stack.append(f"(not {stack.pop()})")
        else:
            args = [stack.pop() for _ in range(arg)][::-1]
            stack.append("(" + (" and " if op == OP_AND else " or ").join(args) + ")")
    source = f"def cond(visits, collected, node, damaged, node_loc):\n    return {stack[0]}\n"
    scope = {"popcount": popcount}
    exec(source, scope)  # noqa: S102 - source built above from integers only
    return njit(inline="always")(scope["cond"]), source


@njit(inline="always")
def _moves(n, acted, acts, node, m, pu, pm, mv, mvf, rng, left, reward, weight, pending, visits, last, need, t,
           damaged, active, damage_penalty, vstride, prog, fstride, collected, flag_reward, total_steps):
    """Every acting agent's chosen move made, as amarlc's loop makes it (both floors share it): the battery spent,
    the damage drawn on a route and felt on arrival, the visits' and the flags' rewards and progress; pu, pm receive
    each agent's node and mask state before it. Returns the agent-steps, the progress and the flags."""
    for i in range(n):
        if not acted[i]:
            continue
        total_steps += 1
        u, mm, k = node[i], m[i], acts[i]
        pu[i], pm[i] = u, mm
        spent = mvf[i, u, mm, k, 0]
        left[i] -= spent
        reward[i] -= weight * spent
        if mv[i, u, mm, k, F_ROUTE] > 0:
            o = 1 if mt.random(rng) < mvf[i, u, mm, k, 1] else 0
            pending[i] = o
            m[i] = mv[i, u, mm, k, F_M1] if o else mv[i, u, mm, k, F_M0]
        node[i] = mv[i, u, mm, k, F_NODE]
        loc = mv[i, u, mm, k, F_LOC]
        if loc >= 0:
            before = visits[loc]
            visits[loc] += 1
            if need[loc] > 0 and before < need[loc]:
                reward[i] += (t + 1 - last[loc]) / (before + 1.0)
            last[loc] = t + 1
            if pending[i] == 1:
                damaged[i] = 1
                active[i] = False
                reward[i] -= damage_penalty
            pending[i] = 0
            if need[loc] > 0 and visits[loc] <= need[loc]:
                prog += vstride[loc]
        fresh = mv[i, u, mm, k, F_FLAGS] & ~collected
        if fresh:
            collected |= fresh
            reward[i] += flag_reward * popcount(fresh)
            prog += fresh * fstride
        if left[i] <= 1e-9 and spent > 0:
            left[i] = 0.0
            active[i] = False
    return total_steps, prog, collected


def move_tables(inputs):
    """Per agent, node, mask state and allowed action: the move (F_* fields: the node it leads to, the abstract
    move committed (0: none), the location it arrives at (-1: none), the mask state after it unharmed and damaged,
    the flags at the node it leads to) and its battery and damage probability; and per agent, node and mask state
    the allowed actions in increasing order. As amarlc's loop computes them (`loop._fixed_tables`, `_take_action`,
    `_complete_move`), once, before the loop."""
    w, mk = inputs.world, inputs.masks
    mode = mk.mode
    if mode not in (MASK_NONE, MASK_STRICT):
        raise ValueError("the floor has strict masks or none")
    n, N, K = w.succ.shape
    if mode == MASK_STRICT and sorted(mk.comp_of.tolist()) != list(range(n)):
        raise ValueError("the floor needs one mask automaton per agent")
    veto = np.zeros(w.route_target.shape, np.int8)
    fa, fg = _fixed_tables(w.succ, w.gate, mode, mk.allowed, mk.comp_of, mk.col_of, mk.budget, mk.live,
                           w.route_source, w.route_target, w.must_move, w.need.shape[0], veto)
    S = fa.shape[2]
    mv = np.full((n, N, S, K, 6), -1, np.int64)
    mvf = np.zeros((n, N, S, K, 2))
    cnt = np.zeros((n, N, S), np.int64)
    lst = np.zeros((n, N, S, K), np.int64)
    for i in range(n):
        c, col = int(mk.comp_of[i]), int(mk.col_of[i])
        for u in range(N):
            for m in range(S):
                for k in range(K):
                    if not fa[i, u, m, k]:
                        continue
                    lst[i, u, m, cnt[i, u, m]] = k
                    cnt[i, u, m] += 1
                    v = int(w.succ[i, u, k])
                    j, g = int(w.commit[i, u, k]), 0
                    if w.gate.shape[3] > 1 and w.gate[i, u, k, 1] >= 0:
                        g = int(fg[i, u, m, k])
                        j = int(w.gate[i, u, k, g])
                    m0 = m1 = m
                    if mode == MASK_STRICT and j > 0:
                        s0, s1 = int(mk.nxt[c, m, col, j, 0]), int(mk.nxt[c, m, col, j, 1])
                        m0 = s0 if s0 >= 0 else m
                        m1 = s1 if s1 >= 0 else m
                    a = int(w.arrive[i, u, k])
                    mv[i, u, m, k] = (v + g, j, int(w.route_target[i, a]) if a > 0 else -1, m0, m1,
                                      int(w.node_flags[i, v + g]))
                    mvf[i, u, m, k, 0] = inputs.schedule.idle_battery if v == u and k == 0 else w.battery[i, u, k]
                    mvf[i, u, m, k, 1] = w.route_damage[i, j] if j > 0 else 0.0
    return mv, mvf, cnt, lst


def initial_mask(inputs) -> np.ndarray:
    mk = inputs.masks
    if mk.mode == MASK_STRICT:
        return np.array([mk.comp_initial[mk.comp_of[i]] for i in range(len(inputs.world.start))], np.int64)
    return np.zeros(len(inputs.world.start), np.int64)


def team_codes(inputs, mv, cnt, lst) -> tuple[np.ndarray, np.ndarray]:
    """Team-Q: per agent, every (node digit, mask state) it can be in, numbered (-1: never): its digit is its node,
    + N once it can no longer act (amarlc's), reached from its start through the moves its masks allow (and
    the digit + N of every state reached: an agent can stop anywhere). Returns the codes (n, 2N, S) and R (n,)."""
    n, N, S = cnt.shape
    m0 = initial_mask(inputs)
    codes = np.full((n, 2 * N, S), -1, np.int64)
    R = np.zeros(n, np.int64)
    for i in range(n):
        seen = {(int(inputs.world.start[i]), int(m0[i]))}
        todo = list(seen)
        while todo:
            u, m = todo.pop()
            for x in range(cnt[i, u, m]):
                k = lst[i, u, m, x]
                for m2 in {int(mv[i, u, m, k, F_M0]), int(mv[i, u, m, k, F_M1])}:
                    s = (int(mv[i, u, m, k, F_NODE]), m2)
                    if s not in seen:
                        seen.add(s)
                        todo.append(s)
        c = 0
        for u, m in sorted(seen):
            for digit in (u, u + N):
                codes[i, digit, m] = c
                c += 1
        R[i] = c
    return codes, R


# --- the floor's loops --------------------------------------------------------------------------------------------


@njit(inline="always")
def _lookup(rowof, used, key, create):
    """A key's row: the key itself (`rowof` of length 1: values by key), else rowof[key]; a new row when `create`
    (-1: none; -2: no room left, the caller stops)."""
    if rowof.shape[0] == 1:
        return key
    r = rowof[key]
    if r < 0 and create:
        if used[0] >= used[1]:
            return -2
        r = used[0]
        rowof[key] = r
        used[0] += 1
    return r


@njit(inline="always")
def _lookup_index(rowof, used, key, create):
    """`_lookup` in a hash index (amarlc's, `loop.index_slot`; the kernels of layout "index" call it)."""
    h = index_slot(rowof, key)
    if rowof[h, 0] == key:
        return rowof[h, 1]
    if not create:
        return -1
    if used[0] >= used[1]:
        return -2
    rowof[h, 0] = key
    rowof[h, 1] = used[0]
    used[0] += 1
    return rowof[h, 1]


@njit(inline="always")
def _start(e, e0, seed, block, seeds, rng, e1):
    slot = (e - e0) % mt.BLOCK
    if slot == 0:
        for x in range(mt.BLOCK):
            seeds[x] = (seed * 1000003 + (e + x) * 7919 + 12345) % 4294967295
        mt.seed_block(block, seeds, min(mt.BLOCK, e1 - e))
    mt.start(rng, block, slot)


def floor_agents(is_wolf, cond_static, mv, mvf, cnt, lst, start, minit, need, vstride, fstride, node_loc, P,
                 M, Q, pi, avg, count, seen, rowof, used, steps_tab, seed, e0, e1, episodes, max_steps, alpha0, alpha_decay,
                 alpha_min, gamma, eps_start, eps_end, eps_fraction, battery, weight, damage_penalty, flag_reward,
                 complete_reward, returns, do_prefetch):
    """IQL (`is_wolf` False) or WoLF-PHC over episodes e0..e1-1 (`kernel`: compiled with the world's `cond`): the
    values at amarlc's key (`rowof` of length 1) or at its row in `rowof`. Returns the agent-steps (-1: the rows are
    full); `returns` receives each episode's return."""
    n, L = start.shape[0], need.shape[0]
    node, m, key, acts = np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n, np.int64)
    pu, pm = np.zeros(n, np.int64), np.zeros(n, np.int64)
    active, acted, pending, damaged = np.zeros(n, np.bool_), np.zeros(n, np.bool_), np.zeros(n, np.int64), \
        np.zeros(n, np.int64)
    left, reward = np.zeros(n), np.zeros(n)
    visits, last = np.zeros(L, np.int64), np.zeros(L, np.int64)
    block, seeds, rng = np.zeros((mt.BLOCK, mt.N), np.uint32), np.zeros(mt.BLOCK, np.int64), \
        np.zeros(mt.STATE, np.uint32)
    total_steps = 0
    for e in range(e0, e1):
        _start(e, e0, seed, block, seeds, rng, e1)
        frac = e / max(1.0, eps_fraction * episodes)
        eps = eps_end + (eps_start - eps_end) * max(0.0, 1.0 - frac)
        alpha = max(alpha_min, alpha0 * alpha_decay ** e)
        for i in range(n):
            node[i], m[i], active[i], left[i], pending[i], damaged[i] = start[i], minit[i], True, battery, 0, 0
        for x in range(L):
            visits[x], last[x] = 0, 0
        collected, prog = 0, 0
        for i in range(n):
            r = _lookup(rowof, used, ((node[i] * P + prog) * M + m[i]) * n + i, True)
            if r == -2:
                return -1
            key[i] = r
            if is_wolf and seen[r] == 0:
                c = cnt[i, node[i], m[i]]
                for x in range(c):
                    pi[r, lst[i, node[i], m[i], x]] = 1.0 / c
                    avg[r, lst[i, node[i], m[i], x]] = 1.0 / c
                seen[r] = 1
        cond_prog, value, total, t = -1, False, 0.0, 0
        while t < max_steps:
            for i in range(n):  # the choice
                acted[i] = active[i]
                reward[i] = 0.0
                if not active[i]:
                    acts[i] = 0
                    continue
                u, mm, r = node[i], m[i], key[i]
                c = cnt[i, u, mm]
                if mt.random(rng) < eps:
                    a = lst[i, u, mm, int(mt.random(rng) * c)]
                elif is_wolf:
                    x0 = mt.random(rng)
                    acc = 0.0
                    a = lst[i, u, mm, c - 1]
                    for x in range(c):
                        k = lst[i, u, mm, x]
                        acc += pi[r, k]
                        if x0 < acc:
                            a = k
                            break
                else:
                    best, a, ties = -np.inf, 0, 0
                    for x in range(c):
                        k = lst[i, u, mm, x]
                        v = Q[r, k]
                        if v > best:
                            best, a, ties = v, k, 1
                        elif v == best:
                            ties += 1
                            if mt.random(rng) * ties < 1.0:
                                a = k
                acts[i] = a
                if do_prefetch:  # the next state's row (by key: arithmetic), its line asked for now
                    nk = _lookup(rowof, used, ((mv[i, u, mm, a, F_NODE] * P + prog) * M + mv[i, u, mm, a, F_M0]) * n
                                 + i, False)
                    if nk >= 0:
                        prefetch(Q, nk, 0)
                        if is_wolf:
                            prefetch(pi, nk, 0)
            total_steps, prog, collected = _moves(n, acted, acts, node, m, pu, pm, mv, mvf, rng, left, reward, weight,
                                                    pending, visits, last, need, t, damaged, active,
                                                    damage_penalty, vstride, prog, fstride, collected,
                                                    flag_reward, total_steps)
            t += 1
            if not cond_static or prog != cond_prog:
                value = cond(visits, collected, node, damaged, node_loc)
                cond_prog = prog
            any_active = False
            for i in range(n):
                if value and acted[i]:
                    reward[i] += complete_reward
                any_active = any_active or active[i]
                total += reward[i]
            finished = value or not any_active
            for i in range(n):  # the updates
                if not acted[i]:
                    continue
                r, a = key[i], acts[i]
                target = reward[i]
                if not (finished or not active[i]):
                    u, mm = node[i], m[i]
                    nk = _lookup(rowof, used, ((u * P + prog) * M + mm) * n + i, True)
                    if nk == -2:
                        return -1
                    c = cnt[i, u, mm]
                    if is_wolf and seen[nk] == 0:
                        for x in range(c):
                            pi[nk, lst[i, u, mm, x]] = 1.0 / c
                            avg[nk, lst[i, u, mm, x]] = 1.0 / c
                        seen[nk] = 1
                    best = -np.inf
                    for x in range(c):
                        v = Q[nk, lst[i, u, mm, x]]
                        if v > best:
                            best = v
                    target += gamma * (best if best > -np.inf else 0.0)
                    key[i] = nk
                Q[r, a] += alpha * (target - Q[r, a])
                if is_wolf:  # the policy step at r (`wolf.climb_at`), over the actions allowed there
                    u, mm = pu[i], pm[i]
                    count[r] += 1.0
                    cr = count[r]
                    c = cnt[i, u, mm]
                    now, mean, g, best = 0.0, 0.0, -1, -np.inf
                    for x in range(c):
                        k = lst[i, u, mm, x]
                        avg[r, k] += (pi[r, k] - avg[r, k]) / cr
                        q = Q[r, k]
                        now += pi[r, k] * q
                        mean += avg[r, k] * q
                        if q > best:
                            best, g = q, k
                    if c >= 2:
                        step = steps_tab[0, c] if now > mean else steps_tab[1, c]
                        moved = 0.0
                        for x in range(c):
                            k = lst[i, u, mm, x]
                            if k != g:
                                d = min(pi[r, k], step)
                                pi[r, k] -= d
                                moved += d
                        pi[r, g] += moved
            if finished:
                break
        returns[e - e0] = total
    return total_steps


def floor_team(cond_static, mv, mvf, cnt, lst, codes, R0, R1, start, minit, need, vstride, fstride, node_loc, N,
               Q, rowof, used, seed, e0, e1, episodes, max_steps, alpha0, alpha_decay, alpha_min, gamma, eps_start,
               eps_end, eps_fraction, battery, weight, damage_penalty, flag_reward, complete_reward, K, returns,
               do_prefetch):
    """Team-Q, two agents, over episodes e0..e1-1: the team's key progress x R_0 x R_1 (`team_codes`); Q by key
    (`rowof` of length 1) or through rowof (key -> row, -1: none; `used[0]` rows used). Returns the agent-steps."""
    n, L = 2, need.shape[0]
    node, m, acts = np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n, np.int64)
    pu, pm = np.zeros(n, np.int64), np.zeros(n, np.int64)  # `_moves`' record (read by the agents' floor only)
    active, acted, pending, damaged = np.zeros(n, np.bool_), np.zeros(n, np.bool_), np.zeros(n, np.int64), \
        np.zeros(n, np.int64)
    left, reward = np.zeros(n), np.zeros(n)
    visits, last = np.zeros(L, np.int64), np.zeros(L, np.int64)
    block, seeds, rng = np.zeros((mt.BLOCK, mt.N), np.uint32), np.zeros(mt.BLOCK, np.int64), \
        np.zeros(mt.STATE, np.uint32)
    total_steps = 0
    for e in range(e0, e1):
        _start(e, e0, seed, block, seeds, rng, e1)
        frac = e / max(1.0, eps_fraction * episodes)
        eps = eps_end + (eps_start - eps_end) * max(0.0, 1.0 - frac)
        alpha = max(alpha_min, alpha0 * alpha_decay ** e)
        for i in range(n):
            node[i], m[i], active[i], left[i], pending[i], damaged[i] = start[i], minit[i], True, battery, 0, 0
        for x in range(L):
            visits[x], last[x] = 0, 0
        collected, prog = 0, 0
        key = (prog * R0 + codes[0, node[0], m[0]]) * R1 + codes[1, node[1], m[1]]
        row = _lookup(rowof, used, key, True)
        if row == -2:
            return -1
        cond_prog, value, total, t = -1, False, 0.0, 0
        while t < max_steps:
            u0, mm0, u1, mm1, on0, on1 = node[0], m[0], node[1], m[1], active[0], active[1]
            c0 = cnt[0, u0, mm0] if on0 else 1  # an agent that can no longer act only stays
            c1 = cnt[1, u1, mm1] if on1 else 1
            if mt.random(rng) < eps:  # `teamq.random_joint`: a draw per agent
                x = int(mt.random(rng) * c0)
                a0 = lst[0, u0, mm0, x] if on0 else 0
                y = int(mt.random(rng) * c1)
                a1 = lst[1, u1, mm1, y] if on1 else 0
            else:  # `teamq.greedy_list`: the joint actions in increasing order, ties drawn
                best, ja, ties = -np.inf, 0, 0
                for y in range(c1):
                    b = (lst[1, u1, mm1, y] if on1 else 0) * K
                    for x in range(c0):
                        j = (lst[0, u0, mm0, x] if on0 else 0) + b
                        v = Q[row, j]
                        if v > best:
                            best, ja, ties = v, j, 1
                        elif v == best:
                            ties += 1
                            if mt.random(rng) * ties < 1.0:
                                ja = j
                a0, a1 = ja % K, ja // K
            acts[0], acts[1] = a0, a1
            for i in range(n):
                acted[i] = active[i]
                reward[i] = 0.0
                if not active[i]:
                    acts[i] = 0
            if do_prefetch:
                d0 = mv[0, node[0], m[0], acts[0], F_NODE] if active[0] else node[0] + N
                d1 = mv[1, node[1], m[1], acts[1], F_NODE] if active[1] else node[1] + N
                m0 = mv[0, node[0], m[0], acts[0], F_M0] if active[0] else m[0]
                m1 = mv[1, node[1], m[1], acts[1], F_M0] if active[1] else m[1]
                nk = (prog * R0 + codes[0, d0, m0]) * R1 + codes[1, d1, m1]
                nr = _lookup(rowof, used, nk, False)
                if nr >= 0:
                    for col in range(0, Q.shape[1], 8):
                        prefetch(Q, nr, col)
                    prefetch(Q, nr, Q.shape[1] - 1)
            total_steps, prog, collected = _moves(n, acted, acts, node, m, pu, pm, mv, mvf, rng, left, reward, weight,
                                                    pending, visits, last, need, t, damaged, active,
                                                    damage_penalty, vstride, prog, fstride, collected,
                                                    flag_reward, total_steps)
            t += 1
            if not cond_static or prog != cond_prog:
                value = cond(visits, collected, node, damaged, node_loc)
                cond_prog = prog
            any_active = False
            for i in range(n):
                if value and acted[i]:
                    reward[i] += complete_reward
                any_active = any_active or active[i]
            r_team = 0.0  # `loop._sum`: the same sequential sum from zero
            r_team += reward[0]
            r_team += reward[1]
            total += reward[0]
            total += reward[1]
            finished = value or not any_active
            d0 = node[0] if active[0] else node[0] + N
            d1 = node[1] if active[1] else node[1] + N
            nk = (prog * R0 + codes[0, d0, m[0]]) * R1 + codes[1, d1, m[1]]
            nr = _lookup(rowof, used, nk, not finished)
            if nr == -2:
                return -1
            target = r_team
            if not finished:
                u0, mm0, u1, mm1, on0, on1 = node[0], m[0], node[1], m[1], active[0], active[1]
                c0 = cnt[0, u0, mm0] if on0 else 1
                c1 = cnt[1, u1, mm1] if on1 else 1
                best = -np.inf
                for y in range(c1):
                    b = (lst[1, u1, mm1, y] if on1 else 0) * K
                    for x in range(c0):
                        v = Q[nr, (lst[0, u0, mm0, x] if on0 else 0) + b]
                        if v > best:
                            best = v
                target += gamma * (best if best > -np.inf else 0.0)
            ja = acts[0] + acts[1] * K
            Q[row, ja] += alpha * (target - Q[row, ja])
            row = nr
            if finished:
                break
        returns[e - e0] = total
    return total_steps


def kernel(fn, cond, source: str, hashed: bool = False):
    """`fn` compiled with `cond` (a world's condition, `compile_condition`) as a global, so that numba inlines it
    (passed as an argument it would be a call, counting a reference to each array it takes, every step); copy
    propagation (`amarlc.jit.LoopCompiler`), as amarlc's loop: its inlined helpers count no references either."""
    key = (fn.__name__, source, hashed)
    if key not in _KERNELS:
        ns = dict(globals())
        ns["cond"] = cond
        if hashed:
            ns["_lookup"] = _lookup_index
        exec(compile(textwrap.dedent(inspect.getsource(fn)), f"<floor {fn.__name__}>", "exec"), ns)  # noqa: S102
        _KERNELS[key] = njit(nogil=True, pipeline_class=LoopCompiler)(ns[fn.__name__])
    return _KERNELS[key]


_KERNELS: dict = {}


# --- the machine's latency ---------------------------------------------------------------------------------------


@njit(cache=False)
def _chase(nxt, reads):
    p = 0
    for _ in range(reads):
        p = nxt[p]
    return p


LATENCY_SIZES = tuple(1 << b for b in range(14, 30, 2))  # 16 KB .. 512 MB


def chase_ns(nbytes: int, reads: int = 2_000_000, cap: int = 1 << 29) -> float:
    """Nanoseconds (CPU) of one dependent random read over an array of `nbytes` (at most `cap`): one int64 per
    64-byte line, the lines in one random cycle (Sattolo's shuffle), so every read misses where the array outgrows
    a cache; allocated by numpy (its large arrays on transparent huge pages, as the tables are)."""
    lines = max(2, min(nbytes, cap) // 64)
    order = np.random.default_rng(0).permutation(lines)
    cyc = np.empty(lines, np.int64)
    cyc[order[:-1]] = order[1:]
    cyc[order[-1]] = order[0]
    nxt = np.zeros(lines * 8, np.int64)
    nxt[::8] = cyc * 8
    _chase(nxt, 1000)
    t0 = time.process_time()
    _chase(nxt, reads)
    return (time.process_time() - t0) / reads * 1e9


# --- running the floor ---------------------------------------------------------------------------------------------


class Floor:
    """The floor of one row: its tables and compiled world, built once (untimed), then `run(e0, e1)`."""

    def __init__(self, w, algo: str, config: TrainConfig, seed: int = 0, layout: str = "key", dense_mb: int = 2500,
                 rows: int = 1 << 22, index_rows: int = 1 << 12):
        """`layout` "key": values at the key (a dense table over every key; refused beyond `dense_mb` MB of address
        space); "row": an int32 key -> row array and `rows` rows at most, in the order met (amarlc's layout, its
        hashing replaced by the array); "index": amarlc's layout (its hash index, `loop.index_slot`), sized for
        `index_rows` rows (what amarlc's tables hold at the end of the run)."""
        self.algo, self.seed = algo, seed
        self.inputs = inputs = loop_inputs(w, algo, config)
        wa, k, s = inputs.world, inputs.keys, inputs.schedule
        self.mv, self.mvf, self.cnt, self.lst = move_tables(inputs)
        self.minit = initial_mask(inputs)
        self.cond, self.cond_source = compile_condition(wa.cond_ops, wa.atoms)
        self.cond_static = bool(_static_condition(wa.atoms, wa.need))
        n, K = wa.succ.shape[0], wa.succ.shape[2]
        self.K = K
        self.sched = (s.episodes, s.max_steps, s.alpha, s.alpha_decay, s.alpha_min, s.gamma, s.epsilon_start,
                      s.epsilon_end, s.epsilon_fraction, s.battery, s.battery_weight, s.damage_penalty,
                      s.flag_reward, s.complete_reward)
        if algo == "teamq":
            if n != 2:
                raise ValueError("the Team-Q floor is written for two agents")
            self.codes, R = team_codes(inputs, self.mv, self.cnt, self.lst)
            self.R0, self.R1 = int(R[0]), int(R[1])
            space, W = k.P * self.R0 * self.R1, K ** n
        else:
            space, W = k.N * k.P * k.M * n, K
        self.space, self.layout = space, layout
        wolf_ = algo == "wolf"
        if layout == "key":
            if space * W * 8 * (3 if wolf_ else 1) > dense_mb << 20:
                raise MemoryError(f"{space:,} keys x {W} values: over {dense_mb} MB")
            self.rowof, nrows = np.zeros(1, np.int32), space
        elif layout == "row":
            self.rowof, nrows = np.full(space, -1, np.int32), min(space, rows)
        else:  # "index": amarlc's hashing, `index_rows` rows at most, the index at most a quarter full
            nrows = min(space, index_rows)
            self.rowof = np.full((1 << max(4, (4 * nrows - 1).bit_length()), 2), -1, np.int64)
        self.used = np.array([0, nrows], np.int64)
        self.Q = np.zeros((nrows, W))
        self.pi = np.zeros((nrows, W) if wolf_ else (1, 1))
        self.avg = np.zeros((nrows, W) if wolf_ else (1, 1))
        self.count = np.zeros(nrows if wolf_ else 1)
        self.seen = np.zeros(nrows if wolf_ else 1, np.int8)
        self.steps_tab = wolf.step_table(s.delta_win, s.delta_lose, K)
        self.biggest = self.Q.nbytes if layout == "key" else self.rowof.nbytes if layout == "row" else \
            self.rowof.nbytes + int(self.used[1]) * W * 8 * (3 if wolf_ else 1)
        self.prefetching = max(self.Q.nbytes if layout != "row" else 0, self.rowof.nbytes) >= 1 << 19

    def run(self, e0: int, e1: int) -> tuple[int, np.ndarray]:
        wa, k = self.inputs.world, self.inputs.keys
        returns = np.zeros(e1 - e0)
        (episodes, max_steps, alpha, alpha_decay, alpha_min, gamma, eps_start, eps_end, eps_fraction, battery,
         weight, damage_penalty, flag_reward, complete_reward) = self.sched
        if self.algo == "teamq":
            steps = kernel(floor_team, self.cond, self.cond_source, self.layout == "index")(self.cond_static, self.mv, self.mvf, self.cnt, self.lst, self.codes,
                               self.R0, self.R1, wa.start, self.minit, wa.need, k.vstride, k.fstride, wa.node_loc,
                               k.N, self.Q, self.rowof, self.used, self.seed, e0, e1, episodes, max_steps, alpha,
                               alpha_decay, alpha_min, gamma, eps_start, eps_end, eps_fraction, battery, weight,
                               damage_penalty, flag_reward, complete_reward, self.K, returns, self.prefetching)
        else:
            steps = kernel(floor_agents, self.cond, self.cond_source, self.layout == "index")(self.algo == "wolf", self.cond_static, self.mv, self.mvf, self.cnt,
                                 self.lst, wa.start, self.minit, wa.need, k.vstride, k.fstride, wa.node_loc, k.P, k.M,
                                 self.Q, self.pi, self.avg, self.count, self.seen, self.rowof, self.used,
                                 self.steps_tab, self.seed, e0, e1,
                                 episodes, max_steps, alpha, alpha_decay, alpha_min, gamma, eps_start, eps_end,
                                 eps_fraction, battery, weight, damage_penalty, flag_reward, complete_reward, returns,
                                 self.prefetching)
        if steps < 0:
            raise MemoryError("the floor's rows are full: raise `rows`")
        return int(steps), returns

    def floor_key(self, amarlc_key: int) -> int:
        """The floor's key of one of amarlc's state keys (the same for IQL and WoLF-PHC)."""
        if self.algo != "teamq":
            return amarlc_key
        k = self.inputs.keys
        x, parts = amarlc_key, []
        for _ in range(2):
            parts.append((x // k.M % (2 * k.N), x % k.M))
            x //= 2 * k.N * k.M
        (d1, m1), (d0, m0) = parts
        c0, c1 = int(self.codes[0, d0, m0]), int(self.codes[1, d1, m1])
        assert c0 >= 0 and c1 >= 0, "amarlc met a state the floor's codes say is unreachable"
        return (x * self.R0 + c0) * self.R1 + c1

    def row(self, key: int) -> int:
        if self.rowof.ndim == 2:
            h = int(index_slot(self.rowof, np.int64(key)))
            return int(self.rowof[h, 1]) if self.rowof[h, 0] == key else -1
        return key if self.rowof.shape[0] == 1 else int(self.rowof[key])


def check(w, algo: str, episodes: int, layout: str, seed: int = 0) -> str:
    """Both loops for one seed of `episodes` episodes: every value of every state amarlc met equals the floor's,
    as do the episodes' returns and the agent-steps (bit for bit), and the floor has no values elsewhere."""
    config = TrainConfig(episodes=episodes)
    t = Tables(algo, width_of(w, algo))
    m = np.zeros((episodes, len(metric_columns(w))))
    run_chunk(loop_inputs(w, algo, config), t, seed, 0, episodes, True, m)
    f = Floor(w, algo, config, seed, layout, index_rows=int(t.used[0]))
    steps, returns = f.run(0, episodes)
    a = t.arrays()
    rows = a["row"]
    fr = np.array([f.row(f.floor_key(int(x))) for x in a["state_key"]], np.int64)
    bits = np.int64
    ok_q = bool((fr >= 0).all()) and np.array_equal(f.Q[fr].view(bits), a["Q"][rows].view(bits))
    ok_w = True
    if algo == "wolf":
        ok_w = (np.array_equal(f.pi[fr].view(bits), a["pi"][rows].view(bits))
                and np.array_equal(f.avg[fr].view(bits), a["average_pi"][rows].view(bits))
                and np.array_equal(f.count[fr], a["visits"][rows]))
    ok_steps = steps == int(m[:, 0].sum())
    ok_ret = np.array_equal(returns.view(bits), m[:, 9].view(bits))
    touched = np.flatnonzero(np.any(f.Q != 0, axis=1)) if f.Q.nbytes < 1 << 28 else np.zeros(0, np.int64)
    extra = len(np.setdiff1d(touched, fr))  # values where amarlc has no state: none
    ok = ok_q and ok_w and ok_steps and ok_ret and extra == 0
    return f"{'equal' if ok else 'DIFFER'} ({len(rows):,} states, {steps:,} agent-steps" + \
        ("" if ok else f"; Q {ok_q}, policies {ok_w}, steps {ok_steps}, returns {ok_ret}, values elsewhere {extra}") + ")"


def amarlc_bytes(w, algo: str, episodes: int) -> int:
    """The bytes of amarlc's tables after `episodes` episodes (Q rows used, WoLF-PHC's policies, the index)."""
    t = Tables(algo, width_of(w, algo))
    run_chunk(loop_inputs(w, algo, TrainConfig(episodes=episodes)), t, 0, 0, episodes, True,
              np.zeros((episodes, len(metric_columns(w)))))
    u = int(t.used[0])
    per_row = t.Q.shape[1] * 8 * (3 if algo == "wolf" else 1)
    return u * per_row + t.index.nbytes, u


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mission", action="append")
    ap.add_argument("--algo", action="append", choices=ALGORITHMS)
    ap.add_argument("--mode", action="append", choices=("strict", "none"))
    ap.add_argument("--from", dest="first", type=int, default=2000)
    ap.add_argument("--to", dest="last", type=int, default=50000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--plain-runs", type=int, default=2)
    ap.add_argument("--plain-episodes", type=int, default=300)
    ap.add_argument("--check", type=int, default=3000, help="episodes of the one-seed check (0: none)")
    ap.add_argument("--dense-mb", type=int, default=2500, help="the layout by key only where its tables fit so many MB of address space")
    ap.add_argument("--latency", action="store_true", help="only the pointer chase over arrays of 16 KB to 512 MB")
    args = ap.parse_args()
    import tempfile

    if args.latency:
        print(f"One dependent random read (`chase_ns`, the least of 3), by array size. Start: load {load()}")
        print("| array | " + " | ".join(f"{x >> 10} KB" if x < 1 << 20 else f"{x >> 20} MB" for x in LATENCY_SIZES)
              + " |")
        print("|---|" + "---:|" * len(LATENCY_SIZES))
        print("| ns | " + " | ".join(f"{min(chase_ns(x) for _ in range(3)):.1f}" for x in LATENCY_SIZES) + " |")
        print(f"End: load {load()}")
        return

    missions = {Path(m).parent.name: m for m in args.mission} if args.mission else WORLDS
    algos = args.algo or ALGORITHMS
    modes = args.mode or ("strict", "none")
    print(f"agent-steps per CPU second, marginal over episodes {args.first:,}-{args.last:,} (floor, amarlc's loop "
          f"alone) and {args.plain_episodes} episodes (plain Python IQL); best of {args.repeats} rounds taking turns "
          f"[least-most]. Start: load {load()}", flush=True)
    print("| world | algorithm | masks | floor | amarlc's loop alone | plain loop | floor / plain | loop / plain "
          "| loop / floor | floor: per agent-step | loop: per agent-step | amarlc's tables (chase) | the floor's "
          "layouts (chase) | check: amarlc's values = the floor's | load | check and compile |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|---|---|---:|")
    c0 = time.process_time()
    with tempfile.TemporaryDirectory(prefix="amarlc-floor-") as d:
        tmp = Path(d)
        for name, mission in missions.items():
            masks = compile_masks(mission, tmp)
            free = run.set_up(mission, None, "none").world
            for mode in modes:
                w = run.set_up(mission, masks if mode == "strict" else None, mode).world
                for algo in algos:
                    before = load()
                    ab, used = amarlc_bytes(w, algo, args.last)
                    layouts = []
                    for layout in ("key", "row", "index"):
                        try:
                            Floor(w, algo, TrainConfig(episodes=10), 0, layout, args.dense_mb)
                            layouts.append(layout)
                        except MemoryError:
                            pass
                    t0 = time.process_time()
                    verdict = "; ".join(f"{lay}: {check(w, algo, args.check, lay)}" for lay in layouts) \
                        if args.check else "not checked"
                    compile_s = time.process_time() - t0
                    loop_warm(w, algo)
                    fl = {lay: [] for lay in layouts}
                    lp, pl, sizes = [], [], {}
                    for _ in range(args.repeats):
                        for _ in range(args.plain_runs):
                            pl.append(plain_rate(free, args.plain_episodes))
                        lp.append(loop_rate(w, algo, args.first, args.last))
                        for lay in layouts:
                            f = Floor(w, algo, TrainConfig(episodes=args.last), 0, lay, args.dense_mb,
                                      index_rows=used)
                            f.run(0, args.first)
                            t0 = time.process_time()
                            steps, _ = f.run(args.first, args.last)
                            fl[lay].append(steps / (time.process_time() - t0))
                            sizes[lay] = (f.space, f.biggest, int(f.used[0]))
                            del f
                    lat_a = chase_ns(ab)
                    lat = {lay: chase_ns(sizes[lay][1]) for lay in layouts}
                    best_lay = max(layouts, key=lambda lay: max(fl[lay]))
                    best_f, best_l, best_p = max(fl[best_lay]), max(lp), max(pl)

                    def cell(xs, unit, suffix, digits):
                        return f"{max(xs) / unit:.{digits}f} {suffix} [{min(xs) / unit:.{digits}f}-" \
                               f"{max(xs) / unit:.{digits}f}]"

                    floors = ", ".join(f"{lay}: {max(fl[lay]) / 1e6:.2f} M ({sizes[lay][0]:,} keys, "
                                       f"{sizes[lay][1] / 2**20:.1f} MB, chase {lat[lay]:.1f} ns)" for lay in layouts)
                    print(f"| {name} | {algo} | {mode} | {cell(fl[best_lay], 1e6, 'M', 2)} | {cell(lp, 1e6, 'M', 2)} "
                          f"| {cell(pl, 1e3, 'k', 0)} | {best_f / best_p:.1f}x | {best_l / best_p:.1f}x "
                          f"| {best_l / best_f:.2f} | {1e9 / best_f:.0f} ns | {1e9 / best_l:.0f} ns "
                          f"| {used:,} rows, {ab / 2**20:.1f} MB, chase {lat_a:.1f} ns | {floors} | {verdict} "
                          f"| {before} -> {load()} | {compile_s:.1f} s |", flush=True)
    print(f"End: load {load()}; CPU seconds {time.process_time() - c0:.0f}")


if __name__ == "__main__":
    main()
