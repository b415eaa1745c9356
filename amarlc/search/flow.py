"""Least-cost runs of patrol missions as minimum-cost flows, exact, in milliseconds.

For a team of agents of one type whose target is "every location in N visited at least n_v times"
(caps bounding the visits, some locations where no agent may end), only how often each route is
taken matters: costs add up per move, counters only add, and the order of the moves changes
neither (amarlc.search.problem). A choice of route multiplicities is the union of the agents' walks
exactly when it is a flow (each location left as often as entered, give or take the agents that
start or end there) that is connected to the agents' starts. So the least cost over all runs is a
minimum-cost flow problem, with a connectivity condition:

* the flow relaxation (lower bounds n_v and caps on the entries, one unit per agent from its start
  to an allowed end) is a network problem: its optimum is integral, found by successive shortest
  paths over exact fractions;
* when its optimum is connected to the starts it is a union of walks (an Euler tour through a
  super node cuts it into one walk per agent), hence optimal among runs;
* when a part of it is not, every run must enter that part from outside: branch on the route
  that does (a lower bound of 1), best first. The first connected optimum popped is optimal.

The engine uses this method where it applies and A* (amarlc.search.kernel) elsewhere.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from fractions import Fraction

from amarlc.diagnostics import UnsupportedError
from amarlc.ir.cond import AgentCount, And, Cond, MissionDone, Truth, Visited
from amarlc.search.problem import MoveInfo, Problem

MAX_BRANCHES = 2000  # flow problems solved before the method gives up (A* then answers)
INF = None  # an unbounded capacity


@dataclass(frozen=True)
class Patrol:
    """A target in the flow method's form: visits needed per location, caps, where no agent may end."""

    needs: dict[str, int]
    caps: dict[str, int]
    no_end: frozenset[str]


def patrol_form(problem: Problem, target: Cond) -> Patrol:
    """The target as a Patrol, or UnsupportedError when it is not of that form."""
    mission = problem.mission
    d = mission.domain
    if len({a.type for a in d.agents}) != 1:
        raise UnsupportedError("agents of several types (their routes cost differently)")
    agents = set(problem.agents)
    needs: dict[str, int] = {}
    no_end: set[str] = set()

    def walk(c: Cond) -> None:
        if isinstance(c, Truth) and c.value:
            return
        if isinstance(c, MissionDone):
            walk(mission.done_condition)
        elif isinstance(c, And):
            for a in c.args:
                walk(a)
        elif isinstance(c, Visited):
            needs[c.location] = max(needs.get(c.location, 0), c.at_least)
        elif (isinstance(c, AgentCount) and c.what == "at" and set(c.agents) == agents and c.op in ("<=", "=")
              and c.n == 0):
            no_end.update(c.locations)
        else:
            raise UnsupportedError("targets other than visits and where no agent may end")

    walk(target)
    highs = dict(zip(problem.counters, problem.counter_high))
    for loc, n in needs.items():
        if loc not in highs or n > highs[loc]:
            raise UnsupportedError("visits beyond what the model counts")
    return Patrol(needs, dict(mission.caps), frozenset(no_end))


@dataclass(frozen=True)
class FlowRun:
    """One walk per agent (move indices into Problem.moves, in order) and the flow's exact cost."""

    walks: tuple[tuple[int, ...], ...]
    cost: Fraction
    branches: int


