"""The search engine's loops, compiled with numba: A* over the mission's product graph, and exhaustive
exploration with a state budget.

The graph is the *canonical* form of the mission (see amarlc.search): agent 0 makes all its moves,
hands over to agent 1, and so on; a frozen agent keeps only the class of its last location (which
location sets of the requirements it is in). A state is a vector of small integers packed into one
uint64 key: [current agent, its location, the frozen agents' classes, visit counters, flags, visit
bits, finished]. Conditions (the mission's `done` condition, a requirement's target) arrive as
programs of `amarlc.ir.cond_program` over that vector (the runner's loop reads the same codes).

Why numba: a state's successors are a dozen table reads, so Python's per-operation overhead would
dominate; the tables are plain arrays, compiled once (cache=True) for every mission. The loops inline
their helpers (`amarlc.jit.loop_jit`: with copy propagation, so that inlining costs nothing).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from amarlc.ir.cond_program import (
    AT_BIT,
    AT_COUNT_AT,
    AT_DONE,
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
from amarlc.search.space import BUDGET, EXHAUSTED, FOUND, MOVE_DONE, MOVE_HANDOVER, MOVE_START

EMPTY = np.uint64(0xFFFFFFFFFFFFFFFF)


@njit(cache=True, inline="always")
def _mix(k):
    k = (k ^ (k >> np.uint64(33))) * np.uint64(0xFF51AFD7ED558CCD)
    k = (k ^ (k >> np.uint64(33))) * np.uint64(0xC4CEB9FE1A85EC53)
    return k ^ (k >> np.uint64(33))


@njit(cache=True, inline="always")
def _unpack(shifts, masks, key, st):
    for i in range(st.shape[0]):
        st[i] = np.int64((key >> shifts[i]) & masks[i])


@njit(cache=True, inline="always")
def _pack(shifts, st):
    key = np.uint64(0)
    for i in range(st.shape[0]):
        key |= np.uint64(st[i]) << shifts[i]
    return key


@njit(cache=True, inline="always")
def _atom(atoms, k, st, off_cnt, off_cls, off_flag, off_bit, off_fin, n_agents, loc_class, starts, flag_bits):
    """Atom row k of a program on a state: agents before the current one are frozen (their location's
    class is in the state), the current one is at st[1], the later ones at their starts."""
    kind, a, b = atoms[k, 0], atoms[k, 1], atoms[k, 2]
    if kind == AT_VISITED:
        return st[off_cnt + a] >= atoms[k, 4]
    if kind == AT_DONE:
        return st[off_fin] == 1
    if kind == AT_BIT:
        return st[off_bit + a] == 1
    if kind == AT_COUNT_AT:
        cur = st[0]
        count = 0
        for x in range(n_agents):
            if (a >> x) & 1:
                if x < cur:
                    cl = st[off_cls + x]
                elif x == cur:
                    cl = loc_class[st[1]]
                else:
                    cl = loc_class[starts[x]]
                if (b >> cl) & 1:
                    count += 1
        return _compare(count, atoms[k, 3], atoms[k, 4])
    if kind == AT_FLAGS:
        collected = 0
        for f in range(flag_bits.shape[0]):
            if st[off_flag + f]:
                collected |= flag_bits[f, b]
        return _popcount(collected & a) >= atoms[k, 4]
    return kind == AT_TRUE


@njit(cache=True, inline="always")
def program_holds(ops, atoms, need, st, stack, off_cnt, off_cls, off_flag, off_bit, off_fin, n_agents, loc_class,
                  starts, flag_bits):
    """Evaluate a condition program on a state; `need` (visits every satisfying state has) rejects most
    states before the program runs."""
    for c in range(need.shape[0]):
        if st[off_cnt + c] < need[c]:
            return False
    top = 0
    for i in range(ops.shape[0]):
        op, arg = ops[i, 0], ops[i, 1]
        if op == OP_ATOM:
            stack[top] = 1 if _atom(atoms, arg, st, off_cnt, off_cls, off_flag, off_bit, off_fin, n_agents,
                                    loc_class, starts, flag_bits) else 0
            top += 1
        elif op == OP_NOT:
            stack[top - 1] = 1 - stack[top - 1]
        else:  # OP_AND, OP_OR over the top `arg` values
            v = 1 if op == OP_AND else 0
            for j in range(top - arg, top):
                if op == OP_AND:
                    v = v & stack[j]
                else:
                    v = v | stack[j]
            top -= arg
            stack[top] = v
            top += 1
    return stack[0] == 1


@njit(cache=True, inline="always")
def _enter(nst, st, dst, off_cnt, off_flag, off_bit, agent_bits, counter_of, counter_high, counter_capped, flag_of,
           bit_of):
    """A move into location `dst`, from state st into nst (a copy of st): its visit counter (a capped
    counter refuses a move beyond its cap: False), its flags, the mover's visit bit. `agent_bits` is the
    mover's row of bit_of. Returns whether the move is possible, and whether it collected new flags."""
    c = counter_of[dst]
    if c >= 0:
        v = st[off_cnt + c]
        if counter_capped[c] == 1:
            if v >= counter_high[c]:
                return False, False
            nst[off_cnt + c] = v + 1
        elif v < counter_high[c]:
            nst[off_cnt + c] = v + 1
    fresh = False
    f = flag_of[dst]
    if f >= 0 and st[off_flag + f] == 0:
        nst[off_flag + f] = 1
        fresh = True
    b = bit_of[agent_bits + dst]
    if b >= 0:
        nst[off_bit + b] = 1
    return True, fresh


