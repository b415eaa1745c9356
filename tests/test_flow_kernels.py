"""The flow bounds' compiled kernels (amarlc.search.placements.ending_bounds: cheap bounds in one pass, the unions
taken cheapest first, flows stopped at the best found, a residual network grouped by tail) against a plain
reference of what they compute, with none of those shortcuts: every union's least-cost flow solved in full by
successive shortest paths (Bellman-Ford over a list of arcs), the stuck bound the least of them, the done bound as
`ending_flows` defines it. On random networks (integral costs: equal with ==; costs with fractions: within 1e-9,
the shortest paths may be found in another order) and on the calls over_bound makes in every state of two small
patrols whose model Storm builds."""

from __future__ import annotations

import math
import random

import numpy as np

from amarlc.search import placements
from test_search_over_stuck import _patrol, _states

BIG = placements.BIG


def _flow(L, rs, rt, rcost, room, lo, ends, here, harmed, spare) -> float:
    """placements._ending_flow's network, solved in full: successive shortest paths, Bellman-Ford on all arcs."""
    arcs = []  # [tail, head, residual capacity, cost]; arc 2i + 1 is arc 2i's reverse

    def arc(a, b, cap, cost=0.0):
        arcs.extend([[a, b, cap, cost], [b, a, 0, -cost]])

    agents = sum(here)
    for a, b, c in zip(rs, rt, rcost):
        arc(L + a, b, BIG, c)
    for y in range(L):
        arc(y, L + y, room[y] - lo[y])
        if lo[y] > 0:
            arc(y, 2 * L + 2, lo[y])
        if here[y] + lo[y] > 0:
            arc(2 * L + 1, L + y, here[y] + lo[y])
        if ends[y]:
            arc(L + y, 2 * L, BIG)
        if spare > 0 and harmed[y]:
            arc(L + y, 2 * L + 3, BIG)
    arc(2 * L, 2 * L + 2, agents)
    if spare > 0:
        arc(2 * L + 3, 2 * L, spare)
    source, sink, need = 2 * L + 1, 2 * L + 2, sum(lo) + agents
    total, flow = 0.0, 0
    while flow < need:
        dist = [math.inf] * (2 * L + 4)
        prev = [-1] * (2 * L + 4)
        dist[source] = 0.0
        for _ in range(2 * L + 4):
            changed = False
            for i, (a, b, cap, cost) in enumerate(arcs):
                if cap > 0 and dist[a] + cost < dist[b] - 1e-12:
                    dist[b], prev[b], changed = dist[a] + cost, i, True
            if not changed:
                break
        if dist[sink] == math.inf:
            return math.inf
        path, v = [], sink
        while v != source:
            path.append(prev[v])
            v = arcs[prev[v]][0]
        f = min([need - flow] + [arcs[i][2] for i in path])
        for i in path:
            arcs[i][2] -= f
            arcs[i ^ 1][2] += f
        flow += f
        total += f * dist[sink]
    return total


def _reference(L, rs, rt, rcost, state, cap_var, cap, need_var, need, alpha, beta, done_ends, done_possible,
               unions, union_size, succ, here, harmed, done_harmed, most_spare) -> np.ndarray:
    """What ending_bounds returns, from its docstrings: per row m, (done, stuck) with stuck the least over every
    union (no pruning) and `above`, done the flow where its cheap bound is below stuck, else that bound."""
    room = [BIG if cap_var[y] < 0 else max(0, int(cap[y] - state[cap_var[y]])) for y in range(L)]
    lo = [0] * L
    possible = bool(done_possible)
    for y in range(L):
        if need_var[y] >= 0 and need[y] - state[need_var[y]] > 0:
            v = int(need[y] - state[need_var[y]])
            possible = possible and v <= room[y]
            lo[y] = min(v, room[y])
    full = sum(1 << y for y in range(L) if room[y] == 0)
    agents = int(sum(here))
    out = np.empty((most_spare + 1, 2))
    for m in range(most_spare + 1):
        if m > agents:
            out[m] = out[m - 1]
            continue
        stuck = math.inf if m == 0 else min(out[m - 1])
        for u, size in zip(unions.tolist(), union_size.tolist()):
            if size > agents - m:
                continue
            f = u | full
            ends = [any(int(succ[g, x]) & ~f == 0 for g in range(succ.shape[0])) for x in range(L)]
            if not any(ends) and m == 0:
                continue
            stuck = min(stuck, _flow(L, rs, rt, rcost, room, [room[x] if f >> x & 1 else 0 for x in range(L)],
                                     ends, here, harmed, m))
        done = math.inf
        if possible:
            done = sum(lo[y] * alpha[y] for y in range(L))
            if done < stuck:
                done = _flow(L, rs, rt, rcost, room, lo, done_ends, here, done_harmed, m)
        out[m] = done, stuck
    return out