class _Network:
    """Successive shortest paths on a small network with exact costs (lower bounds handled by supplies)."""

    def __init__(self, n: int):
        self.n = n
        self.head: list[int] = []
        self.cap: list[int | None] = []
        self.cost: list[Fraction] = []
        self.adj: list[list[int]] = [[] for _ in range(n)]
        self.supply = [0] * n

    def arc(self, u: int, v: int, cost: Fraction, low: int = 0, high: int | None = INF) -> int:
        """An arc u -> v; returns its index (its reverse is index + 1)."""
        if low:
            self.supply[u] -= low
            self.supply[v] += low
        k = len(self.head)
        self.head += [v, u]
        self.cap += [None if high is None else high - low, 0]
        self.cost += [cost, -cost]
        self.adj[u].append(k)
        self.adj[v].append(k + 1)
        return k

    def solve(self) -> list[int] | None:
        """Flow per arc (beyond its lower bound) meeting every supply, least cost; None if infeasible."""
        n = self.n
        s, t = n, n + 1
        self.adj += [[], []]
        total = 0
        for v, b in enumerate(self.supply):
            if b > 0:
                self.arc(s, v, Fraction(0), 0, b)
                total += b
            elif b < 0:
                self.arc(v, t, Fraction(0), 0, -b)
        flow = [0] * len(self.head)
        potential = [Fraction(0)] * (n + 2)
        sent = 0
        while sent < total:
            dist: list[Fraction | None] = [None] * (n + 2)
            back = [-1] * (n + 2)
            dist[s] = Fraction(0)
            queue = [(Fraction(0), s)]
            while queue:
                du, u = heapq.heappop(queue)
                if du != dist[u]:
                    continue
                for k in self.adj[u]:
                    residual = self.cap[k] if k % 2 == 0 else flow[k - 1]
                    if k % 2 == 0 and residual is not None:
                        residual -= flow[k]
                    if residual is not None and residual <= 0:
                        continue
                    v = self.head[k]
                    nd = du + self.cost[k] + potential[u] - potential[v]
                    if dist[v] is None or nd < dist[v]:
                        dist[v] = nd
                        back[v] = k
                        heapq.heappush(queue, (nd, v))
            if dist[t] is None:
                return None
            reached = max(x for x in dist if x is not None)
            for v in range(n + 2):
                potential[v] += dist[v] if dist[v] is not None else reached
            # the bottleneck along the path
            amount = total - sent
            v = t
            while v != s:
                k = back[v]
                residual = self.cap[k] if k % 2 == 0 else flow[k - 1]
                if k % 2 == 0 and residual is not None:
                    residual -= flow[k]
                if residual is not None:
                    amount = min(amount, residual)
                v = self.head[k ^ 1]
            v = t
            while v != s:
                k = back[v]
                if k % 2 == 0:
                    flow[k] += amount
                else:
                    flow[k - 1] -= amount
                v = self.head[k ^ 1]
            sent += amount
        return flow


def _repair(problem: Problem, patrol: Patrol, costs: list[Fraction], mult: list[int], starts: list[int],
            index: dict[str, int]) -> list[int] | None:
    """A flow made connected: each part not connected to the starts joined by the cheapest round trip
    from the connected part (which keeps every balance); None when that exceeds a cap."""
    locs = problem.locations
    L = len(locs)
    inf = None
    dist: list[list[Fraction | None]] = [[inf] * L for _ in range(L)]
    via: list[list[int]] = [[-1] * L for _ in range(L)]  # first move of a cheapest path
    for v in range(L):
        dist[v][v] = Fraction(0)
    for k, m in enumerate(problem.moves):
        if m.agent != 0:
            continue
        a, b = index[m.source], index[m.target]
        if dist[a][b] is None or costs[k] < dist[a][b]:
            dist[a][b], via[a][b] = costs[k], k
    for w in range(L):  # Floyd-Warshall, keeping each path's first move
        for a in range(L):
            if dist[a][w] is None:
                continue
            for b in range(L):
                if dist[w][b] is not None and (dist[a][b] is None or dist[a][w] + dist[w][b] < dist[a][b]):
                    dist[a][b], via[a][b] = dist[a][w] + dist[w][b], via[a][w]
    mult = list(mult)
    for _ in range(L):
        _, outside = _decompose(problem, mult, starts, index, walks=False)
        if not outside:
            break
        connected = _connected(problem, mult, starts, index)
        best = None
        for sv in connected:
            for c in (index[loc] for loc in outside):
                if dist[sv][c] is None or dist[c][sv] is None:
                    continue
                total = dist[sv][c] + dist[c][sv]
                if best is None or total < best[0]:
                    best = (total, sv, c)
        if best is None:
            return None
        _, sv, c = best
        for a, b in ((sv, c), (c, sv)):
            while a != b:
                k = via[a][b]
                mult[k] += 1
                a = index[problem.moves[k].target]
    for loc, cap in patrol.caps.items():
        entries = sum(n for k, n in enumerate(mult) if n and problem.moves[k].target == loc)
        if entries > cap:
            return None
    return mult