class _Found(NamedTuple):
    status: int
    goal: int
    nodes: int
    expanded: int
    node_key: np.ndarray
    node_g: np.ndarray
    node_parent: np.ndarray
    node_move: np.ndarray


@njit(cache=True, inline="always")
def _missing_flags(st, off_flag, flag_count):
    """Flags not collected in a state (what `done` costs with a weight per missing flag)."""
    missing = 0
    for f in range(flag_count.shape[0]):
        if st[off_flag + f] == 0:
            missing += flag_count[f]
    return missing


@njit(cache=True, inline="always")
def _move(k, nst, st, agent_bits, off_cnt, off_flag, off_bit, move_dst, move_cost, per_flag, flag_count, counter_of,
          counter_high, counter_capped, flag_of, bit_of, htab, weighted):
    """Move k of the current agent, from st into nst (`_enter`): whether it is possible, its cost (the move's,
    and the flags it collects) and the change of the heuristic (A*)."""
    dst = move_dst[k]
    possible, fresh = _enter(nst, st, dst, off_cnt, off_flag, off_bit, agent_bits, counter_of, counter_high,
                             counter_capped, flag_of, bit_of)
    if not possible:
        return False, 0.0, 0.0
    dh = 0.0
    c = counter_of[dst]
    if weighted and c >= 0:
        dh = htab[c, nst[off_cnt + c]] - htab[c, st[off_cnt + c]]
    step = move_cost[k]
    if fresh:
        step += per_flag * flag_count[flag_of[dst]]
    return True, step, dh


@njit(cache=True, inline="always")
def _successor(k, lo, agent_bits, st, nst, stack, n_agents, starts, loc_class, off_cls, off_cnt, off_flag, off_bit,
               off_fin, done_ops, done_atoms, done_need, flag_bits, done_cost, per_missing, move_dst, move_cost,
               per_flag, flag_count, counter_of, counter_high, counter_capped, flag_of, bit_of, htab_weighted):
    """Successor k of a node of the canonical graph (its moves are lo..hi-1), from st into nst: lo - 2 hands
    over to the next agent, lo - 1 declares the mission done (where the done condition holds), the others
    are the current agent's moves (`agent_bits`: its row of bit_of). Returns whether it exists, its cost,
    what led to it (a move index, MOVE_HANDOVER or MOVE_DONE) and the change of the heuristic (A*;
    `htab_weighted`: the heuristic and whether the search is weighted). At most 30 arguments: numba inlines
    no call with more."""
    htab, weighted = htab_weighted
    for i in range(st.shape[0]):
        nst[i] = st[i]
    cur, pos = st[0], st[1]
    if k == lo - 2:  # the next agent's turn
        if cur + 1 >= n_agents:
            return False, 0.0, 0, 0.0
        nst[off_cls + cur] = loc_class[pos]
        nst[0], nst[1] = cur + 1, starts[cur + 1]
        return True, 0.0, MOVE_HANDOVER, 0.0
    if k == lo - 1:  # done
        if not program_holds(done_ops, done_atoms, done_need, st, stack, off_cnt, off_cls, off_flag, off_bit, off_fin,
                             n_agents, loc_class, starts, flag_bits):
            return False, 0.0, 0, 0.0
        nst[off_fin] = 1
        return True, done_cost + per_missing * _missing_flags(st, off_flag, flag_count), MOVE_DONE, 0.0
    possible, step, dh = _move(k, nst, st, agent_bits, off_cnt, off_flag, off_bit, move_dst, move_cost, per_flag,
                               flag_count, counter_of, counter_high, counter_capped, flag_of, bit_of, htab, weighted)
    nst[1] = move_dst[k]
    return possible, step, k, dh


