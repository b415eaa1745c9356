"""The training loop, compiled with numba: whole episodes run without returning to Python.

Why numba: a tabular learner's step is a handful of table reads and writes, so numpy's
per-call overhead would dominate and vectorising across seeds would tie seeds together; numba
compiles the plain loop (`bench/runner.py` measures it against a plain-Python loop).

Every episode reseeds the generator from (seed, episode), so a run resumed from a checkpoint
draws exactly the numbers the uninterrupted run would have drawn; the generator is the loop's own
copy of numba's (`amarlc.marl.mt`: the same numbers, seeded eight episodes at a time, no call per draw).
Tables grow between episodes: the loop stops early when fewer free rows are left than an episode can need (in the
tables or in their state index), and `episodes.run_chunk` enlarges them.

What the hot path does not do (issue 26): look a state up in a numba dict (the index is an
open-addressing hash table in a 2-D array, `index_slot`: the same rows in the same order), compute
what an agent may do from the masks (where no alarm can change it, `_fixed_tables` does it once per
call, per agent, node and mask state), recompute the team's progress (kept up to date), or call the
learners' rules (they are inlined, the mask a row of the 2-D array: no array views, no reference
counts), evaluate the completion condition when nothing it reads has changed (`_static_condition`), or scan
Team-Q's K^n joint actions where few are allowed (`teamq.joint_list_into`).

`run_episodes` takes the world, the masks, the state keys, the learner and the schedule as the
NamedTuples of `interface.py`; an episode is `_start_episode`, then per time step `_choose`, one
step per acting agent (`_take_action`, `_charge` when it commits an abstract move, whose costs and
risk are incurred then, `_complete_move` when it completes one, `_end_step`), then `_finish_step` (the
completion condition, `mission_complete`, a program of
`amarlc.ir.cond_program`, interpreted when the team's progress changes, or where it counts agents when a
visit, a flag, an agent's location or its damage changed), the next state's allowed actions
(`_allowed_all`) and the learning update (`_learn_team`, or `_next_rows` and `_learn_agents`); `_record` writes
the episode's metrics. Right after the choice, `_prefetch_rows` prefetches the rows of the state the actions
lead to; where the keys are few, `_dense_rows` replaces the index's probe by an array read.
The helpers take plain arrays and numbers; numba inlines them into the loop (`inline="always"`) and
`amarlc.jit.LoopCompiler` makes that free (copy propagation: the inlined code uses the loop's own arrays, no
reference counts).
The any-order check is the masks runtime's own (`amarlc.masks.trail`), compiled here.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from amarlc.ir.cond_program import (
    AT_COUNT_AT,
    AT_COUNT_DAMAGED,
    AT_FLAGS,
    AT_TRUE,
    AT_VISITED,
    OP_AND,
    OP_ATOM,
    OP_NOT,
)
from amarlc.ir.cond_kernels import compare as _compare
from amarlc.ir.cond_kernels import popcount as _popcount
from amarlc.jit import loop_jit
from amarlc.marl import iql, mt, teamq, wolf
from amarlc.marl.interface import IQL, MASK_NONE, MASK_PERMISSIVE, MASK_STRICT, TEAMQ, WOLF
from amarlc.marl.prefetch import prefetch, prefetch1
from amarlc.masks import trail

one_trail = njit(cache=True, inline="always")(trail.one_trail)  # inlined: its array views cost less


@njit(cache=True)
def episode_seed(seed, episode):
    return (seed * 1000003 + episode * 7919 + 12345) % 4294967295


@njit(cache=True, inline="always")
def mission_complete(ops, atoms, visits, collected, node_loc, node, damaged, stack):
    """Evaluate the mission's completion condition (a postfix program) on the current state;
    `stack` has room for its values (allocated once per call of the loop, not once per step)."""
    top = 0
    for p in range(ops.shape[0]):
        op, arg = ops[p, 0], ops[p, 1]
        if op == OP_ATOM:
            kind, a, b, cmp, n = atoms[arg, 0], atoms[arg, 1], atoms[arg, 2], atoms[arg, 3], atoms[arg, 4]
            if kind == AT_VISITED:
                v = visits[a] >= n
            elif kind == AT_FLAGS:
                v = _popcount(collected & a) >= n
            elif kind == AT_COUNT_AT or kind == AT_COUNT_DAMAGED:
                count = 0
                for i in range(node.shape[0]):
                    if (a >> i) & 1:
                        if kind == AT_COUNT_AT:
                            count += (b >> node_loc[i, node[i]]) & 1
                        else:
                            count += damaged[i]
                v = _compare(count, cmp, n)
            else:
                v = kind == AT_TRUE
            stack[top] = v
            top += 1
        elif op == OP_NOT:
            stack[top - 1] = not stack[top - 1]
        else:
            v = op == OP_AND
            for _ in range(arg):
                top -= 1
                if op == OP_AND:
                    v = v and stack[top]
                else:
                    v = v or stack[top]
            stack[top] = v
            top += 1
    return stack[0]


@njit(cache=True)
def _static_condition(atoms, need):
    """Whether the completion condition reads only what the team's progress (`_progress`) records: flags, and
    visits up to what the mission needs (no agent counts), so that its value changes only with the progress."""
    for x in range(atoms.shape[0]):
        kind = atoms[x, 0]
        if kind == AT_COUNT_AT or kind == AT_COUNT_DAMAGED:
            return False
        if kind == AT_VISITED and atoms[x, 4] > need[atoms[x, 1]]:
            return False
    return True


@njit(cache=True)
def can_finish(i, j, remaining, route_source, route_target, n_locations):
    """Whether, after crossing route j, agent i can still make every crossing its budgets leave
    (in some order): the remaining crossings form one trail from j's target."""
    remaining[i, j] -= 1
    ok = one_trail(route_source[i], route_target[i], remaining[i], route_target[i, j], n_locations)
    remaining[i, j] += 1
    return ok


