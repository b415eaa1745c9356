"""over_bound's inner loop (amarlc.search.damage.Stochastic.over_bound), compiled with numba: the least cost, over
a shortlist of placements where a team may end blocked, of filling the caps of the places their routes lead to
given where the agents stand now. It runs once for every state the stochastic search meets (a hundred thousand
on a patrol of six robots): in numpy, its twenty small array operations cost more than the rest of the bound.
And the flow bounds that over_bound takes where it weighs where the agents stand (`ending_bounds`: least-cost
flows, successive shortest paths on a network of two nodes a location; why they bound,
amarlc.search.damage.Stochastic._ending_flows)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def standing(rows: np.ndarray, ends: np.ndarray, alone: np.ndarray, apart: np.ndarray, idx: np.ndarray,
             w: np.ndarray, missing: np.ndarray, room: np.ndarray, beta: np.ndarray, here: np.ndarray) -> float:
    """min over r in idx of: rows[r] . w (the missing visits of the union, each at its cheapest move in), plus
    beta[y] times the moves out of the union that must follow (in an alone place y of the union: its missing
    visits and the agents there now, less those that end there; in an apart place out of it: the agents there now,
    less those that end there); a placement whose agents cannot arrive within the visits left (in the union: its
    missing visits) is skipped. math.inf if none is possible."""
    best = math.inf
    n = rows.shape[1]
    for t in range(idx.shape[0]):
        r = idx[t]
        v = 0.0
        possible = True
        for y in range(n):
            e = ends[r, y]
            h = here[y]
            if rows[r, y] > 0:
                if e - h > missing[y]:
                    possible = False
                    break
                v += w[y]
                if alone[r, y] > 0:
                    x = missing[y] + h - e
                    if x > 0:
                        v += x * beta[y]
            else:
                if e - h > room[y]:
                    possible = False
                    break
                if apart[r, y] > 0:
                    x = h - e
                    if x > 0:
                        v += x * beta[y]
        if possible and v < best:
            best = v
    return best


@njit(cache=True)
def anywhere(rows: np.ndarray, ends: np.ndarray, alone: np.ndarray, w: np.ndarray, missing: np.ndarray,
             harm: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Per placement r, its cost wherever the agents stand: rows[r] . w plus beta[y] times, in each alone place y of
    the union, its missing visits less the agents that may end there (ends[r, y], and harm[y] damaged ones); in
    one pass (numpy's would make five arrays of the placements' size)."""
    out = np.empty(rows.shape[0])
    n = rows.shape[1]
    for r in range(rows.shape[0]):
        v = 0.0
        for y in range(n):
            if rows[r, y] > 0:
                v += w[y]
                if alone[r, y] > 0:
                    x = missing[y] - ends[r, y] - harm[y]
                    if x > 0:
                        v += x * beta[y]
        out[r] = v
    return out


BIG = 1 << 40  # an unbounded capacity (an uncapped location's room)
_DEBRUIJN = 0x03F79D71B4CB0A89  # a de Bruijn sequence: (a power of two times it) >> 58 differs for each power
_DEBRUIJN_BIT = np.zeros(64, np.int64)
for _b in range(63):
    _DEBRUIJN_BIT[((((1 << _b) * _DEBRUIJN) & ((1 << 64) - 1)) >> 58) & 63] = _b


@njit(cache=True)
def _lowest(b: int) -> int:
    """The index of b's lowest set bit (b > 0, below bit 63), without a loop over the bits: the product wraps
    around 64 bits as unsigned arithmetic would (numba's int64 multiplication does not trap)."""
    return _DEBRUIJN_BIT[(((b & -b) * _DEBRUIJN) >> 58) & 63]


