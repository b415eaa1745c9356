"""Pattern databases for a stochastic front's bounds: the least expected weighted cost until the mission is over plus
a penalty for ending it without completing it, in a small abstract MDP solved once by backward induction.

amarlc.search.damage.Stochastic.over_pattern bounds one cost until the mission is over, which a policy that gives the
mission up early makes small; a front's weighted sum (amarlc.synthesis.front: fail x P(stuck) + sum of k x cost) and
its lexicographic corner (the least cost among the policies that complete with the greatest probability) pay for
giving up. `penalised_pattern` is the same abstraction with that payment: the abstract controller may end the mission
at no cost where it could be complete, and at the penalty where it could only be stuck. `lexicographic_bound` turns
it into a lower bound of the corner's cost (a Lagrangian relaxation of its probability constraint).
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np
from numba import njit

from amarlc.search.damage import PATTERN_STATES, Stochastic
from amarlc.search.explicit import State


def penalised_pattern(st: Stochastic, weights: dict[str, float], penalties: Sequence[float], per_move: float = 0.0,
                      size: int | None = None, memo: dict | None = None) -> list[Callable[[State], float]] | None:
    """Per penalty l, a lower bound W_l(s) on the least expected sum of k x `structure` (`weights`: structure -> k,
    k >= 0) until the mission is over, plus l if it is over without being complete, over the policies that end it
    with probability 1; None where over_pattern's assumptions fail (a move not counted under a cap, `agents may stop`,
    negative costs, a group whose agents differ in their routes or where they may end) or it does not fit `size`.

    The abstract MDP is over_pattern's (amarlc.search.damage: every agent's code exact, the visits of a few locations
    exact and of the others only their total R; a move pays the real move's weighted reward, plus `per_move`, and
    has the real outcomes, undamaged or damaged, counting the visit), with one difference: where the controller may
    end the mission, it pays 0 if the abstract state could be complete (every location kept has the visits the done
    condition needs, R at least the others' needs summed, no agent where the done condition lets it not be) and l if
    it could only be stuck; it may also go on moving. The locations kept are `_pattern`'s. The bound of a state that
    is over already is what ending there costs; the search never asks it (such a state is its target, worth 0).

    Why it is admissible: map a real state to its abstract one. Every real move enabled is enabled in the abstract
    state with the same reward and outcomes mapped to the abstract successors (over_pattern's argument); a real state
    that is complete maps to one that could be complete (its conditions are necessary ones of done), and a real state
    that is stuck maps to one that could be stuck, where the abstract controller may end for at most what the real
    run pays there (0 or l). So every real policy that ends the mission is simulated by an abstract policy that pays
    at most as much on every run, and the abstract optimum, exact by backward induction (every abstract move counts a
    visit: the MDP is acyclic), is at most the real one from every state."""
    size = PATTERN_STATES if size is None else size
    p = st.problem
    model = st.model
    L = len(p.locations)
    if "stop" in model.actions or st.finite_runs() is not None or "done" not in p.conditions:
        return None
    if any(k < 0 for k in weights.values()) or any(lam < 0 for lam in penalties) or per_move < 0:
        return None
    cost = np.full(len(p.moves), float(per_move))
    for name, k in weights.items():
        if k:
            cost += k * np.array([float(p.quantity(m, name)) for m in p.moves])
    if any(c < 0 for c in cost):
        return None
    from amarlc.search.engine import forbidden_ends
    from amarlc.search.problem import conjunctive_needs

    done_cond = p.conditions["done"]
    needs = conjunctive_needs(done_cond)
    forbidden = forbidden_ends(done_cond)
    caps = p.mission.caps
    index = {n: i for i, n in enumerate(model.names)}
    targets = sorted({p.locations.index(m.target) for m in p.moves})
    var = {}
    for y in targets:
        c = st.encoded.counters.get(p.locations[y])
        if c is None or not c.capped or p.locations[y] not in caps:
            return None
        var[y] = index[c.variable]
    if any(n > 0 and p.locations.index(loc) not in var for loc, n in needs.items() if loc in p.locations):
        return None
    cap = {y: caps[p.locations[y]] for y in targets}
    need = {y: min(needs.get(p.locations[y], 0), cap[y]) for y in targets}
    agent_at = {a: i for i, a in enumerate(p.agents)}
    groups = st._agents
    order: list[int] = []
    for slots, counted, agents in groups:
        idx = [agent_at[a] for a in agents]
        kinds = {(frozenset((m.source, m.target, float(cost[k]), float(m.attributes.damage)) for k, m in
                            enumerate(p.moves) if m.agent == i),
                  frozenset(loc for loc, who in forbidden.items() if p.agents[i] in who)) for i in idx}
        if len(kinds) > 1:
            return None
        order.extend(idx)
    A = len(order)
    if sorted(order) != list(range(len(p.agents))):
        return None
    C = 2 * L
    zone = {p.locations.index(loc) for loc in forbidden if loc in p.locations}
    pattern = _pattern(p, cost, targets, cap, C ** A, size, zone)
    if pattern is None:
        return None
    rest = [y for y in targets if y not in pattern]
    r_max = sum(cap[y] for y in rest)
    radix = [cap[y] + 1 for y in pattern] + [r_max + 1]
    strides = [math.prod(radix[:k]) for k in range(len(radix))]
    NC = math.prod(radix)
    NA = C ** A
    cid = np.arange(NC, dtype=np.int64)
    counts = [(cid // strides[k]) % radix[k] for k in range(len(radix))]
    R = counts[-1]
    aid = np.arange(NA, dtype=np.int64)
    codes = [(aid // C ** a) % C for a in range(A)]
    pos = {y: k for k, y in enumerate(pattern)}
    done_visits = R >= sum(need[y] for y in rest)
    for k, y in enumerate(pattern):
        done_visits &= counts[k] >= need[y]
    placed_ok = np.ones(NA, bool)
    for a in range(A):
        for loc, who in forbidden.items():
            if p.agents[a] in who and loc in p.locations:
                x = p.locations.index(loc)
                placed_ok &= (codes[a] != x) & (codes[a] != x + L)
    complete = placed_ok[:, None] & done_visits[None, :]
    moves = [(k, m.agent, p.locations.index(m.source), p.locations.index(m.target)) for k, m in enumerate(p.moves)]
    rows_at = {(a, x): aid[codes[a] == x] for a in range(A) for x in range(L)}
    stuck = np.ones((NA, NC), bool)
    led = np.zeros((NA, len(rest)), bool)
    for _, a, x, y in moves:
        if y in pos:
            stuck[rows_at[(a, x)]] &= (counts[pos[y]] >= cap[y])[None, :]
        else:
            led[rows_at[(a, x)], rest.index(y)] = True
    filled = led.astype(np.int64) @ np.array([cap[y] for y in rest], np.int64)
    stuck &= R[None, :] >= filled[:, None]
    del led
    open_to = {y: (counts[pos[y]] < cap[y]) if y in pos else (R < r_max) for y in targets}
    inc = {y: strides[pos[y]] if y in pos else strides[-1] for y in targets}
    layer = sum(counts)
    top = int(layer.max())
    layers = [cid[layer == t] for t in range(top + 1)]
    steps = []  # per move: its agent's rows, the shift of its code, damage, cost
    for k, a, x, y in moves:
        steps.append((rows_at[(a, x)], (y - x) * C ** a, (y + L - x) * C ** a, float(p.moves[k].attributes.damage),
                      float(cost[k]), y))
    mult = [NC * C ** a for a in range(A)]
    group_slots = [(slots, counted) for slots, counted, _ in groups]
    pvars = [var[y] for y in pattern]
    rvars = [var[y] for y in rest]
    pcaps = [cap[y] for y in pattern]

    kept = list(zip(pvars, pcaps, strides))  # per location kept: its variable, its cap, its stride
    known: dict[State, int] = {} if memo is None else memo.setdefault(tuple(pattern), {})

    def index_of(s: State) -> int:
        i = known.get(s)
        if i is not None:
            return i
        i = 0
        for v, top_count, stride in kept:
            x = s[v]
            i += (x if x < top_count else top_count) * stride
        r = 0
        for v in rvars:
            r += s[v]
        i += (r if r < r_max else r_max) * strides[-1]
        a = 0
        for slots, counted in group_slots:
            if counted:
                found = sorted([c for c in range(min(C, len(slots))) for _ in range(s[slots[c]])])
            else:
                found = sorted([s[j] for j in slots])
            for c in found:
                i += c * mult[order[a]]  # the group's agents are interchangeable: its codes sorted
                a += 1
        known[s] = i
        return i

    # per move: its agent's stride in a row id, where it stands, the shifts of its row undamaged and damaged after,
    # damage, cost, and the column step of the visit it counts (rows: the agents' codes; columns: the counts)
    targets_row = {y: n for n, y in enumerate(targets)}
    plan = np.array([(C ** a, x, (y - x) * C ** a, (y + L - x) * C ** a, inc[y], targets_row[y]) for _, a, x, y in
                     moves], dtype=np.int64).reshape(len(moves), 6)
    damage = np.array([d for _, _, _, d, _, _ in steps], dtype=float)
    paid = np.array([c for _, _, _, _, c, _ in steps], dtype=float)
    # per layer t and target y (row t x len(targets) + y): the layer's columns where y has a visit left, in order
    opened = [cols[open_to[y][cols]] for cols in layers for y in targets]
    columns = np.concatenate(opened).astype(np.int64)
    starts = np.cumsum([0] + [len(cols) for cols in opened]).astype(np.int64)
    out = []
    for lam in penalties:
        V = np.where(complete, 0.0, np.where(stuck, float(lam), math.inf))
        _induct(V, columns, starts, len(targets), plan, damage, paid, C)
        table = V.reshape(-1)
        bound = (lambda item: lambda s: item(index_of(s)))(table.item)  # (a float, without numpy's scalar)
        bound.moves = top  # the most moves a run makes from the initial state (each counts a visit)
        bound.pattern = tuple(p.locations[y] for y in pattern)
        out.append(bound)
    return out


@njit(cache=True)
def _induct(V: np.ndarray, columns: np.ndarray, starts: np.ndarray, targets: int, plan: np.ndarray,
            damage: np.ndarray, paid: np.ndarray, C: int) -> None:
    """The backward induction of `penalised_pattern` in place: V holds the cost of ending in every abstract state
    (row: the agents' codes, column: the counts); layer by layer from the last but one (the counts summing to t),
    each state takes the least of ending and of every move's expected successor value plus its cost, the moves in
    order, over the layer's columns where the move's target has a visit left (`columns[starts[t x targets + y]:
    starts[t x targets + y + 1]]`), with numpy's arithmetic ((1 - d) x undamaged + d x damaged, then + cost; NaN
    kept as np.minimum keeps it): the same values as its array form, without an array per move."""
    rows = V.shape[0]
    for t in range((starts.shape[0] - 1) // targets - 2, -1, -1):
        for m in range(plan.shape[0]):
            stride, x, up, hurt, step, target = plan[m]
            d = damage[m]
            c = paid[m]
            cell = t * targets + target
            for row in range(rows // C):  # the rows where the move's agent stands at x (its code's digit)
                r = (row // stride) * stride * C + x * stride + row % stride
                for k in range(starts[cell], starts[cell + 1]):
                    n = columns[k]
                    q = V[r + up, n + step]
                    if d > 0:
                        q = (1.0 - d) * q + d * V[r + hurt, n + step]
                    q += c
                    if q < V[r, n] or q != q:
                        V[r, n] = q


def _pattern(p, cost: np.ndarray, targets: list[int], cap: dict[int, int], agents_size: int, size: int,
             zone: set[int]) -> list[int] | None:
    """The locations whose visits the abstraction keeps: first those where the done condition lets no agent end
    (an agent damaged on its way there ends the mission's chance of completing: kept exactly, the abstraction
    cannot count their visits elsewhere), then the dearest to enter (ties: the lowest index), as many as fit in
    `size` abstract states with the agents' codes (`agents_size`); None if not even the total of the visits fits."""
    entry = {y: min((float(cost[k]) for k, m in enumerate(p.moves) if p.locations.index(m.target) == y),
                    default=0.0) for y in targets}
    ranked = sorted(targets, key=lambda y: (y not in zone, -entry[y], y))
    chosen: list[int] = []
    for y in ranked:
        rest = sum(cap[z] for z in targets if z not in chosen and z != y)
        n = agents_size * (rest + 1) * math.prod(cap[z] + 1 for z in chosen + [y])
        if n > size:
            break
        chosen.append(y)
    if agents_size * (sum(cap[z] for z in targets if z not in chosen) + 1) * math.prod(
            cap[z] + 1 for z in chosen) > size:
        return None
    return sorted(chosen)


def lexicographic_bound(table: Callable[[State], float], penalty: float, completes: Callable[[State], float],
                        slack: float) -> Callable[[State], float]:
    """A lower bound of the least expected cost among the policies that complete the mission with probability at
    least completes(s) - slack from s: W_l(s) - l x (1 - completes(s) + slack), with W_l a penalised bound
    (`penalised_pattern`, penalty l). Why: such a policy's expected cost is its expected cost plus l x P(not
    complete), less l x P(not complete); the first is at least W_l(s), and P(not complete) is at most
    1 - completes(s) + slack (a Lagrangian relaxation of the probability constraint: any l >= 0 gives a bound, a
    large one the cost of completing as likely as the abstraction allows)."""

    def bound(s: State) -> float:
        return table(s) - penalty * (1.0 - completes(s) + slack)

    return bound


__all__ = ["lexicographic_bound", "penalised_pattern"]