@njit(cache=True, inline="always")
def gate_choice(i, u, k, gate, mask_mode, allowed_tab, comp_of, col_of, mstate, remaining, live, route_source,
                route_target, n_locations, veto):
    """The first of action k's gates (the abstract moves of which the mask must allow one) that the mask allows
    and no alarm forbids: its position in gate[i, u, k] (the move the action commits), -1 when none is."""
    for g in range(gate.shape[3]):
        j = gate[i, u, k, g]
        if j < 0:
            break
        if veto[i, j]:
            continue
        if mask_mode == MASK_NONE:
            return g
        if mask_mode == MASK_STRICT:
            c = comp_of[i]
            if allowed_tab[c, mstate[c], col_of[i], j]:
                return g
        elif remaining[i, j] > 0:
            if mask_mode == MASK_PERMISSIVE or not live[i] \
                    or can_finish(i, j, remaining, route_source, route_target, n_locations):
                return g
    return -1


@njit(cache=True, inline="always")
def allowed_actions(i, u, succ, gate, mask_mode, allowed_tab, comp_of, col_of, mstate, remaining, live, route_source,
             route_target, must_move, n_locations, veto, out):
    """Actions agent i may take at node u: possible in the world, and through a move its mask allows
    and no alarm forbids (`veto`, the backup constraints of adaptive runs).

    Any-order masks also require that the agent can still make all its remaining crossings.
    Where the domain says agents must move, staying is possible only when nothing else is.
    `out` receives the actions (int8, 1 = allowed).
    """
    K = succ.shape[2]
    for k in range(K):
        out[k] = 0
        if succ[i, u, k] < 0:
            continue
        if gate[i, u, k, 0] < 0:
            out[k] = 1
            continue
        if gate_choice(i, u, k, gate, mask_mode, allowed_tab, comp_of, col_of, mstate, remaining, live, route_source,
                       route_target, n_locations, veto) >= 0:
            out[k] = 1
    out[0] = 1  # stay (or continue) is always possible ...
    if must_move:
        for k in range(1, K):
            if out[k]:
                out[0] = 0  # ... but not where the domain makes agents move and a move is allowed
                break


@njit(cache=True, inline="always")
def _raise(a, e, raised, veto, veto_of):
    """Raise alarm a (once): from now on the moves it forbids are forbidden. True when it is new."""
    if a < 0 or raised[a] >= 0:
        return False
    raised[a] = e
    for x in range(veto.shape[0]):
        for y in range(veto.shape[1]):
            veto[x, y] |= veto_of[a, x, y]
    return True


@njit(cache=True, inline="always")
def _mask_key(i, mask_mode, comp_of, mstate, remaining, bstride):
    if mask_mode == MASK_STRICT:
        return mstate[comp_of[i]]
    if mask_mode != MASK_NONE:
        key = 0
        for j in range(remaining.shape[1]):
            if bstride[i, j] > 0:
                key += remaining[i, j] * bstride[i, j]
        return key
    return 0


@njit(cache=True, inline="always")
def _progress(visits, need, vstride, collected, fstride):
    p = 0
    for l in range(visits.shape[0]):
        if need[l] > 0:
            p += min(visits[l], need[l]) * vstride[l]
    return p + collected * fstride


@njit(cache=True, inline="always")
def index_slot(index, key):
    """Where state key `key` is in the state index, or the empty slot where it goes: `index` is an open-addressing
    hash table (a power-of-two number of slots, each a key, -1 where empty, and its table row side by side: one
    cache line per lookup), probed linearly from the key's high bits times a Fibonacci constant (against a numba
    dict's hashing and locking)."""
    mask = index.shape[0] - 1
    h = ((key * -7046029254386353131) >> 32) & mask  # 0x9E3779B97F4A7C15 as a signed 64-bit number
    while index[h, 0] != key and index[h, 0] != -1:
        h = (h + 1) & mask
    return h


@njit(cache=True, inline="always")
def _row(index, dense, used, key, create, algo, pi, avg, allowed, ai):
    """The table row of a state key; a new row when `create` (else -1 for a state never met). `used`: rows used,
    then keys in the index; WoLF-PHC's policies start uniform over allowed[ai]. Where the keys are few enough
    (`_dense_rows`), `dense` holds every key's row (-1: none) and is read instead of the index (no probing, and a
    quarter of its bytes: fewer misses); a new row goes into both."""
    if dense.shape[0] > 1:
        r = dense[key]
        if r >= 0 or not create:
            return r
        h = index_slot(index, key)
        dense[key] = used[0]
    else:
        h = index_slot(index, key)
        if index[h, 0] == key:
            return index[h, 1]
        if not create:
            return -1
    row = used[0]
    used[0] += 1
    used[1] += 1
    index[h, 0] = key
    index[h, 1] = row
    if algo == WOLF:
        wolf.init_row_at(pi, avg, row, allowed, ai)
    return row