@njit(cache=True, inline="always")
def _heap_pop(heap_f, heap_g, heap_id, hn):
    """The heap's least entry (f, then the larger g: ties go to the deeper node) as (g, node); the last entry
    sifts down into its place. Returns (g, node, entries left)."""
    g = heap_g[0]
    u = heap_id[0]
    hn -= 1
    if hn > 0:
        lf, lg, lid = heap_f[hn], heap_g[hn], heap_id[hn]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= hn:
                break
            if c + 1 < hn and (heap_f[c + 1] < heap_f[c] or (heap_f[c + 1] == heap_f[c] and heap_g[c + 1] > heap_g[c])):
                c += 1
            if heap_f[c] < lf or (heap_f[c] == lf and heap_g[c] > lg):
                heap_f[i] = heap_f[c]
                heap_g[i] = heap_g[c]
                heap_id[i] = heap_id[c]
                i = c
            else:
                break
        heap_f[i] = lf
        heap_g[i] = lg
        heap_id[i] = lid
    return g, u, hn


@njit(cache=True, inline="always")
def _heap_push(heap_f, heap_g, heap_id, hn, fv, gn, v):
    """Entry (fv, gn, node v) at position hn (the heap has room), sifted up."""
    i = hn
    while i > 0:
        p = (i - 1) // 2
        if heap_f[p] < fv or (heap_f[p] == fv and heap_g[p] >= gn):
            break
        heap_f[i] = heap_f[p]
        heap_g[i] = heap_g[p]
        heap_id[i] = heap_id[p]
        i = p
    heap_f[i] = fv
    heap_g[i] = gn
    heap_id[i] = v


@njit(cache=True, inline="always")
def _slot(tkeys, key, tsize):
    """Where a key is in the hash table, or the empty slot where it goes (linear probing)."""
    slot = np.int64(_mix(key) & np.uint64(tsize - 1))
    while tkeys[slot] != EMPTY and tkeys[slot] != key:
        slot = (slot + 1) & (tsize - 1)
    return slot