def _connected(problem: Problem, mult: list[int], starts: list[int], index: dict[str, int]) -> list[int]:
    adjacent: dict[int, set[int]] = {v: set() for v in range(len(problem.locations))}
    for k, n in enumerate(mult):
        if n:
            m = problem.moves[k]
            adjacent[index[m.source]].add(index[m.target])
            adjacent[index[m.target]].add(index[m.source])
    seen = set(starts)
    todo = list(starts)
    while todo:
        v = todo.pop()
        for w in adjacent[v] - seen:
            seen.add(w)
            todo.append(w)
    return sorted(seen)


def least_flow(problem: Problem, patrol: Patrol, costs: list[Fraction],
               real: list[Fraction] | None = None) -> FlowRun | None:
    """The least-cost run for the per-move costs (None: no run meets the target). `real`: the costs without
    a tie-breaking weight per move; a connected run whose real cost meets the least real bound still open
    is optimal for them (ties among such runs are then not broken by fewer moves)."""
    real = costs if real is None else real
    incumbent: tuple[Fraction, list[int]] | None = None
    d = problem.mission.domain
    locs = problem.locations
    index = {loc: i for i, loc in enumerate(locs)}
    L = len(locs)
    starts = [index[d.agents[a].start] for a in range(len(problem.agents))]
    ends_allowed = [loc not in patrol.no_end for loc in locs]
    root: tuple[tuple[int, int], ...] = ()  # (move index, lower bound) forced by branching
    queue: list[tuple[Fraction, int, tuple]] = []
    counter = 0
    first = _solve(problem, patrol, costs, starts, ends_allowed, index, L, dict(root))
    if first is None:
        return None
    heapq.heappush(queue, (first[0], counter, root, first))
    branches = 1
    def real_cost(mult: list[int]) -> Fraction:
        return sum((real[k] * n for k, n in enumerate(mult) if n), Fraction(0))

    while queue:
        cost, _, forced, (value, mult) = heapq.heappop(queue)
        if incumbent is not None and incumbent[0] <= real_cost(mult):
            walks, _ = _decompose(problem, incumbent[1], starts, index)
            return FlowRun(walks, sum((costs[k] * n for k, n in enumerate(incumbent[1])), Fraction(0)), branches)
        walks, outside = _decompose(problem, mult, starts, index)
        if walks is not None:
            return FlowRun(walks, value, branches)
        repaired = _repair(problem, patrol, costs, mult, starts, index)
        if repaired is not None and (incumbent is None or real_cost(repaired) < incumbent[0]):
            incumbent = (real_cost(repaired), repaired)
            if incumbent[0] <= real_cost(mult):  # the repair cost nothing real: optimal
                walks, _ = _decompose(problem, repaired, starts, index)
                return FlowRun(walks, sum((costs[k] * n for k, n in enumerate(repaired)), Fraction(0)), branches)
        # every run enters this part from outside through one of these routes
        entering = [k for k, m in enumerate(problem.moves)
                    if m.target in outside and m.source not in outside and dict(forced).get(k, 0) < 1]
        for k in entering:
            if branches >= MAX_BRANCHES:
                raise UnsupportedError(f"the flow method needed more than {MAX_BRANCHES} branches")
            child = dict(forced)
            child[k] = 1
            solved = _solve(problem, patrol, costs, starts, ends_allowed, index, L, child)
            branches += 1
            if solved is not None:
                counter += 1
                heapq.heappush(queue, (solved[0], counter, tuple(sorted(child.items())), solved))
    if incumbent is not None:
        walks, _ = _decompose(problem, incumbent[1], starts, index)
        return FlowRun(walks, sum((costs[k] * n for k, n in enumerate(incumbent[1])), Fraction(0)), branches)
    return None