@njit(cache=True)
def _workspace(L: int, R: int) -> tuple:
    """The arrays of one flow (`_ending_flow`) on a network of L locations and R routes, allocated once a call of
    `ending_bounds` and reused by every flow it solves: the arcs as listed (tail, head, capacity, cost), the
    residual network (every arc and its reverse, grouped by tail: a node's arcs are start[u] to start[u + 1], and
    rev[e] is e's reverse), and the shortest paths' labels and queue."""
    m = R + 5 * L + 2
    nodes = 2 * L + 4
    return (np.empty(m, np.int64), np.empty(m, np.int64), np.empty(m, np.int64), np.empty(m),
            np.empty(2 * m, np.int64), np.empty(2 * m, np.int64), np.empty(2 * m), np.empty(2 * m, np.int64),
            np.empty(nodes + 1, np.int64), np.empty(nodes + 1, np.int64),
            np.empty(nodes), np.empty(nodes, np.int64), np.zeros(nodes, np.bool_), np.empty(nodes + 1, np.int64))


@njit(cache=True)
def _arc(work: tuple, k: int, tail: int, head: int, cap: int, cost: float) -> int:
    """Lists the arc tail -> head as arc k of the network; the next arc's number."""
    work[0][k] = tail
    work[1][k] = head
    work[2][k] = cap
    work[3][k] = cost
    return k + 1


@njit(cache=True)
def _residual(work: tuple, nodes: int, k: int) -> None:
    """The residual network of the k arcs listed, grouped by tail (a counting sort: the shortest paths then read a
    node's arcs in a row, not along a linked list)."""
    tail, head, cap, cost = work[0], work[1], work[2], work[3]
    to, rc, cs, rev, start, pos = work[4], work[5], work[6], work[7], work[8], work[9]
    start[:nodes + 1] = 0
    for i in range(k):
        start[tail[i] + 1] += 1
        start[head[i] + 1] += 1
    for u in range(nodes):
        start[u + 1] += start[u]
    pos[:nodes] = start[:nodes]
    for i in range(k):
        e = pos[tail[i]]
        pos[tail[i]] += 1
        r = pos[head[i]]
        pos[head[i]] += 1
        to[e] = head[i]
        rc[e] = cap[i]
        cs[e] = cost[i]
        rev[e] = r
        to[r] = tail[i]
        rc[r] = 0
        cs[r] = -cost[i]
        rev[r] = e


@njit(cache=True)
def _least_cost_flow(work: tuple, nodes: int, source: int, sink: int, need: int, cutoff: float) -> float:
    """The least cost of `need` units from source to sink on the residual network in `work` (math.inf if they do
    not fit): successive shortest paths (Bellman-Ford with a queue on the residual network; the costs are
    non-negative, so no negative cycle ever forms). The networks are tiny (two nodes a location), a few dozen
    augmentations. Stops early with math.inf once the cost is sure to reach `cutoff` (the caller keeps only a cost
    below it): where the sink's arcs can take `need` and no more (as `_flow_in`'s), each is filled in the end,
    every unit still to send enters the sink by one not yet full (its flow never falls: a shortest path does not
    pass through the sink), and the successive shortest paths' distances to every node never decrease, so the
    cost so far plus each such arc's room times the shortest distance to its tail now is a lower bound."""
    to, rc, cs, rev, start = work[4], work[5], work[6], work[7], work[8]
    dist, prev, inq, queue = work[10], work[11], work[12], work[13]
    flow = 0
    total = 0.0
    while flow < need:
        dist[:nodes] = math.inf
        dist[source] = 0.0
        qh = 0
        qt = 1
        queue[0] = source
        inq[source] = True
        while qh != qt:
            u = queue[qh]
            qh = 0 if qh == nodes else qh + 1  # a ring of nodes + 1 (no division: it cost more than the rest)
            inq[u] = False
            du = dist[u]
            for a in range(start[u], start[u + 1]):
                if rc[a] > 0:
                    v = to[a]
                    dv = du + cs[a]
                    if dv < dist[v] - 1e-12:
                        dist[v] = dv
                        prev[v] = a
                        if not inq[v]:
                            inq[v] = True
                            queue[qt] = v
                            qt = 0 if qt == nodes else qt + 1
        # every unit left enters the sink by an arc not yet full (all of them are filled in the end: their
        # capacities add up to `need`), along a path that costs at least the shortest to that arc's tail now (and
        # a tail out of reach now stays so: the flow does not fit)
        rest = total
        for a in range(start[sink], start[sink + 1]):
            if rc[rev[a]] > 0:
                rest += rc[rev[a]] * dist[to[a]]
        if rest >= cutoff or rest == math.inf:
            return math.inf
        f = need - flow
        v = sink
        while v != source:
            a = prev[v]
            if rc[a] < f:
                f = rc[a]
            v = to[rev[a]]
        v = sink
        while v != source:
            a = prev[v]
            rc[a] -= f
            rc[rev[a]] += f
            v = to[rev[a]]
        flow += f
        total += f * dist[sink]
    return total


