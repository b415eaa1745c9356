"""The search engine's loops, compiled with numba: A* over the mission's product graph, and exhaustive
exploration with a state budget.

The graph is the *canonical* form of the mission (see amarlc.search): agent 0 makes all its moves,
hands over to agent 1, and so on; a frozen agent keeps only the class of its last location (which
location sets of the requirements it is in). A state is a vector of small integers packed into one
uint64 key: [current agent, its location, the frozen agents' classes, visit counters, flags, visit
bits, finished]. Conditions (the mission's `done` condition, a requirement's target) arrive as
postfix programs over that vector.

Why numba: a state's successors are a dozen table reads, so Python's per-operation overhead would
dominate; the tables are plain arrays, compiled once (cache=True) for every mission.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from amarlc.search.space import (
    BUDGET,
    C_AGENTS,
    C_AND,
    C_BIT,
    C_FALSE,
    C_FIN,
    C_FLAGS,
    C_NOT,
    C_TRUE,
    C_VISITS,
    CMP_GE,
    CMP_LE,
    EXHAUSTED,
    FOUND,
    MOVE_DONE,
    MOVE_HANDOVER,
    MOVE_START,
)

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
def _compare(x, op, n):
    if op == CMP_GE:
        return x >= n
    if op == CMP_LE:
        return x <= n
    return x == n


@njit(cache=True, inline="always")
def _holds(op, pa, pb, need, st, stack, off_cnt, off_cls, off_flag, off_bit, off_fin, n_agents, loc_class, starts,
           atom_agents, atom_classes, atom_op, atom_n, flag_weights, flag_need):
    """Evaluate a condition program on a state; `need` (visits every satisfying state has) rejects most
    states before the program runs."""
    for c in range(need.shape[0]):
        if st[off_cnt + c] < need[c]:
            return False
    top = 0
    cur = st[0]
    for i in range(op.shape[0]):
        o = op[i]
        if o == C_TRUE:
            stack[top] = 1
            top += 1
        elif o == C_FALSE:
            stack[top] = 0
            top += 1
        elif o == C_FIN:
            stack[top] = st[off_fin]
            top += 1
        elif o == C_VISITS:
            stack[top] = 1 if st[off_cnt + pa[i]] >= pb[i] else 0
            top += 1
        elif o == C_BIT:
            stack[top] = st[off_bit + pa[i]]
            top += 1
        elif o == C_AGENTS:
            k = pa[i]
            count = 0
            for a in range(n_agents):
                if (atom_agents[k] >> np.uint64(a)) & np.uint64(1):
                    if a < cur:
                        cl = st[off_cls + a]
                    elif a == cur:
                        cl = loc_class[st[1]]
                    else:
                        cl = loc_class[starts[a]]
                    if (atom_classes[k] >> np.uint64(cl)) & np.uint64(1):
                        count += 1
            stack[top] = 1 if _compare(count, atom_op[k], atom_n[k]) else 0
            top += 1
        elif o == C_FLAGS:
            k = pa[i]
            total = 0
            for f in range(flag_weights.shape[1]):
                if st[off_flag + f]:
                    total += flag_weights[k, f]
            stack[top] = 1 if total >= flag_need[k] else 0
            top += 1
        elif o == C_NOT:
            stack[top - 1] = 1 - stack[top - 1]
        else:  # C_AND, C_OR over the top pa[i] values
            n = pa[i]
            v = 1 if o == C_AND else 0
            for j in range(top - n, top):
                if o == C_AND:
                    v = v & stack[j]
                else:
                    v = v | stack[j]
            top -= n
            stack[top] = v
            top += 1
    return stack[0] == 1


class _Found(NamedTuple):
    status: int
    goal: int
    nodes: int
    expanded: int
    node_key: np.ndarray
    node_g: np.ndarray
    node_parent: np.ndarray
    node_move: np.ndarray


@njit(cache=True)
def _search(sp, costs, t_op, t_a, t_b, t_need, start_key, max_nodes, bound, weighted):
    """Least cost (weighted) or breadth first from the start to a state where the target holds. A*: an
    admissible heuristic, ties to the deeper node; nodes whose cost plus heuristic exceeds `bound` are
    not kept."""
    # the space's arrays as locals: reading them from the tuple in the loop costs a reference count each
    n_agents = sp.n_agents
    n_locs = sp.n_locs
    starts = sp.starts
    loc_class = sp.loc_class
    move_ptr = sp.move_ptr
    move_dst = sp.move_dst
    counter_of = sp.counter_of
    counter_high = sp.counter_high
    counter_capped = sp.counter_capped
    flag_of = sp.flag_of
    flag_count = sp.flag_count
    bit_of = sp.bit_of
    off_cls, off_cnt, off_flag, off_bit, off_fin = sp.off_cls, sp.off_cnt, sp.off_flag, sp.off_bit, sp.off_fin
    shifts = sp.shifts
    masks = sp.masks
    atom_agents, atom_classes, atom_op, atom_n = sp.atom_agents, sp.atom_classes, sp.atom_op, sp.atom_n
    flag_weights, flag_need = sp.flag_weights, sp.flag_need
    done_op, done_a, done_b, done_need = sp.done_op, sp.done_a, sp.done_b, sp.done_need
    move_cost = costs.move
    per_flag = costs.per_flag
    per_missing = costs.per_missing_flag
    done_cost = costs.done
    htab = costs.heuristic
    n_counters = counter_high.shape[0]
    n_flags = flag_count.shape[0]

    S = shifts.shape[0]
    st = np.zeros(S, np.int64)
    nst = np.zeros(S, np.int64)
    stack = np.zeros(max(t_op.shape[0], done_op.shape[0]) + 1, np.int64)
    cap = 1 << 16
    node_key = np.empty(cap, np.uint64)
    node_g = np.empty(cap, np.float64)
    node_par = np.empty(cap, np.int64)
    node_mv = np.empty(cap, np.int64)
    tsize = 1 << 17
    tkeys = np.full(tsize, EMPTY, np.uint64)
    tids = np.empty(tsize, np.int64)
    hcap = 1 << 16
    heap_f = np.empty(hcap, np.float64)
    heap_g = np.empty(hcap, np.float64)
    heap_id = np.empty(hcap, np.int64)
    expanded = 0

    node_key[0] = start_key
    node_g[0] = 0.0
    node_par[0] = -1
    node_mv[0] = MOVE_START
    n = 1
    tkeys[np.int64(_mix(start_key) & np.uint64(tsize - 1))] = start_key
    tids[np.int64(_mix(start_key) & np.uint64(tsize - 1))] = 0
    heap_f[0] = 0.0
    heap_g[0] = 0.0
    heap_id[0] = 0
    hn = 1
    head = 0  # breadth first: the next node to expand

    while (hn > 0) if weighted else (head < n):
        if weighted:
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
                    if c + 1 < hn and (heap_f[c + 1] < heap_f[c] or
                                       (heap_f[c + 1] == heap_f[c] and heap_g[c + 1] > heap_g[c])):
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
            if g > node_g[u]:
                continue  # stale entry
        else:
            u = head
            head += 1
            g = 0.0
        _unpack(shifts, masks, node_key[u], st)
        if _holds(t_op, t_a, t_b, t_need, st, stack, off_cnt, off_cls, off_flag, off_bit, off_fin, n_agents,
                  loc_class, starts, atom_agents, atom_classes, atom_op, atom_n, flag_weights, flag_need):
            return _Found(FOUND, u, n, expanded, node_key[:n], node_g[:n], node_par[:n], node_mv[:n])
        expanded += 1
        if st[off_fin] == 1:
            continue
        cur = st[0]
        pos = st[1]
        lo = move_ptr[cur * n_locs + pos]
        hi = move_ptr[cur * n_locs + pos + 1]
        h0 = 0.0
        if weighted:
            for c in range(n_counters):
                h0 += htab[c, st[off_cnt + c]]
        # successors: the hand-over, `done`, then every move of the current agent
        for k in range(lo - 2, hi):
            for i in range(S):
                nst[i] = st[i]
            hv = h0
            if k == lo - 2:
                if cur + 1 >= n_agents:
                    continue
                nst[off_cls + cur] = loc_class[pos]
                nst[0] = cur + 1
                nst[1] = starts[cur + 1]
                step = 0.0
                mv = MOVE_HANDOVER
            elif k == lo - 1:
                if not _holds(done_op, done_a, done_b, done_need, st, stack, off_cnt, off_cls, off_flag, off_bit,
                              off_fin, n_agents, loc_class, starts, atom_agents, atom_classes, atom_op, atom_n,
                              flag_weights, flag_need):
                    continue
                nst[off_fin] = 1
                missing = 0
                for f in range(n_flags):
                    if st[off_flag + f] == 0:
                        missing += flag_count[f]
                step = done_cost + per_missing * missing
                mv = MOVE_DONE
            else:
                dst = move_dst[k]
                c = counter_of[dst]
                if c >= 0:
                    v = st[off_cnt + c]
                    if counter_capped[c] == 1:
                        if v >= counter_high[c]:
                            continue
                        nst[off_cnt + c] = v + 1
                    elif v < counter_high[c]:
                        nst[off_cnt + c] = v + 1
                    if weighted:
                        hv += htab[c, nst[off_cnt + c]] - htab[c, v]
                step = move_cost[k]
                f = flag_of[dst]
                if f >= 0 and st[off_flag + f] == 0:
                    nst[off_flag + f] = 1
                    step += per_flag * flag_count[f]
                b = bit_of[cur * n_locs + dst]
                if b >= 0:
                    nst[off_bit + b] = 1
                nst[1] = dst
                mv = k
            gn = g + step
            if weighted and gn + hv > bound:
                continue
            key = _pack(shifts, nst)
            slot = np.int64(_mix(key) & np.uint64(tsize - 1))
            while tkeys[slot] != EMPTY and tkeys[slot] != key:
                slot = (slot + 1) & (tsize - 1)
            if tkeys[slot] == key:
                if not weighted:
                    continue
                v = tids[slot]
                if gn >= node_g[v]:
                    continue
                node_g[v] = gn
                node_par[v] = u
                node_mv[v] = mv
            else:
                if n >= max_nodes:
                    return _Found(BUDGET, -1, n, expanded, node_key[:n], node_g[:n], node_par[:n], node_mv[:n])
                v = n
                if n == cap:
                    cap *= 2
                    node_key = _grow_u(node_key, cap)
                    node_g = _grow_f(node_g, cap)
                    node_par = _grow_i(node_par, cap)
                    node_mv = _grow_i(node_mv, cap)
                node_key[v] = key
                node_g[v] = gn
                node_par[v] = u
                node_mv[v] = mv
                n += 1
                tkeys[slot] = key
                tids[slot] = v
                if 2 * n > tsize:
                    tsize *= 2
                    tkeys, tids = _rehash(node_key, n, tsize)
            if not weighted:
                continue
            if hn == hcap:
                hcap *= 2
                heap_f = _grow_f(heap_f, hcap)
                heap_g = _grow_f(heap_g, hcap)
                heap_id = _grow_i(heap_id, hcap)
            i = hn
            fv = gn + hv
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
            hn += 1
    return _Found(EXHAUSTED, -1, n, expanded, node_key[:n], node_g[:n], node_par[:n], node_mv[:n])


def astar(sp, costs, target, start_key, max_nodes, bound):
    """The cheapest run to the target (see _search)."""
    return _search(sp, costs, target.op, target.a, target.b, target.need, np.uint64(start_key), max_nodes,
                   float(bound), True)


def explore(sp, costs, target, start_key, max_nodes):
    """Breadth first until a state where the target holds (FOUND, with the path to it) or none is left
    (EXHAUSTED); BUDGET after max_nodes states."""
    return _search(sp, costs, target.op, target.a, target.b, target.need, np.uint64(start_key), max_nodes,
                   np.inf, False)


@njit(cache=True)
def count_full(sp, fu, start_key, max_states):
    """Reachable states and choices of the whole model, breadth first, up to max_states (BUDGET beyond)."""
    n_agents = sp.n_agents
    n_locs = sp.n_locs
    loc_class = sp.loc_class
    move_ptr = sp.move_ptr
    move_dst = sp.move_dst
    flag_of = sp.flag_of
    bit_of = sp.bit_of
    starts = sp.starts
    atom_agents, atom_classes, atom_op, atom_n = sp.atom_agents, sp.atom_classes, sp.atom_op, sp.atom_n
    flag_weights, flag_need = sp.flag_weights, sp.flag_need
    done_op, done_a, done_b, done_need = sp.done_op, sp.done_a, sp.done_b, sp.done_need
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
    stack = np.zeros(done_op.shape[0] + 1, np.int64)
    cap = 1 << 16
    queue = np.empty(cap, np.uint64)
    tsize = 1 << 17
    tkeys = np.full(tsize, EMPTY, np.uint64)
    queue[0] = start_key
    tkeys[np.int64(_mix(start_key) & np.uint64(tsize - 1))] = start_key
    n = 1
    head = 0
    choices = 0
    while head < n:
        key = queue[head]
        head += 1
        _unpack(shifts, masks, key, st)
        over = st[f_fin] == 1 or (f_stop >= 0 and st[f_stop] == 1)
        if over:
            choices += 1  # 'end'
            continue
        # the condition view: every agent frozen at its location
        cv[0] = n_agents
        for a in range(n_agents):
            cv[sp.off_cls + a] = loc_class[st[a]]
        for c in range(c_high.shape[0]):
            cv[sp.off_cnt + c] = min(st[f_cnt + reads[c]], c_high[c])
        for f in range(n_flags):
            cv[sp.off_flag + f] = st[f_flag + f]
        for b in range(n_bits):
            cv[sp.off_bit + b] = st[f_bit + b]
        cv[sp.off_fin] = 0
        moved = 0
        for k in range(-2, n_agents):
            if k == -2:
                if f_stop < 0:
                    continue
                for i in range(S):
                    nst[i] = st[i]
                nst[f_stop] = 1
                choices += 1
                nkeys = 1
            elif k == -1:
                if not _holds(done_op, done_a, done_b, done_need, cv, stack, sp.off_cnt, sp.off_cls, sp.off_flag,
                              sp.off_bit, sp.off_fin, n_agents, loc_class, starts, atom_agents, atom_classes,
                              atom_op, atom_n, flag_weights, flag_need):
                    continue
                for i in range(S):
                    nst[i] = st[i]
                nst[f_fin] = 1
                choices += 1
                moved += 1
                nkeys = 1
            else:
                a = k
                g = group_of[a]
                # interchangeable agents at one location make the same moves: the first of them moves
                first = True
                for j in range(member_ptr[g], member_ptr[g + 1]):
                    b = members[j]
                    if b == a:
                        break
                    if st[b] == st[a]:
                        first = False
                        break
                if not first:
                    continue
                nkeys = 0
            for m in range(move_ptr[a * n_locs + st[a]] if k >= 0 else 0,
                           move_ptr[a * n_locs + st[a] + 1] if k >= 0 else nkeys):
                if k >= 0:
                    for i in range(S):
                        nst[i] = st[i]
                    dst = move_dst[m]
                    c = e_of[dst]
                    if c >= 0:
                        v = st[f_cnt + c]
                        if e_capped[c] == 1:
                            if v >= e_high[c]:
                                continue
                            nst[f_cnt + c] = v + 1
                        elif v < e_high[c]:
                            nst[f_cnt + c] = v + 1
                    fl = flag_of[dst]
                    if fl >= 0:
                        nst[f_flag + fl] = 1
                    bt = bit_of[a * n_locs + dst]
                    if bt >= 0:
                        nst[f_bit + bt] = 1
                    nst[a] = dst
                    # keep the group sorted (insertion of the moved agent)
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
                    choices += 1
                    moved += 1
                nk = _pack(shifts, nst)
                slot = np.int64(_mix(nk) & np.uint64(tsize - 1))
                while tkeys[slot] != EMPTY and tkeys[slot] != nk:
                    slot = (slot + 1) & (tsize - 1)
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