def _solve(problem: Problem, patrol: Patrol, costs: list[Fraction], starts: list[int], ends_allowed: list[bool],
           index: dict[str, int], L: int, forced: dict[int, int]) -> tuple[Fraction, list[int]] | None:
    """The flow relaxation: nodes v_in = v, v_out = L + v, sink 2L. Returns (cost, multiplicity per move)."""
    net = _Network(2 * L + 1)
    sink = 2 * L
    for v in starts:
        net.supply[L + v] += 1
    net.supply[sink] -= len(starts)
    for loc, v in index.items():
        need = patrol.needs.get(loc, 0)
        cap = patrol.caps.get(loc)
        if cap is not None and cap < need:
            return None
        net.arc(v, L + v, Fraction(0), need, cap)
        if ends_allowed[v]:
            net.arc(L + v, sink, Fraction(0))
    move_arc = []
    for k, m in enumerate(problem.moves):
        if m.agent != 0:
            continue  # one type: agent 0's moves stand for every agent's
        move_arc.append((k, net.arc(L + index[m.source], index[m.target], costs[k], forced.get(k, 0))))
    flow = net.solve()
    if flow is None:
        return None
    mult = {k: flow[arc] + forced.get(k, 0) for k, arc in move_arc}
    value = sum((costs[k] * n for k, n in mult.items()), Fraction(0))
    return value, [mult.get(k, 0) for k in range(len(problem.moves))]


def _decompose(problem: Problem, mult: list[int], starts: list[int], index: dict[str, int], walks: bool = True):
    """Walks per agent from the route multiplicities, or (None, locations not connected to any start);
    walks=False: only the connectivity, (None, those locations)."""
    locs = problem.locations
    out: dict[int, list[int]] = {v: [] for v in range(len(locs))}
    balance = [0] * len(locs)
    for k, n in enumerate(mult):
        m = problem.moves[k]
        for _ in range(n):
            out[index[m.source]].append(k)
        balance[index[m.source]] += n
        balance[index[m.target]] -= n
    # connectivity to the starts (undirected over used routes)
    adjacent: dict[int, set[int]] = {v: set() for v in range(len(locs))}
    for k, n in enumerate(mult):
        if n:
            m = problem.moves[k]
            a, b = index[m.source], index[m.target]
            adjacent[a].add(b)
            adjacent[b].add(a)
    seen = set(starts)
    todo = list(starts)
    while todo:
        v = todo.pop()
        for w in adjacent[v]:
            if w not in seen:
                seen.add(w)
                todo.append(w)
    used = {v for v in adjacent if adjacent[v]}
    if not used <= seen:
        return None, {locs[v] for v in used - seen}
    if not walks:
        return None, set()
    # ends: balance[v] = (times left) - (times entered) = starts(v) - ends(v)
    ends: list[int] = []
    for v in range(len(locs)):
        e = starts.count(v) - balance[v]
        ends += [v] * e
    # Hierholzer on the graph with a super node X (-1): X -> start per agent, end -> X per end
    succ: dict[int, list[tuple[int, int]]] = {v: [(index[problem.moves[k].target], k) for k in out[v]]
                                               for v in range(len(locs))}
    for v in ends:
        succ[v].append((-1, -1))
    succ[-1] = [(v, -2) for v in reversed(starts)]
    stack = [(-1, -3)]
    circuit: list[tuple[int, int]] = []
    while stack:
        v, via = stack[-1]
        if succ[v]:
            stack.append(succ[v].pop())
        else:
            circuit.append(stack.pop())
    circuit.reverse()
    # cut at X: each piece X -> start ... end -> X is one agent's walk
    walks_at: dict[int, list[tuple[int, ...]]] = {}
    piece: list[int] = []
    begin = None
    for v, via in circuit[1:]:
        if via == -2:
            begin, piece = v, []
        elif via == -1:
            walks_at.setdefault(begin, []).append(tuple(piece))
        else:
            piece.append(via)
    walks = []
    for a, s in enumerate(starts):
        moves = walks_at[s].pop()
        walks.append(tuple(_as_agent(problem, k, a) for k in moves))
    return tuple(walks), set()


def _as_agent(problem: Problem, k: int, agent: int) -> int:
    """Agent 0's move k, made by another agent of the same type."""
    m: MoveInfo = problem.moves[k]
    if agent == m.agent:
        return k
    return next(i for i, x in enumerate(problem.moves) if x.agent == agent and x.route == m.route)


__all__ = ["FlowRun", "Patrol", "least_flow", "patrol_form"]
