"""The stochastic engine's hot paths rewritten for speed (amarlc.search.stochastic: `_Graph.expand`, `_greedy_graph`,
`_policy` restricted to what the root's kept choices reach) against their plain versions (the code as it was, kept
here as the reference): on the graphs the search explores for random small missions with damage and map A with
damage, every expansion, greedy graph and policy is the same, to the bit. A front's vertices and the selected policy depend on
them (a different tie-break is a different optimal policy, and other masks)."""

from __future__ import annotations

import math
import random

from test_search_damage import _scale, _write

from amarlc import pipeline
from amarlc.ir.formula import Atom
from amarlc.options import CompileOptions
from amarlc.search import stochastic
from amarlc.search.damage import Stochastic

INF = math.inf


def _reference_greedy_graph(g, root: int) -> tuple[list[int], list[int]]:
    """`_greedy_graph` as it was (without its backups: every state it meets is backed up already)."""
    order: list[int] = []
    tips: list[int] = []
    seen = {root}
    stack = [(root, 0)]
    while stack:
        i, k = stack[-1]
        cs = g.choices[i]
        if cs is None:
            tips.append(i)
            stack.pop()
            continue
        outs = cs[g.best[i]][2] if cs else ()
        if k < len(outs):
            stack[-1] = (i, k + 1)
            j = outs[k][1]
            if j not in seen:
                seen.add(j)
                stack.append((j, 0))
            continue
        stack.pop()
        order.append(i)
    return order, tips


def _reference_policy(g, root: int) -> dict:
    """`_policy`'s choices as they were: ranks over every explored state."""
    bound = g.hi
    n = len(g.keys)
    rank = [INF] * n
    keeps: list[list[int]] = [[] for _ in range(n)]
    fallback = [-1] * n
    for i in range(n):
        cs = g.choices[i]
        if cs is None:
            continue
        if not cs:
            if g.obj.target(g.keys[i]):
                rank[i] = 0
            continue
        qs = [g.q(i, c, bound) for c in cs]
        best = min(qs)
        fallback[i] = qs.index(best)
        tol = 1e-9 * max(1.0, abs(best)) if not math.isinf(best) else 0.0
        keeps[i] = [k for k, q in enumerate(qs) if q == best or abs(q - best) <= tol]
    choice = [-1] * n
    back: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for i in range(n):
        for k in keeps[i]:
            for p, j in g.choices[i][k][2]:
                if p > 0:
                    back[j].append((i, k))
    frontier = [i for i in range(n) if rank[i] == 0]
    depth = 0
    while frontier:
        depth += 1
        nxt = []
        for j in frontier:
            for i, k in back[j]:
                if rank[i] == INF:
                    rank[i], choice[i] = depth, k
                    nxt.append(i)
        frontier = nxt
    policy = {}
    seen = {root}
    todo = [root]
    while todo:
        i = todo.pop()
        cs = g.choices[i]
        if not cs:
            continue
        k = choice[i] if choice[i] >= 0 else max(fallback[i], 0)
        policy[g.keys[i]] = cs[k][0]
        for _, j in cs[k][2]:
            if j not in seen:
                seen.add(j)
                todo.append(j)
    return policy


def _graphs(tmp_path, seeds):
    """For each seed (and map A with damage, "map A"), the graph a least battery until the mission is over explores
    (a budget small enough that some stop before they settle), its root, and the seed."""
    for seed in [*seeds, "map A"]:
        folder = tmp_path / str(seed)
        folder.mkdir()
        path = _scale().map_a_damage(folder) if seed == "map A" else _write(folder, seed)
        prepared = pipeline.prepare(path, CompileOptions(engine="search", pictures=False, masks=False))
        search = prepared.source.search_input()[0]
        st = Stochastic(search.problem, search.problem.encoded)
        objective = st.cost("battery", Atom("end"))
        budget = random.Random(seed).choice([40, 200, 5_000])
        if seed == "map A":  # a front's weighted sum: the probability of failing and the battery (as front.py's)
            model, stuck, over = st.model, st.model.labels["stuck"], st.over_bounds("battery")[0]

            def reward(action, s, outcomes):
                return 0.03 * model.reward("battery", action, s) + 0.75 * sum(p for p, t in outcomes if stuck(t))

            objective = stochastic.Objective("cost", objective.target, lambda s: 0.03 * over(s), "", reward)
            budget = 1_500
        graphs = []
        real = stochastic._Graph

        class Keep(real):  # the graph `solve` made, kept for the comparison
            def __init__(self, *a, **k):
                super().__init__(*a, **k)
                graphs.append(self)

        stochastic._Graph = Keep
        try:
            stochastic.solve(st.model, objective, budget, decided=lambda lo, hi: True)
        except stochastic.Budget:
            pass
        finally:
            stochastic._Graph = real
        yield graphs[0], 0, seed


def _reference_choices(g, i: int) -> list:
    """An expanded state's choices as `_Graph.expand` made them: (action, reward, ((p, successor's id), ...))."""
    s = g.keys[i]
    return [(a, stochastic._reward(g.model, g.obj, a, s, outcomes), tuple((p, g.ids[t]) for p, t in outcomes))
            for a, outcomes in g.model.expand(s)]


def test_the_rewritten_expansion_greedy_graph_and_policy_are_the_plain_ones(tmp_path):
    compared = 0
    for g, root, seed in _graphs(tmp_path, range(8)):
        parents = [[] for _ in g.keys]
        for i, cs in enumerate(g.choices):
            if not cs:
                continue
            assert cs == _reference_choices(g, i), (seed, i)
            for _, _, outs in cs:
                for _, j in outs:
                    parents[j].append(i)
            compared += 1
        assert [sorted(p) for p in parents] == [sorted(p) for p in g.parents], seed
        for i, cs in enumerate(g.choices):  # every expanded state backed up once: no backup inside the walks
            if cs and g.best[i] < 0:
                g.backup(i)
        assert stochastic._greedy_graph(g, root) == _reference_greedy_graph(g, root), seed
        assert stochastic._policy(g, root)[0] == _reference_policy(g, root), seed
    assert compared > 1000, compared