@njit(cache=True, inline="always")
def _team_row(node, active, prog, N, M, mask_mode, comp_of, mstate, remaining, bstride, index, dense, used, create,
              algo, pi, avg, allowed):
    """Team-Q: the row of the team's state (its progress, then per agent its node, + N once it can no longer
    act, and its mask state)."""
    key = prog
    for i in range(node.shape[0]):
        digit = node[i] if active[i] else node[i] + N
        key = (key * (2 * N) + digit) * M + _mask_key(i, mask_mode, comp_of, mstate, remaining, bstride)
    return _row(index, dense, used, key, create, algo, pi, avg, allowed, 0)


@njit(cache=True, inline="always")
def _agent_row(i, node, prog, P, M, mask_mode, comp_of, mstate, remaining, bstride, index, dense, used, create, algo,
               pi, avg, allowed):
    """IQL, WoLF-PHC: the row of agent i's state (its node, the team's progress, its mask state, itself)."""
    key = ((node[i] * P + prog) * M + _mask_key(i, mask_mode, comp_of, mstate, remaining, bstride)) * node.shape[0] + i
    return _row(index, dense, used, key, create, algo, pi, avg, allowed, i)


@njit(cache=True, inline="always")
def _peek(index, dense, key):
    """The row of a state key, -1 for none (`_row` without creating one)."""
    if dense.shape[0] > 1:
        return dense[key]
    h = index_slot(index, key)
    return index[h, 1] if index[h, 0] == key else -1


@njit(cache=True, inline="always")
def _prefetch_rows(algo, node, acts, active, succ, prog, N, P, M, mask_mode, comp_of, mstate, remaining, bstride,
                   index, dense, Q, pi):
    """Right after the actions are chosen: the rows of the state they lead to, as far as it is known now (each
    agent at its action's node, the progress and the masks as they are), looked up and their lines prefetched, so
    that these misses overlap the step's work (`amarlc.marl.prefetch`); a guess that turns out wrong (the
    progress or the masks changed, a passage's other gate) costs a cache line, and changes no value."""
    if algo == TEAMQ:
        key = prog
        for i in range(node.shape[0]):
            digit = succ[i, node[i], acts[i]] if active[i] else node[i] + N
            key = (key * (2 * N) + digit) * M + _mask_key(i, mask_mode, comp_of, mstate, remaining, bstride)
        r = _peek(index, dense, key)
        if r >= 0:  # a joint row spans several lines
            for c in range(0, Q.shape[1], 8):
                prefetch(Q, r, c)
            prefetch(Q, r, Q.shape[1] - 1)
    else:
        for i in range(node.shape[0]):
            if not active[i]:
                continue
            v = succ[i, node[i], acts[i]]
            m = _mask_key(i, mask_mode, comp_of, mstate, remaining, bstride)
            key = ((v * P + prog) * M + m) * node.shape[0] + i
            r = _peek(index, dense, key)
            if r >= 0:
                prefetch(Q, r, 0)
                if algo == WOLF:
                    prefetch(pi, r, 0)


DENSE_KEYS = 1 << 17  # a dense key -> row array of at most so many keys is always built (`_dense_rows`)


@njit(cache=True, inline="always")
def _prefetch_next(node, active, allowed, succ, prog, P, M, mask_mode, comp_of, mstate, remaining, bstride, dense):
    """IQL, WoLF-PHC with a dense key -> row array, once a step's state is known: the array's entries for every move
    each agent may make from it (its progress and masks as they are), prefetched a step before `_prefetch_rows`
    reads the one chosen, so that its read hits and the row's own prefetch starts at once (hints: no value
    changes)."""
    n = node.shape[0]
    for i in range(n):
        if not active[i]:
            continue
        u = node[i]
        base = prog * M + _mask_key(i, mask_mode, comp_of, mstate, remaining, bstride)
        for k in range(allowed.shape[1]):
            if allowed[i, k]:
                v = succ[i, u, k]
                if v >= 0:
                    prefetch1(dense, ((v * P) * M + base) * n + i)


@njit(cache=True)
def _dense_rows(algo, n, N, P, M, index, steps):
    """Every key's row in an array indexed by the key (-1: no row), when the learners' keys (`episodes.state_keys`)
    number at most four times the index's slots, so that it takes no more memory than the index (an int32 a key
    against two int64 a slot), or at most DENSE_KEYS (512 KB: the processor's second-level cache holds it as it
    holds the index, and a read is one load where a probe hashes and compares), and the call can take `steps`
    agent-steps, enough to pay for building it (at least a quarter of the keys); else a placeholder of length 1
    (the loop then probes the index). Built once per call of the loop, from the index."""
    space = P * (2 * N * M) ** n if algo == TEAMQ else N * P * M * n
    if (space > 4 * index.shape[0] and space > DENSE_KEYS) or space < 2 or 4 * steps < space:
        return np.full(1, -1, np.int32)
    dense = np.full(space, -1, np.int32)
    for h in range(index.shape[0]):
        if index[h, 0] >= 0:
            dense[index[h, 0]] = index[h, 1]
    return dense