def _random_call(rng: random.Random, fractions: bool) -> tuple:
    """ending_bounds' arguments on a random network of 3-5 places (some uncapped), 2-4 agents, one or two groups
    of routes, random unions of capped places."""
    L = rng.randint(3, 5)
    pairs = sorted({(a, b) for a in range(L) for b in range(L) if a != b and rng.random() < 0.5})
    if not pairs:
        pairs = [(0, 1), (1, 0)]
    rcost = [rng.randint(1, 4) + (rng.choice([0.0, 0.1, 0.25, 1 / 3]) if fractions else 0.0) for _ in pairs]
    alpha = [min([c for (_, b), c in zip(pairs, rcost) if b == y] or [0.0]) for y in range(L)]
    beta = [min([c for (a, _), c in zip(pairs, rcost) if a == y] or [0.0]) for y in range(L)]
    capped = [rng.random() < 0.85 for _ in range(L)]
    outside = 1 << (L + 1)
    succ = np.zeros((rng.randint(1, 2), L), dtype=np.int64)
    for g in range(succ.shape[0]):
        for a, b in pairs:
            if g == 0 or rng.random() < 0.7:
                succ[g, a] |= (1 << b) if capped[b] else outside
    state = [rng.randint(0, 3) for _ in range(L)]
    cap_var = [y if capped[y] else -1 for y in range(L)]
    cap = [rng.randint(0, 3) for _ in range(L)]
    need_var = [y if capped[y] and rng.random() < 0.6 else -1 for y in range(L)]
    need = [rng.randint(0, 4) for _ in range(L)]
    agents = rng.randint(2, 4)
    here = [0] * L
    for _ in range(agents):
        here[rng.randrange(L)] += 1
    bits = [y for y in range(L) if capped[y]]
    unions = sorted({sum(1 << y for y in bits if rng.random() < 0.4) for _ in range(rng.randint(1, 8))})
    union_size = [rng.randint(0, agents + 1) for _ in unions]
    done_ends = [rng.random() < 0.7 for _ in range(L)]
    harmed = [rng.random() < 0.4 for _ in range(L)]
    i64 = lambda xs: np.array(xs, dtype=np.int64)  # noqa: E731
    return (L, i64([a for a, _ in pairs]), i64([b for _, b in pairs]), np.array(rcost, dtype=float), i64(state),
            i64(cap_var), i64(cap), i64(need_var), i64(need), np.array(alpha), np.array(beta), np.array(done_ends),
            rng.random() < 0.8, i64(unions), i64(union_size), succ, i64(here), np.array(harmed),
            np.array(harmed) & np.array(done_ends), 2)


def test_the_flow_kernels_are_the_reference_on_random_networks():
    rng = random.Random(11)
    finite = 0
    for trial in range(600):
        fractions = trial % 4 == 3
        call = _random_call(rng, fractions)
        got, want = placements.ending_bounds(*call), _reference(*call)
        if fractions:
            assert np.allclose(got, want, rtol=1e-9, atol=1e-9), (call, got, want)
        else:
            assert (got == want).all(), (call, got, want)
        finite += int(np.isfinite(want).sum())
    assert finite > 1200, finite  # most rows have a finite done or stuck bound: the flows are solved, not skipped


def test_the_flow_kernels_are_the_reference_in_every_state_of_small_patrols(tmp_path, monkeypatch):
    """over_bound's calls of ending_bounds in every state Storm builds of a ring of 5 with 3 robots and of 6 with 2
    (visits 1 to 2, damage on the hot routes), each answer equal to the reference's."""
    calls = []
    kernel = placements.ending_bounds

    def recording(*args):
        out = kernel(*args)
        calls.append((args, out))
        return out

    monkeypatch.setattr(placements, "ending_bounds", recording)
    for n, k in ((5, 3), (6, 2)):
        folder = tmp_path / f"{n}x{k}"
        folder.mkdir()
        st, states = _states(_patrol(folder, n, k, 1, 2, "0.3"))
        bound = st.over_bound("battery", standing=True)
        for state, _ in states():
            bound(state)
    assert len(calls) > 500, len(calls)
    for args, out in random.Random(5).sample(calls, 400):
        assert (out == _reference(*args)).all(), (args, out)