@loop_jit
def _search(sp, costs, t_ops, t_atoms, t_need, start_key, max_nodes, bound, weighted):
    """Least cost (weighted) or breadth first from the start to a state where the target holds. A*: an
    admissible heuristic, ties to the deeper node; nodes whose cost plus heuristic exceeds `bound` are
    not kept. A node's successors: the hand-over to the next agent, `done`, then every move of the
    current agent (`_enter`)."""
    # the space's arrays as locals: reading them from the tuple in the loop costs a reference count each
    n_agents, n_locs, starts, loc_class = sp.n_agents, sp.n_locs, sp.starts, sp.loc_class
    move_ptr, move_dst, flag_of, flag_count, bit_of = sp.move_ptr, sp.move_dst, sp.flag_of, sp.flag_count, sp.bit_of
    counter_of, counter_high, counter_capped = sp.counter_of, sp.counter_high, sp.counter_capped
    off_cls, off_cnt, off_flag, off_bit, off_fin = sp.off_cls, sp.off_cnt, sp.off_flag, sp.off_bit, sp.off_fin
    shifts, masks, flag_bits = sp.shifts, sp.masks, sp.flag_bits
    done_ops, done_atoms, done_need = sp.done_ops, sp.done_atoms, sp.done_need
    move_cost, per_flag, per_missing, done_cost, htab = \
        costs.move, costs.per_flag, costs.per_missing_flag, costs.done, costs.heuristic
    S = shifts.shape[0]
    st = np.zeros(S, np.int64)
    nst = np.zeros(S, np.int64)
    stack = np.zeros(max(t_ops.shape[0], done_ops.shape[0]) + 1, np.int64)
    cap, tsize, hcap = 1 << 16, 1 << 17, 1 << 16
    node_key, node_g = np.empty(cap, np.uint64), np.empty(cap, np.float64)
    node_par, node_mv = np.empty(cap, np.int64), np.empty(cap, np.int64)
    tkeys, tids = np.full(tsize, EMPTY, np.uint64), np.empty(tsize, np.int64)
    heap_f, heap_g, heap_id = np.empty(hcap, np.float64), np.empty(hcap, np.float64), np.empty(hcap, np.int64)
    node_key[0], node_g[0], node_par[0], node_mv[0] = start_key, 0.0, -1, MOVE_START
    slot = _slot(tkeys, start_key, tsize)
    tkeys[slot], tids[slot] = start_key, 0
    heap_f[0], heap_g[0], heap_id[0] = 0.0, 0.0, 0
    n, hn, expanded = 1, 1, 0
    head = 0  # breadth first: the next node to expand
    while (hn > 0) if weighted else (head < n):
        if weighted:
            g, u, hn = _heap_pop(heap_f, heap_g, heap_id, hn)
            if g > node_g[u]:
                continue  # stale entry
        else:
            u, g = head, 0.0
            head += 1
        _unpack(shifts, masks, node_key[u], st)
        if program_holds(t_ops, t_atoms, t_need, st, stack, off_cnt, off_cls, off_flag, off_bit, off_fin, n_agents,
                         loc_class, starts, flag_bits):
            return _Found(FOUND, u, n, expanded, node_key[:n], node_g[:n], node_par[:n], node_mv[:n])
        expanded += 1
        if st[off_fin] == 1:
            continue
        cur, pos = st[0], st[1]
        lo, hi = move_ptr[cur * n_locs + pos], move_ptr[cur * n_locs + pos + 1]
        h0 = 0.0
        if weighted:
            for c in range(counter_high.shape[0]):
                h0 += htab[c, st[off_cnt + c]]
        for k in range(lo - 2, hi):
            possible, step, mv, dh = _successor(k, lo, cur * n_locs, st, nst, stack, n_agents, starts, loc_class,
                                                off_cls, off_cnt, off_flag, off_bit, off_fin, done_ops, done_atoms,
                                                done_need, flag_bits, done_cost, per_missing, move_dst, move_cost,
                                                per_flag, flag_count, counter_of, counter_high, counter_capped,
                                                flag_of, bit_of, (htab, weighted))
            if not possible:
                continue
            hv = h0 + dh
            gn = g + step
            if weighted and gn + hv > bound:
                continue
            key = _pack(shifts, nst)
            slot = _slot(tkeys, key, tsize)
            if tkeys[slot] == key:  # known: a cheaper way to it?
                if not weighted:
                    continue
                v = tids[slot]
                if gn >= node_g[v]:
                    continue
                node_g[v], node_par[v], node_mv[v] = gn, u, mv
            else:
                if n >= max_nodes:
                    return _Found(BUDGET, -1, n, expanded, node_key[:n], node_g[:n], node_par[:n], node_mv[:n])
                v = n
                if n == cap:
                    cap *= 2
                    node_key, node_g = _grow_u(node_key, cap), _grow_f(node_g, cap)
                    node_par, node_mv = _grow_i(node_par, cap), _grow_i(node_mv, cap)
                node_key[v], node_g[v], node_par[v], node_mv[v] = key, gn, u, mv
                n += 1
                tkeys[slot], tids[slot] = key, v
                if 2 * n > tsize:
                    tsize *= 2
                    tkeys, tids = _rehash(node_key, n, tsize)
            if not weighted:
                continue
            if hn == hcap:
                hcap *= 2
                heap_f, heap_g, heap_id = _grow_f(heap_f, hcap), _grow_f(heap_g, hcap), _grow_i(heap_id, hcap)
            _heap_push(heap_f, heap_g, heap_id, hn, gn + hv, gn, v)
            hn += 1
    return _Found(EXHAUSTED, -1, n, expanded, node_key[:n], node_g[:n], node_par[:n], node_mv[:n])