@njit(cache=True)
def _flow_in(work: tuple, L: int, rs: np.ndarray, rt: np.ndarray, rcost: np.ndarray, room: np.ndarray,
             lo: np.ndarray, ends: np.ndarray, here: np.ndarray, harmed: np.ndarray, spare: int,
             cutoff: float) -> float:
    """`_ending_flow` on the arrays of `work` (`_workspace`), math.inf where its cost reaches `cutoff`."""
    k = 0
    need = 0
    agents = 0
    for i in range(rs.shape[0]):
        k = _arc(work, k, L + rs[i], rt[i], BIG, rcost[i])
    for y in range(L):
        k = _arc(work, k, y, L + y, room[y] - lo[y], 0.0)
        if lo[y] > 0:
            k = _arc(work, k, y, 2 * L + 2, lo[y], 0.0)
            need += lo[y]
        if here[y] + lo[y] > 0:
            k = _arc(work, k, 2 * L + 1, L + y, here[y] + lo[y], 0.0)
        agents += here[y]
        if ends[y]:
            k = _arc(work, k, L + y, 2 * L, BIG, 0.0)
        if spare > 0 and harmed[y]:
            k = _arc(work, k, L + y, 2 * L + 3, BIG, 0.0)
    k = _arc(work, k, 2 * L, 2 * L + 2, agents, 0.0)
    if spare > 0:
        k = _arc(work, k, 2 * L + 3, 2 * L, spare, 0.0)
    _residual(work, 2 * L + 4, k)
    return _least_cost_flow(work, 2 * L + 4, 2 * L + 1, 2 * L + 2, need + agents, cutoff)


@njit(cache=True)
def _ending_flow(L: int, rs: np.ndarray, rt: np.ndarray, rcost: np.ndarray, room: np.ndarray, lo: np.ndarray,
                 ends: np.ndarray, here: np.ndarray, harmed: np.ndarray, spare: int) -> float:
    """The least cost of moves (routes rs -> rt at rcost, each entering its target once) after which location y has
    been entered between lo[y] and room[y] times, from the agents standing at `here` to ends in the locations where
    ends[x]: a flow (each location left as often as entered, give or take the agents that start or end there).
    Nodes: y entered (y) and y left (L + y), the agents' end (2L), source (2L + 1), sink (2L + 2); an entry bound
    lo[y] becomes a demand lo[y] at y entered and a supply lo[y] at y left. With `spare`, at most that many agents
    end instead where harmed[y] (damaged: through a node of their own, 2L + 3)."""
    return _flow_in(_workspace(L, rs.shape[0]), L, rs, rt, rcost, room, lo, ends, here, harmed, spare, math.inf)


@njit(cache=True)
def _cheapest(cheap: np.ndarray, best: float) -> int:
    """The first union of the least cheap bound below `best` (-1 if none), taken out (its bound made math.inf):
    taken one by one, the unions come in the order of a stable sort of their bounds, and each costs a pass over
    them (the few solved before the bound reaches the best flow; a sort of all of them cost 29 us of 754)."""
    i = -1
    v = best
    for j in range(cheap.shape[0]):
        if cheap[j] < v:
            v = cheap[j]
            i = j
    if i >= 0:
        cheap[i] = math.inf
    return i