@njit(cache=True, inline="always")
def _start_episode(e, start, battery, node, active, damaged, depleted, left, pending, comp_initial, mstate, budget,
                   remaining, visits, last, totals, seen, raised, veto, veto_of):
    """Every agent at its start, active, with a full battery; the masks at their start; nothing counted yet;
    the alarms raised by what every agent sees where it starts (returns whether one was)."""
    for i in range(start.shape[0]):
        node[i] = start[i]
        active[i] = True
        damaged[i] = 0
        depleted[i] = 0
        left[i] = battery
        pending[i] = 0
    for c in range(mstate.shape[0]):
        mstate[c] = comp_initial[c]
    for x in range(remaining.shape[0]):  # loops, not slice assignments: no views
        for y in range(remaining.shape[1]):
            remaining[x, y] = budget[x, y]
    for l in range(visits.shape[0]):
        visits[l] = 0
        last[l] = 0
    for q in range(totals.shape[0]):
        totals[q] = 0.0
    alarmed = False
    for i in range(start.shape[0]):
        alarmed |= _raise(seen[i, node[i]], e, raised, veto, veto_of)
    return alarmed


@njit(cache=True, inline="always")
def _allowed_all(node, active, succ, gate, mask_mode, allowed_tab, comp_of, col_of, mstate, remaining, live,
                 route_source, route_target, must_move, n_locations, veto, out, fixed, fixed_allowed):
    """Every agent's allowed actions (`allowed_actions`); an agent that can no longer act only stays. With
    `fixed` they are read from `fixed_allowed` (`_fixed_tables`)."""
    for i in range(node.shape[0]):
        if not active[i]:
            for k in range(out.shape[1]):
                out[i, k] = 1 if k == 0 else 0
        elif fixed:
            m = mstate[comp_of[i]] if mask_mode == MASK_STRICT else 0
            u = node[i]  # read once (the stores into `out` could, for all the compiler knows, change node)
            for k in range(out.shape[1]):
                out[i, k] = fixed_allowed[i, u, m, k]
        else:
            allowed_actions(i, node[i], succ, gate, mask_mode, allowed_tab, comp_of, col_of, mstate, remaining, live,
                            route_source, route_target, must_move, n_locations, veto, out[i])


@njit(cache=True)
def _fixed_tables(succ, gate, mask_mode, allowed_tab, comp_of, col_of, remaining, live, route_source, route_target,
                  must_move, n_locations, veto):
    """Where what an agent may do depends on its node and its mask state alone (no masks, or strict ones, and no
    alarm that could forbid a move): per agent, node and mask state, its allowed actions and, per action, the
    gate its move goes through (`gate_choice`), computed once per call of the loop rather than once per step."""
    n, N, K = succ.shape[0], succ.shape[1], succ.shape[2]
    S = allowed_tab.shape[1] if mask_mode == MASK_STRICT else 1
    fixed_allowed = np.zeros((n, N, S, K), np.int8)
    fixed_gate = np.zeros((n, N, S, K), np.int64)
    mstate = np.zeros(max(1, allowed_tab.shape[0]), np.int64)
    for i in range(n):
        for m in range(S):
            mstate[comp_of[i]] = m
            for u in range(N):
                allowed_actions(i, u, succ, gate, mask_mode, allowed_tab, comp_of, col_of, mstate, remaining, live,
                                route_source, route_target, must_move, n_locations, veto, fixed_allowed[i, u, m])
                for k in range(K):
                    if succ[i, u, k] >= 0 and gate[i, u, k, 0] >= 0:
                        fixed_gate[i, u, m, k] = gate_choice(i, u, k, gate, mask_mode, allowed_tab, comp_of, col_of,
                                                             mstate, remaining, live, route_source, route_target,
                                                             n_locations, veto)
    return fixed_allowed, fixed_gate


@njit(cache=True, inline="always")
def _rows(algo, node, active, prog, N, P, M, mask_mode, comp_of, mstate, remaining, bstride, index, dense, used, create,
          pi, avg, allowed, rows):
    """The learners' rows of the current state (Team-Q: the team's; else each agent's), created when `create`."""
    if algo == TEAMQ:
        rows[0] = _team_row(node, active, prog, N, M, mask_mode, comp_of, mstate, remaining, bstride, index, dense,
                            used, create, algo, pi, avg, allowed)
    else:
        for i in range(node.shape[0]):
            rows[i] = _agent_row(i, node, prog, P, M, mask_mode, comp_of, mstate, remaining, bstride, index, dense,
                                 used, create, algo, pi, avg, allowed)


@njit(cache=True, inline="always")
def _choose(algo, Q, pi, rows, allowed, active, acts, acted, reward, eps, exploit_copied, copied, learn, K, joint,
            jn, rng):
    """Every agent's action (Team-Q: the joint action; `joint`, `jn`: its allowed joint actions, `teamq.choose_list`);
    `acted`: who acts in this step; rewards reset."""
    if algo == TEAMQ:
        ja = teamq.choose_list(Q, rows[0], allowed, 0.0 if exploit_copied and 0 <= rows[0] < copied else eps, K,
                               joint, jn, rng)
        for i in range(acts.shape[0]):
            acts[i] = ja % K
            ja //= K
    for i in range(acts.shape[0]):
        acted[i] = active[i]
        reward[i] = 0.0
        if not active[i]:
            acts[i] = 0
        elif algo == IQL:
            eps_i = 0.0 if exploit_copied and 0 <= rows[i] < copied else eps
            acts[i] = iql.choose_at(Q, rows[i], allowed, i, eps_i, rng) if learn else \
                iql.greedy_at(Q, rows[i], allowed, i, rng)
        elif algo == WOLF:
            eps_i = 0.0 if exploit_copied and 0 <= rows[i] < copied else eps
            acts[i] = wolf.choose_at(pi, rows[i], allowed, i, eps_i, rng) if learn else \
                iql.greedy_at(pi, rows[i], allowed, i, rng)