def astar(sp, costs, target, start_key, max_nodes, bound):
    """The cheapest run to the target (see _search)."""
    return _search(sp, costs, target.ops, target.atoms, target.need, np.uint64(start_key), max_nodes, float(bound),
                   True)


def explore(sp, costs, target, start_key, max_nodes):
    """Breadth first until a state where the target holds (FOUND, with the path to it) or none is left
    (EXHAUSTED); BUDGET after max_nodes states."""
    return _search(sp, costs, target.ops, target.atoms, target.need, np.uint64(start_key), max_nodes, np.inf,
                   False)


@njit(cache=True, inline="always")
def _condition_view(st, cv, n_agents, loc_class, off_cls, off_cnt, off_flag, off_bit, off_fin, f_cnt, f_flag, f_bit,
                    c_high, reads, n_flags, n_bits):
    """A state of the whole model as the search's conditions read it (`cv`): every agent frozen at its
    location, the search's counters read from the encoding's, flags and visit bits, not finished."""
    cv[0] = n_agents
    for a in range(n_agents):
        cv[off_cls + a] = loc_class[st[a]]
    for c in range(c_high.shape[0]):
        cv[off_cnt + c] = min(st[f_cnt + reads[c]], c_high[c])
    for f in range(n_flags):
        cv[off_flag + f] = st[f_flag + f]
    for b in range(n_bits):
        cv[off_bit + b] = st[f_bit + b]
    cv[off_fin] = 0


@njit(cache=True, inline="always")
def _moves_first(a, st, member_ptr, members, group_of):
    """Interchangeable agents at one location make the same moves: whether agent a is the first of them."""
    g = group_of[a]
    for j in range(member_ptr[g], member_ptr[g + 1]):
        b = members[j]
        if b == a:
            return True
        if st[b] == st[a]:
            return False
    return True


@njit(cache=True, inline="always")
def _sort_group(nst, g, member_ptr, members):
    """Keep a group of interchangeable agents sorted by location (after one of them moved), as the compact
    encoding keeps them."""
    lo = member_ptr[g]
    hi = member_ptr[g + 1]
    if hi - lo > 1:
        for x in range(lo, hi):
            for y in range(lo, hi - 1 - (x - lo)):
                p, q = members[y], members[y + 1]
                if nst[p] > nst[q]:
                    t = nst[p]
                    nst[p] = nst[q]
                    nst[q] = t