@njit(cache=True)
def _cheap_bounds(L: int, room: np.ndarray, alpha: np.ndarray, beta: np.ndarray, unions: np.ndarray,
                  union_size: np.ndarray, succ: np.ndarray, here: np.ndarray, harmed: np.ndarray, full: int,
                  most_spare: int) -> np.ndarray:
    """Row m, union i: `ending_flows`' cheap bound of union i with spare = m (math.inf where it needs more end
    places than the agents less m), every row in one pass over the unions: the rows differ only in the harmed
    places of F with no route into F where not every agent may end, whose terms row m > 0 takes back (exactly,
    where the costs are integral; else within rounding, which moves only where the search for the best flow
    stops, not the flow it finds)."""
    agents = 0
    for y in range(L):
        agents += here[y]
    n = unions.shape[0]
    G = succ.shape[0]
    out_any = np.zeros(L, np.int64)
    for y in range(L):
        for g in range(G):
            out_any[y] |= succ[g, y]
    cheap = np.empty((most_spare + 1, n))
    low_bits = (1 << L) - 1
    for i in range(n):
        f = unions[i] | full
        v = 0.0
        closed = 0  # the harmed places of F with no route into F where not every agent may end: spare ones may
        b = f & low_bits
        while b != 0:  # the places of F, lowest first
            y = _lowest(b)
            b &= b - 1
            v += room[y] * alpha[y]
            if out_any[y] & f == 0:
                ends_here = 0
                for g in range(G):
                    if succ[g, y] & ~f == 0:
                        ends_here = agents
                if harmed[y] and ends_here < agents:
                    closed |= 1 << y
                x = room[y] + here[y] - ends_here
                if x > 0:
                    v += x * beta[y]
        cheap[0, i] = math.inf if union_size[i] > agents else v
        for m in range(1, most_spare + 1):
            w = v
            c = closed
            while c != 0:
                y = _lowest(c)
                c &= c - 1
                x = room[y] + here[y]
                w -= max(0, x) * beta[y] - max(0, x - min(agents, m)) * beta[y]
            cheap[m, i] = math.inf if union_size[i] > agents - m else w
    return cheap


@njit(cache=True)
def ending_flows(L: int, rs: np.ndarray, rt: np.ndarray, rcost: np.ndarray, room: np.ndarray, alpha: np.ndarray,
                 done_lo: np.ndarray, done_ends: np.ndarray, done_possible: bool, unions: np.ndarray, full: int,
                 cheap: np.ndarray, succ: np.ndarray, here: np.ndarray, harmed: np.ndarray, done_harmed: np.ndarray,
                 spare: int, above: float, work: tuple, first: int) -> tuple[float, float, int]:
    """(done, stuck, the union of the least stuck flow): lower bounds on the least cost of the flows
    (`_ending_flow`) that end the mission done (entries at least done_lo, the agents ending where done_ends) and
    stuck (for each candidate union F of the places the agents may end next to, given as bit masks with the fewest
    end places that make it, with `full`, the places already at their caps: every place of F entered up to its cap;
    the agents ending where, for some group, every route leads into F; the least over the unions). A union needing
    more end places than there are agents is skipped. With `spare`, at most that many agents end instead where
    harmed (for done: where done_harmed, damaged), the union made by the others. math.inf where none is possible.

    Each candidate has a cheap bound first (`cheap`, from `_cheap_bounds`: every entry at least alpha of its place;
    in a place of F with no route into F, each entry, and each agent there now, but the agents that may end there
    (all of them where every route of some group leads into F, `spare` where harmed), followed by a move out of it,
    at least beta); the candidates are solved in the order of it, no further than the best flow found (the stuck
    bound is then exact, or `above` where it is more: the caller takes the least of the two), and done only if its
    cheap bound is below the stuck one (else the cheap bound is returned: min(done, stuck) is the same).

    None of what follows changes the bound, only how soon it is found: the least over the unions does not depend
    on the order they are solved in, and a union is left out only where its flow could not be below the best.
    Union `first` (the best of the row before, -1: none) is solved before the others, and a stuck flow stops as
    soon as its cost is sure to reach the best found (`_least_cost_flow`'s cutoff). A union whose agents cannot all
    end is not solved: each ends where it may (or, `spare` of them, where harmed), either there now or after an
    entry, at most the place's room of them. `work` holds the flows' arrays (`_workspace`); `cheap` is used up
    (its entries made math.inf)."""
    n = unions.shape[0]
    G = succ.shape[0]
    agents = 0
    for y in range(L):
        agents += here[y]
    best = above
    lo = np.zeros(L, np.int64)
    ends = np.zeros(L, np.bool_)
    seen = np.empty(n, np.int64)
    nseen = 0
    found = first
    while True:
        if first >= 0 and cheap[first] < best:
            i = first  # solved first: the best union of the row before (a low `best` early stops the others soon)
            cheap[i] = math.inf
        else:
            i = _cheapest(cheap, best)
            if i < 0:
                break
        first = -1
        f = unions[i] | full
        dup = False
        for j in range(nseen):
            if seen[j] == f:
                dup = True
                break
        if dup:
            continue
        seen[nseen] = f
        nseen += 1
        anywhere = False
        arrive = 0  # the most agents that can end where they may: those there now and the entries left there
        hurt = 0  # and where harmed
        for x in range(L):
            ok = False
            for g in range(G):
                if succ[g, x] & ~f == 0:
                    ok = True
            ends[x] = ok
            anywhere = anywhere or ok
            lo[x] = room[x] if (f >> x) & 1 else 0
            if ok:
                arrive += here[x] + room[x]
            elif harmed[x]:
                hurt += here[x] + room[x]
        if not anywhere and spare == 0 or arrive + min(spare, hurt) < agents:
            continue  # the flow does not fit: every agent ends somewhere
        v = _flow_in(work, L, rs, rt, rcost, room, lo, ends, here, harmed, spare, best)
        if v < best:
            best = v
            found = i
    done = math.inf
    if done_possible:
        done = 0.0
        for y in range(L):
            done += done_lo[y] * alpha[y]
        if done < best:
            done = _flow_in(work, L, rs, rt, rcost, room, done_lo, done_ends, here, done_harmed, spare, math.inf)
    return done, best, found