@njit(cache=True, inline="always")
def _take_action(i, u, k, j, g, node, succ, battery, idle_battery, battery_weight, left, reward, pending,
                 route_damage, mask_mode, comp_of, col_of, mstate, nxt, remaining, rng):
    """Agent i, at node u, takes action k, committing abstract move j (0: none; the g-th of its gates): the
    battery it uses (returned), the move (damage drawn, to show on arrival; the masks advance), and it moves
    (to the node of its g-th gate)."""
    v = succ[i, u, k]
    used_now = idle_battery if v == u and k == 0 else battery[i, u, k]
    left[i] -= used_now
    reward[i] -= battery_weight * used_now
    if j > 0:
        o = 1 if mt.random(rng) < route_damage[i, j] else 0
        pending[i] = o
        if mask_mode == MASK_STRICT:
            c = comp_of[i]
            s2 = nxt[c, mstate[c], col_of[i], j, o]
            if s2 >= 0:
                mstate[c] = s2
        elif mask_mode != MASK_NONE:
            remaining[i, j] -= 1
    node[i] = v + g
    return used_now


@njit(cache=True, inline="always")
def _over(totals, visits, bound_quantity, bound_location, bound_value, bound_strict, violated, changed):
    """Whether a bound is broken now (or was already). The loop checks after every change of what bounds read,
    so where none was broken at the last check only the bounds on what changed since can be: `changed` -1 the
    totals, l >= 0 location l's visits, -2 everything (the episode's first check)."""
    if violated:
        return violated
    for b in range(bound_value.shape[0]):
        q = bound_quantity[b]
        if changed != -2 and (q >= 0) != (changed == -1):
            continue
        if q < 0 and changed >= 0 and bound_location[b] != changed:
            continue
        x = visits[bound_location[b]] if q < 0 else totals[q]
        if x > bound_value[b] + 1e-9 or (bound_strict[b] == 1 and x >= bound_value[b] - 1e-9):
            violated = 1
    return violated


@njit(cache=True, inline="always")
def _charge(i, j, route_quantity, totals, visits, bound_quantity, bound_location, bound_value, bound_strict,
            violated, changed):
    """Agent i commits abstract move j: its costs and risk are incurred now (a passage's attributes on entering
    it, the refinement rule of docs/masks.md), and the bounds are checked (`_over`; `changed`: -2 for the
    episode's first check, else -1)."""
    for q in range(totals.shape[0]):
        totals[q] += route_quantity[i, j, q]
    return _over(totals, visits, bound_quantity, bound_location, bound_value, bound_strict, violated, changed)


@njit(cache=True, inline="always")
def _complete_move(i, j, t, e, v, route_target, visits, need, last, totals, pending, damaged, active, reward,
                   damage_penalty, crossed, seen, raised, veto, veto_of, bound_quantity, bound_location, bound_value,
                   bound_strict, violated, first):
    """Agent i completes abstract move j at time step t, arriving at node v: the visit (and its reward), damage,
    the alarms its crossing and its arrival raise, the bounds (its costs and risk were charged when it was
    committed). Returns whether a bound is broken and whether an alarm was raised."""
    l = route_target[i, j]
    before = visits[l]
    visits[l] += 1
    if need[l] > 0 and before < need[l]:
        reward[i] += (t + 1 - last[l]) / (before + 1.0)
    last[l] = t + 1
    if pending[i] == 1:
        damaged[i] = 1
        active[i] = False
        reward[i] -= damage_penalty
    pending[i] = 0
    alarmed = _raise(crossed[i, j], e, raised, veto, veto_of)  # what the crossing showed
    alarmed |= _raise(seen[i, v], e, raised, veto, veto_of)  # and what it sees on arriving
    violated = _over(totals, visits, bound_quantity, bound_location, bound_value, bound_strict, violated,
                     -2 if first else l)
    return violated, alarmed


@njit(cache=True, inline="always")
def _end_step(i, v, node_flags, collected, reward, flag_reward, left, used_now, depleted, active):
    """The end of agent i's step at node v: the flags it picks up there (returns the flags collected), and
    whether its battery ran out."""
    fresh = node_flags[i, v] & ~collected
    if fresh:
        collected |= fresh
        reward[i] += flag_reward * _popcount(fresh)
    if left[i] <= 1e-9 and used_now > 0:
        left[i] = 0.0
        depleted[i] = 1
        active[i] = False
    return collected


@njit(cache=True, inline="always")
def _finish_step(complete, acted, active, reward, complete_reward, total_reward):
    """After every agent stepped, the mission complete or not: its completion reward to every agent that acted,
    whether the episode is finished (complete, or no agent can act), and the episode's reward."""
    if complete:
        for i in range(acted.shape[0]):
            if acted[i]:
                reward[i] += complete_reward
    any_active = False
    for i in range(active.shape[0]):
        any_active = any_active or active[i]
    for i in range(reward.shape[0]):
        total_reward += reward[i]
    return complete, complete or not any_active, total_reward