@loop_jit
def count_full(sp, fu, start_key, max_states):
    """Reachable states and choices of the whole model, breadth first, up to max_states (BUDGET beyond). A
    state's successors: stopping (where agents may stop), `done`, then every move of every agent (the first
    of interchangeable agents at one location), with the encoding's counters (`_enter`)."""
    n_agents, n_locs, loc_class, starts = sp.n_agents, sp.n_locs, sp.loc_class, sp.starts
    move_ptr, move_dst, flag_of, bit_of, flag_bits = sp.move_ptr, sp.move_dst, sp.flag_of, sp.bit_of, sp.flag_bits
    done_ops, done_atoms, done_need = sp.done_ops, sp.done_atoms, sp.done_need
    off_cls, off_cnt, off_flag, off_bit, off_fin = sp.off_cls, sp.off_cnt, sp.off_flag, sp.off_bit, sp.off_fin
    c_high = sp.counter_high
    shifts, masks = fu.shifts, fu.masks
    member_ptr, members, group_of = fu.member_ptr, fu.members, fu.group_of
    f_cnt, f_flag, f_bit, f_fin, f_stop = fu.off_cnt, fu.off_flag, fu.off_bit, fu.off_fin, fu.off_stop
    e_of, e_high, e_capped, reads = fu.counter_of, fu.counter_high, fu.counter_capped, fu.reads
    n_flags = sp.flag_count.shape[0]
    n_bits = f_fin - f_bit
    S = shifts.shape[0]
    st = np.zeros(S, np.int64)
    nst = np.zeros(S, np.int64)
    cv = np.zeros(sp.shifts.shape[0], np.int64)  # the state as the search's conditions read it
    stack = np.zeros(done_ops.shape[0] + 1, np.int64)
    cap, tsize = 1 << 16, 1 << 17
    queue = np.empty(cap, np.uint64)
    tkeys = np.full(tsize, EMPTY, np.uint64)
    queue[0] = start_key
    tkeys[_slot(tkeys, start_key, tsize)] = start_key
    n, head, choices = 1, 0, 0
    while head < n:
        key = queue[head]
        head += 1
        _unpack(shifts, masks, key, st)
        if st[f_fin] == 1 or (f_stop >= 0 and st[f_stop] == 1):
            choices += 1  # 'end'
            continue
        _condition_view(st, cv, n_agents, loc_class, off_cls, off_cnt, off_flag, off_bit, off_fin, f_cnt, f_flag,
                        f_bit, c_high, reads, n_flags, n_bits)
        moved = 0
        for k in range(-2, n_agents):
            if k == -2:  # stop
                if f_stop < 0:
                    continue
                for i in range(S):
                    nst[i] = st[i]
                nst[f_stop] = 1
                choices += 1
                lo, hi = 0, 1
            elif k == -1:  # done
                if not program_holds(done_ops, done_atoms, done_need, cv, stack, off_cnt, off_cls, off_flag, off_bit,
                                     off_fin, n_agents, loc_class, starts, flag_bits):
                    continue
                for i in range(S):
                    nst[i] = st[i]
                nst[f_fin] = 1
                choices += 1
                moved += 1
                lo, hi = 0, 1
            else:
                if not _moves_first(k, st, member_ptr, members, group_of):
                    continue
                lo, hi = move_ptr[k * n_locs + st[k]], move_ptr[k * n_locs + st[k] + 1]
            for m in range(lo, hi):
                if k >= 0:
                    for i in range(S):
                        nst[i] = st[i]
                    dst = move_dst[m]
                    if not _enter(nst, st, dst, f_cnt, f_flag, f_bit, k * n_locs, e_of, e_high, e_capped, flag_of,
                                  bit_of)[0]:
                        continue
                    nst[k] = dst
                    _sort_group(nst, group_of[k], member_ptr, members)
                    choices += 1
                    moved += 1
                nk = _pack(shifts, nst)
                slot = _slot(tkeys, nk, tsize)
                if tkeys[slot] == nk:
                    continue
                if n >= max_states:
                    return BUDGET, n, choices
                if n == cap:
                    cap *= 2
                    queue = _grow_u(queue, cap)
                queue[n] = nk
                n += 1
                tkeys[slot] = nk
                if 2 * n > tsize:
                    tsize *= 2
                    tkeys = _rehash(queue, n, tsize)[0]
        if moved == 0:
            choices += 1  # stuck: 'end'
    return EXHAUSTED, n, choices


@njit(cache=True)
def _rehash(node_key, n, tsize):
    tkeys = np.full(tsize, EMPTY, np.uint64)
    tids = np.empty(tsize, np.int64)
    mask = np.uint64(tsize - 1)
    for v in range(n):
        slot = np.int64(_mix(node_key[v]) & mask)
        while tkeys[slot] != EMPTY:
            slot = (slot + 1) & (tsize - 1)
        tkeys[slot] = node_key[v]
        tids[slot] = v
    return tkeys, tids


@njit(cache=True)
def _grow_u(a, cap):
    out = np.empty(cap, np.uint64)
    out[: a.shape[0]] = a
    return out


@njit(cache=True)
def _grow_f(a, cap):
    out = np.empty(cap, np.float64)
    out[: a.shape[0]] = a
    return out


@njit(cache=True)
def _grow_i(a, cap):
    out = np.empty(cap, np.int64)
    out[: a.shape[0]] = a
    return out