@njit(cache=True)
def ending_bounds(L: int, rs: np.ndarray, rt: np.ndarray, rcost: np.ndarray, state: np.ndarray, cap_var: np.ndarray,
                  cap: np.ndarray, need_var: np.ndarray, need: np.ndarray, alpha: np.ndarray, beta: np.ndarray,
                  done_ends: np.ndarray, done_possible: bool, unions: np.ndarray, union_size: np.ndarray,
                  succ: np.ndarray, here: np.ndarray, harmed: np.ndarray, done_harmed: np.ndarray,
                  most_spare: int) -> np.ndarray:
    """`ending_flows` for spare = 0, 1, ..., most_spare at once, from a state: row m is (done, stuck) with at most m
    agents damaged. A location's room is its cap less the visits in state[cap_var] (BIG where cap_var < 0), its
    entries needed for done need less state[need_var] (none where need_var < 0); a need beyond the room makes done
    impossible."""
    room = np.empty(L, np.int64)
    lo = np.zeros(L, np.int64)
    possible = done_possible
    for y in range(L):
        room[y] = BIG if cap_var[y] < 0 else max(0, cap[y] - state[cap_var[y]])
        if need_var[y] >= 0:
            v = need[y] - state[need_var[y]]
            if v > 0:
                if v > room[y]:
                    possible = False
                lo[y] = min(v, room[y])
    agents = 0
    for y in range(L):
        agents += here[y]
    full = 0
    for y in range(L):
        if room[y] == 0:
            full |= 1 << y
    cheap = _cheap_bounds(L, room, alpha, beta, unions, union_size, succ, here, harmed, full, most_spare)
    out = np.empty((most_spare + 1, 2))
    work = _workspace(L, rs.shape[0])
    first = -1  # the union of the least stuck flow in the row before
    for m in range(most_spare + 1):
        if m > agents:
            out[m, 0] = out[m - 1, 0]
            out[m, 1] = out[m - 1, 1]
            continue
        # with agents damaged, only below the bound with fewer: the caller's fewer[m] is made non-increasing
        above = math.inf if m == 0 else min(out[m - 1, 0], out[m - 1, 1])
        d, b, first = ending_flows(L, rs, rt, rcost, room, alpha, lo, done_ends, possible, unions, full, cheap[m],
                                   succ, here, harmed, done_harmed, m, above, work, first)
        out[m, 0] = d
        out[m, 1] = b
    return out