@njit(cache=True, inline="always")
def _learn_team(learn, finished, Q, pi, avg, rows, rows2, acts, reward, allowed2, node, active, prog, N, M, mask_mode,
                comp_of, mstate, remaining, bstride, index, dense, used, alpha, gamma, K, joint, jn):
    """Team-Q's learning update after a step: the row of the team's new state (created when first met, unless
    the episode is over), one joint update (which lists the new state's joint actions), and the new row becomes
    the current one."""
    rows2[0] = _team_row(node, active, prog, N, M, mask_mode, comp_of, mstate, remaining, bstride, index, dense,
                         used, learn and not finished, TEAMQ, pi, avg, allowed2)
    if learn:
        a = 0
        scale = 1
        for i in range(acts.shape[0]):
            a += acts[i] * scale
            scale *= K
        teamq.update_list(Q, rows[0], a, _sum(reward), rows2[0], allowed2, finished, alpha, gamma, K, joint, jn)
    else:
        jn[1] = 0
    rows[0] = rows2[0]


@njit(cache=True, inline="always")
def _next_rows(algo, learn, finished, rows2, acted, active, node, prog, P, M, mask_mode, comp_of, mstate, remaining,
               bstride, index, dense, used, pi, avg, allowed2):
    """IQL, WoLF-PHC: per agent that acted, the row of its new state (created when first met; none when it can no
    longer act: its update is terminal). Every agent's row is looked up before any update (`_learn_agents`;
    agents' rows are their own, so the order changes nothing): the lookups, and then the reads of the rows they
    find, miss the cache side by side instead of one after another."""
    for i in range(node.shape[0]):
        if not acted[i]:
            continue
        if not (finished or not active[i]):
            rows2[i] = _agent_row(i, node, prog, P, M, mask_mode, comp_of, mstate, remaining, bstride, index, dense,
                                  used, learn, algo, pi, avg, allowed2)
        else:
            rows2[i] = -1


@njit(cache=True, inline="always")
def _learn_agents(algo, learn, finished, Q, pi, avg, count, rows, rows2, acts, acted, active, reward, allowed,
                  allowed2, alpha, gamma, policy_steps):
    """IQL's and WoLF-PHC's learning update after a step (the new rows found by `_next_rows`): per agent that acted,
    its rule, and the new row becomes current (`policy_steps`: WoLF-PHC's, `wolf.step_table`)."""
    for i in range(acts.shape[0]):
        if not acted[i]:
            continue
        done_i = finished or not active[i]
        if learn:
            if algo == IQL:
                iql.update_at(Q, rows[i], acts[i], reward[i], rows2[i], allowed2, i, done_i, alpha, gamma)
            else:
                wolf.update_at(Q, pi, avg, count, rows[i], acts[i], reward[i], rows2[i], allowed2, allowed, i, done_i,
                               alpha, gamma, policy_steps)
        rows[i] = rows2[i]


@njit(cache=True, inline="always")
def _sum(a):
    """a.sum() of a 1-D array, the same sequential sum from zero (numba's `sum` is a call that counts a reference to
    the array: Team-Q's team reward, summed every step, spent a tenth of its loop on them)."""
    total = 0  # numba's zero: 0.0 for a float array
    for x in range(a.shape[0]):
        total += a[x]
    return total


@njit(cache=True, inline="always")
def _record(metrics, r, steps, t, left, totals, risk_q, collected, visits, need, complete, violated, depleted,
            damaged, total_reward):
    """Episode r's row of metrics (interface.METRICS, then each agent's battery)."""
    goals = _popcount(collected)
    for l in range(need.shape[0]):
        if need[l] > 0 and visits[l] >= need[l]:
            goals += 1
    metrics[r, 0] = steps
    metrics[r, 1] = t
    metrics[r, 2] = _sum(left)
    metrics[r, 3] = totals[risk_q] if risk_q >= 0 else 0.0
    metrics[r, 4] = goals
    metrics[r, 5] = 1.0 if complete else 0.0
    metrics[r, 6] = violated
    metrics[r, 7] = _sum(depleted)
    metrics[r, 8] = _sum(damaged)
    metrics[r, 9] = total_reward
    for i in range(left.shape[0]):
        metrics[r, 10 + i] = left[i]


@loop_jit
def run_episodes(world, masks, keys, learner, schedule, watch, seed, e0, e1, metrics, trace):
    """Run episodes e0..e1-1 of seed `seed` (interface.WorldArrays, MaskArrays, Keys, Learner, Schedule,
    Watch); returns the first episode not run (e1 unless the tables must grow, or an alarm stops the run).
    `metrics` receives a row per episode (interface.METRICS, then each agent's battery); `trace`, when
    it has more than one row, receives episode e0's nodes step by step.
    """
    # the arrays come out of their tuples once, here (each read of an array out of a tuple counts a reference)
    w = world
    start, node_loc, node_flags, succ, battery = w.start, w.node_loc, w.node_flags, w.succ, w.battery
    commit, arrive, gate, need, cond_ops, atoms = w.commit, w.arrive, w.gate, w.need, w.cond_ops, w.atoms
    route_source, route_target, route_quantity, route_damage = \
        w.route_source, w.route_target, w.route_quantity, w.route_damage
    bound_quantity, bound_location, bound_value, bound_strict = \
        w.bound_quantity, w.bound_location, w.bound_value, w.bound_strict
    risk_q, must_move = w.risk_q, w.must_move
    mask_mode, comp_of, col_of, comp_initial = masks.mode, masks.comp_of, masks.col_of, masks.comp_initial
    allowed_tab, nxt, budget, live = masks.allowed, masks.nxt, masks.budget, masks.live
    N, P, M, vstride, fstride, bstride = keys.N, keys.P, keys.M, keys.vstride, keys.fstride, keys.bstride
    algo, Q, pi, avg, count = learner.algo, learner.Q, learner.pi, learner.avg, learner.count
    index, used, learn, copied = learner.index, learner.used, learner.learn, learner.copied
    seen, crossed, veto_of, veto, raised, stop_on_alarm = \
        watch.seen, watch.crossed, watch.veto_of, watch.veto, watch.raised, watch.stop
    s = schedule
    exploit_copied = s.reuse_exploit > 0.5
    n, K, L = start.shape[0], succ.shape[2], need.shape[0]
    margin = n * (s.max_steps + 2) + 2
    # the episode's state, allocated once per call
    node, damaged, depleted, pending = np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n, np.int64), \
        np.zeros(n, np.int64)
    active, acted, left, reward = np.zeros(n, np.bool_), np.zeros(n, np.bool_), np.zeros(n), np.zeros(n)
    rows, rows2, acts = np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n, np.int64)
    mstate, remaining = np.zeros(comp_initial.shape[0], np.int64), np.zeros(budget.shape, np.int64)
    visits, last, totals = np.zeros(L, np.int64), np.zeros(L, np.int64), np.zeros(route_quantity.shape[2])
    allowed, allowed2 = np.zeros((n, K), np.int8), np.zeros((n, K), np.int8)
    # the next state's allowed actions: IQL's and Team-Q's updates read only those, so they go straight into
    # `allowed`, which the next choice reads; WoLF-PHC's policy step also reads the current state's (no copy else)
    allowed_next = allowed2 if algo == WOLF else allowed
    stack = np.zeros(cond_ops.shape[0] + 1, np.bool_)
    joint, jn = np.zeros(K ** n if algo == TEAMQ else 1, np.int64), np.zeros(2, np.int64)  # Team-Q: joint actions
    fixed = (mask_mode == MASK_NONE or mask_mode == MASK_STRICT) and not veto.any() and not veto_of.any()
    fixed_allowed, fixed_gate = _fixed_tables(succ, gate, mask_mode, allowed_tab, comp_of, col_of, budget, live,
                                              route_source, route_target, must_move, L, veto) if fixed else \
        (np.zeros((1, 1, 1, 1), np.int8), np.zeros((1, 1, 1, 1), np.int64))
    cond_static = _static_condition(atoms, need)
    dense = _dense_rows(algo, n, N, P, M, index, (e1 - e0) * n * s.max_steps)
    # prefetched: IQL's and WoLF-PHC's tables of 512 KB and more, Team-Q's of 8 MB and more (its rows of 3 to 4
    # lines cost more to prefetch, and below that the machine's own caching did better: bench/runner.py)
    prefetching = Q.shape[0] * Q.shape[1] >= 1 << 16 if algo != TEAMQ else used[0] * Q.shape[1] >= 1 << 20
    prefetch_next = prefetching and algo != TEAMQ and dense.shape[0] > 1 and dense.shape[0] >= 1 << 16
    block, seeds, rng = np.zeros((mt.BLOCK, mt.N), np.uint32), np.zeros(mt.BLOCK, np.int64), \
        np.zeros(mt.STATE, np.uint32)
    wolf_steps = wolf.step_table(s.delta_win, s.delta_lose, K)  # WoLF-PHC's policy steps delta / (|M(s)| - 1)
    for e in range(e0, e1):
        if learn and (used[0] + margin > Q.shape[0] or 2 * (used[1] + margin) > index.shape[0]):
            return e  # the tables or the index must grow first
        slot = (e - e0) % mt.BLOCK  # the generator as np.random.seed(episode_seed(seed, e)) leaves it (`mt`)
        if slot == 0:
            for x in range(mt.BLOCK):
                seeds[x] = episode_seed(seed, e + x)
            mt.seed_block(block, seeds, min(mt.BLOCK, e1 - e))
        mt.start(rng, block, slot)
        frac = e / max(1.0, s.epsilon_fraction * s.episodes)
        eps = s.epsilon_end + (s.epsilon_start - s.epsilon_end) * max(0.0, 1.0 - frac) if learn else 0.0
        alpha = max(s.alpha_min, s.alpha * s.alpha_decay ** e)
        alarmed = _start_episode(e, start, s.battery, node, active, damaged, depleted, left, pending, comp_initial,
                                 mstate, budget, remaining, visits, last, totals, seen, raised, veto, veto_of)
        collected = 0  # as in the model: a flag is collected on entering its cell or location, not at the start
        violated, complete, steps, total_reward, t = 0, False, 0, 0.0, 0
        tracing = e == e0 and trace.shape[0] > 1
        if tracing:
            trace[:, :] = -1
            trace[0, :] = node
        prog = _progress(visits, need, vstride, collected, fstride)
        _allowed_all(node, active, succ, gate, mask_mode, allowed_tab, comp_of, col_of, mstate, remaining, live,
                     route_source, route_target, must_move, L, veto, allowed, fixed, fixed_allowed)
        _rows(algo, node, active, prog, N, P, M, mask_mode, comp_of, mstate, remaining, bstride, index, dense, used,
              learn, pi, avg, allowed, rows)
        jn[1] = 0  # the joint actions are listed when first needed
        cond_prog, cond_value, cond_dirty = -1, False, True  # dirty: something the condition reads has changed
        checked = False  # whether the bounds were checked in this episode (`_over`)
        while t < s.max_steps:
            _choose(algo, Q, pi, rows, allowed, active, acts, acted, reward, eps, exploit_copied, copied, learn, K,
                    joint, jn, rng)
            if prefetching:
                _prefetch_rows(algo, node, acts, active, succ, prog, N, P, M, mask_mode, comp_of, mstate, remaining,
                               bstride, index, dense, Q, pi)
            for i in range(n):  # every acting agent steps, in index order
                if not acted[i]:
                    continue
                steps += 1
                u, k = node[i], acts[i]
                j, g = commit[i, u, k], 0
                if gate.shape[3] > 1 and gate[i, u, k, 1] >= 0:  # several moves through one passage: the first allowed
                    if fixed:
                        g = fixed_gate[i, u, mstate[comp_of[i]] if mask_mode == MASK_STRICT else 0, k]
                    else:
                        g = gate_choice(i, u, k, gate, mask_mode, allowed_tab, comp_of, col_of, mstate, remaining,
                                        live, route_source, route_target, L, veto)
                    j = gate[i, u, k, g]
                loc_before = node_loc[i, u]
                used_now = _take_action(i, u, k, j, g, node, succ, battery, s.idle_battery, s.battery_weight, left,
                                        reward, pending, route_damage, mask_mode, comp_of, col_of, mstate, nxt,
                                        remaining, rng)
                if j > 0:
                    violated = _charge(i, j, route_quantity, totals, visits, bound_quantity, bound_location,
                                       bound_value, bound_strict, violated, -1 if checked else -2)
                    checked = True
                a = arrive[i, u, k]
                if a > 0:
                    violated, seen_now = _complete_move(i, a, t, e, node[i], route_target, visits, need, last, totals,
                                                        pending, damaged, active, reward, s.damage_penalty, crossed,
                                                        seen, raised, veto, veto_of, bound_quantity, bound_location,
                                                        bound_value, bound_strict, violated, not checked)
                    checked = True
                    cond_dirty = True  # visits, maybe damage
                    alarmed |= seen_now
                    l = route_target[i, a]
                    if need[l] > 0 and visits[l] <= need[l]:  # a visit that counts: progress (`_progress`)
                        prog += vstride[l]
                before = collected
                collected = _end_step(i, node[i], node_flags, collected, reward, s.flag_reward, left, used_now,
                                      depleted, active)
                prog += (collected - before) * fstride  # the flags it picked up (bits collected had not)
                if collected != before or node_loc[i, node[i]] != loc_before:
                    cond_dirty = True
            t += 1
            if tracing and t < trace.shape[0]:
                trace[t, :] = node
            if prog != cond_prog if cond_static else cond_dirty:  # else nothing the condition reads has changed
                cond_value = mission_complete(cond_ops, atoms, visits, collected, node_loc, node, damaged, stack)
                cond_prog, cond_dirty = prog, False
            complete, finished, total_reward = _finish_step(cond_value, acted, active, reward, s.complete_reward,
                                                            total_reward)
            # the next state (its progress kept up to date above): what each agent may do there, and what was learned
            _allowed_all(node, active, succ, gate, mask_mode, allowed_tab, comp_of, col_of, mstate, remaining, live,
                         route_source, route_target, must_move, L, veto, allowed_next, fixed, fixed_allowed)
            if algo == TEAMQ:
                _learn_team(learn, finished, Q, pi, avg, rows, rows2, acts, reward, allowed_next, node, active, prog, N,
                            M, mask_mode, comp_of, mstate, remaining, bstride, index, dense, used, alpha, s.gamma, K,
                            joint, jn)
            else:
                _next_rows(algo, learn, finished, rows2, acted, active, node, prog, P, M, mask_mode, comp_of, mstate,
                           remaining, bstride, index, dense, used, pi, avg, allowed_next)
                _learn_agents(algo, learn, finished, Q, pi, avg, count, rows, rows2, acts, acted, active, reward,
                              allowed, allowed_next, alpha, s.gamma, wolf_steps)
            if algo == WOLF:
                for i in range(n):
                    for k in range(K):
                        allowed[i, k] = allowed2[i, k]
            if finished:
                break
            if prefetch_next:
                _prefetch_next(node, active, allowed, succ, prog, P, M, mask_mode, comp_of, mstate, remaining,
                               bstride, dense)
        _record(metrics, e - e0, steps, t, left, totals, risk_q, collected, visits, need, complete, violated, depleted,
                damaged, total_reward)
        if alarmed and stop_on_alarm:
            return e + 1
    return e1


@njit(cache=True)
def index_find(index, key):
    """The row of `key` in the state index (-1: none), for Python (`episodes.StateIndex`)."""
    h = index_slot(index, key)
    return index[h, 1] if index[h, 0] == key else -1


@njit(cache=True)
def index_put(index, key, row):
    """Set the row of `key`; returns whether the key is new (the caller keeps the index at most half full)."""
    h = index_slot(index, key)
    new = index[h, 0] != key
    index[h, 0] = key
    index[h, 1] = row
    return new


@njit(cache=True)
def index_fill(index, key_array, row_array):
    """Put every (key, row) into an empty index (one at least twice as wide as there are keys)."""
    for x in range(key_array.shape[0]):
        h = index_slot(index, key_array[x])
        index[h, 0] = key_array[x]
        index[h, 1] = row_array[x]
