"""The stochastic engine's view of a mission whose routes can damage an agent: the generated model explored state
by state (amarlc.search.explicit), targets read from the model's own labels, and the admissible heuristics of
amarlc.search.stochastic computed from the deterministic relaxation (the canonical graph of
amarlc.search.problem, damage ignored)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from operator import itemgetter
from typing import Callable

import numpy as np

from amarlc.diagnostics import UnsupportedError
from amarlc.encode.layout import EncodedModel
from amarlc.ir.cond import AgentCount, Cond, walk
from amarlc.ir.formula import And as FAnd
from amarlc.ir.formula import Atom, Const, Formula, Implies
from amarlc.ir.formula import Not as FNot
from amarlc.ir.formula import Or as FOr
from amarlc.search.explicit import Explicit, State, compile_model, quotient
from amarlc.search.problem import Problem
from amarlc.search.stochastic import Objective

COMPILED_PLACEMENTS = 1_000  # over_bound's loops over this many placements or more run compiled (numba: its import
# and cache cost a second and 100 MB, more than numpy's loops save on a small team)
SHORTLIST = 48  # placements over_bound weighs first where the agents stand (the cheapest wherever they stand)
SPARE_FLOWS = 2  # over_bound's flows with at most this many agents damaged (beyond: only their damaging moves; the
# binomial weight of three damage events is a few thousandths on the patrols)
FLOW_SIZE = 96  # over_bound's flows for every state, for teams of 2 or more agents with agents x locations at most
# this: one agent closes the patrol without them (within 1,500 expansions, less than the compiled flows' import); on
# the patrol 12 x 6 (72) R2 alone takes 30.6 s of CPU with them, 42 s without, 12 x 8 (96) 37.5 s with them and more
# than 200 s without (load 2-3). Beyond, up to REFINE_SIZE, they are the search's `refine` instead: taken only for the
# greedy graph left when an open search stops (stochastic._refined, at most REFINE_STATES states; 12 x 6 without
# them: 1,680 states in 1.4 s, its lower end from 35.27 to 43.66)
REFINE_SIZE = 200
PATTERN_STATES = 3_000_000  # the pattern database's abstract states at most (over_pattern: 0.2 s of CPU a million)


@dataclass(eq=False)
class Stochastic:
    """A mission with damage: its relaxation (for heuristics) and its model (to search)."""

    problem: Problem
    encoded: EncodedModel

    @cached_property
    def model(self) -> Explicit:
        """The generated model, as its quotient by the agents' codes nothing tells apart (amarlc.search.explicit)."""
        return quotient(compile_model(self.encoded.ir), self.encoded.groups, len(self.problem.locations))

    @cached_property
    def _counters(self) -> list[tuple[int, int]]:
        """Per counter of the relaxation: the model variable that holds it, and the most the relaxation counts."""
        index = {n: i for i, n in enumerate(self.model.names)}
        return [(index[self.encoded.counters[loc].variable], high)
                for loc, high in zip(self.problem.counters, self.problem.counter_high)]

    @cached_property
    def _agents(self) -> list[tuple[list[int], bool, tuple[str, ...]]]:
        """Per agent group: its variables, whether it is counted, its agents."""
        index = {n: i for i, n in enumerate(self.model.names)}
        return [([index[v] for v in g.variables], g.counted, g.agents) for g in self.encoded.groups]

    @cached_property
    def _table_rows(self) -> dict[int, tuple[np.ndarray, list[list[float]]]]:
        """Each table `table_value` has read, as lists, by its id (the table kept with them, so the id stays its)."""
        return {}

    def table_value(self, table: np.ndarray, s: State) -> float:
        """The relaxation's table summed over the counters at the state's counts (each clipped to the table's
        highest), in the counters' order: on the table's rows as lists, numpy's scalar indexing being most of the
        cost of a bound that asks it of every state met."""
        known = self._table_rows.get(id(table))
        if known is None or known[0] is not table:
            known = self._table_rows[id(table)] = (table, table.tolist())
        total = 0
        for row, (i, high) in zip(known[1], self._counters):
            v = s[i]
            total += row[v if v < high else high]
        return float(total)

    def condition(self, f: Formula) -> Cond:
        return self.problem.target_condition(f)

    def target(self, f: Formula) -> Callable[[State], bool]:
        """A state formula over the model's labels as a function of a state."""
        labels = self.model.labels
        if isinstance(f, Const):
            return (lambda s: True) if f.value else (lambda s: False)
        if isinstance(f, Atom):
            if f.label not in labels:
                raise UnsupportedError(f'the label "{f.label}"')
            return labels[f.label]
        if isinstance(f, FNot):
            a = self.target(f.arg)
            return lambda s: not a(s)
        if isinstance(f, (FAnd, FOr)):
            parts = [self.target(x) for x in f.args]
            if isinstance(f, FAnd):
                return lambda s: all(p(s) for p in parts)
            return lambda s: any(p(s) for p in parts)
        if isinstance(f, Implies):
            a, b = self.target(f.left), self.target(f.right)
            return lambda s: (not a(s)) or b(s)
        raise UnsupportedError(f"the state formula {type(f).__name__}")

    def _relaxed(self, f: Formula) -> bool:
        """Whether the relaxation bounds a target: it reads no damage and no 'stuck'/'end' (which damage reaches)."""
        def atoms(x: Formula):
            if isinstance(x, Atom):
                yield x.label
            for a in getattr(x, "args", ()) or ():
                yield from atoms(a)
            for name in ("arg", "left", "right"):
                if hasattr(x, name) and isinstance(getattr(x, name), Formula):
                    yield from atoms(getattr(x, name))
        if any(a in ("stuck", "end") for a in atoms(f)):
            return False
        cond = self.condition(f)
        return not any(isinstance(c, AgentCount) and c.what == "damaged" for c in walk(cond))

    def probability(self, f: Formula) -> Objective:
        """The greatest probability of reaching f: upper bounds from the moves whose damage makes f impossible."""
        target = self.target(f)
        if not self._relaxed(f):
            return Objective("prob", target, lambda s: 1.0)
        from amarlc.search.engine import forbidden_ends, heuristic_table

        cond = self.condition(f)
        forbidden = forbidden_ends(cond)
        p = self.problem
        cost = np.zeros(len(p.moves))
        for k, m in enumerate(p.moves):
            d = float(m.attributes.damage)
            if d > 0 and p.agents[m.agent] in forbidden.get(m.target, set()):
                cost[k] = math.inf if d >= 1 else -math.log1p(-d)
        table = heuristic_table(p, cost, cond)
        entries = self._entries(cost, cond, forbidden)
        # the last agent that can move: any damage stops the mission where it is, so every damaging move is
        # fatal but the one that makes T hold (its arrival counts): the table over all of them, less the dearest
        risky = np.array([math.inf if float(m.attributes.damage) >= 1 else -math.log1p(-float(m.attributes.damage))
                          for m in p.moves])
        last_table = heuristic_table(p, risky, cond)
        last_slack = float(max(risky, default=0.0))
        L = len(p.locations)
        dead_codes = {}
        for g, (slots, counted, agents) in enumerate(self._agents):
            dead = [loc for loc, who in forbidden.items() if set(agents) & who]
            dead_codes[g] = {p.locations.index(loc) + L for loc in dead}

        wanted = self._wanted(cond)
        last = self._last_agent(risky, last_table, forbidden, wanted) if last_slack < math.inf else None
        room = self._room(forbidden, wanted)

        def heuristic(s: State) -> float:
            for g, (slots, counted, _) in enumerate(self._agents):
                codes = dead_codes[g]
                if not codes:
                    continue
                if counted:
                    if any(s[slots[c]] for c in codes if c < len(slots)):
                        return 0.0
                elif any(s[i] in codes for i in slots):
                    return 0.0
            active = self._active(s)
            if active == 0 and any(s[i] < n for i, n in wanted):
                return 0.0  # no agent can move, and a visit T needs is not made: T is never reached
            if room is not None and not room(s):
                return 0.0
            h = max(self.table_value(table, s), self._entry_cost(entries, s))
            if last is not None and active == 1:
                h = max(h, last(s))
            return math.exp(-h) if h < math.inf else 0.0

        return Objective("prob", target, heuristic, guide=self.moves_to_go(cond))

    def _last_agent(self, risky: np.ndarray, table: np.ndarray, forbidden: dict[str, set[str]],
                    wanted: list[tuple[int, int]]) -> Callable[[State], float]:
        """With one agent left undamaged: a lower bound on the total of -log(1 - d) over its moves to T, the one
        that makes T reachable excepted.

        Why: any damage then stops every move; the mission can end well only if T can be reached without a move
        after it (the undamaged twin could too: then that move was the last), so an optimal policy is a path whose
        every damaging move but the last must succeed. Over a path, the bound charges each needed arrival at y the
        cheapest entry into y (alpha), each departure after a needed visit the least extra (beta), as the A* table
        does (`table`), and, per region the agent may not end in (connected over routes) that it stands in or
        must enter for a visit, its first exit the least extra of a move out of it beyond those (each charge is
        at most the move's own cost, and the charged moves are distinct). The last move cannot end in such a
        region; it is charged at most alpha of its target if that still needs a visit, beta of its source if that
        does, and its region's exit charge if it can be that region's first exit (when the agent stands in the
        region: only if every visit needed outside it is at the move's target); the largest such charge is taken
        off. At least the table less the dearest damaging move (each charge is within the move's cost)."""
        from amarlc.search.engine import entry_costs

        p = self.problem
        L = len(p.locations)
        alpha, beta = entry_costs(p, risky)
        groups = self._agents
        agent_group = {a: g for g, (_, _, agents) in enumerate(groups) for a in agents}
        loc_of = {i: p.locations.index(loc) for (i, _), loc in zip(self._counters, p.counters)}
        wanted_at = [(i, n, loc_of[i]) for i, n in wanted]
        per_group = []
        for g, (_, _, agents) in enumerate(groups):
            zone = {p.locations.index(loc) for loc, who in forbidden.items() if set(agents) <= who}
            moves = [(p.locations.index(m.source), p.locations.index(m.target), float(risky[k]))
                     for k, m in enumerate(p.moves) if agent_group.get(p.agents[m.agent]) == g]
            region = [-1] * L
            regions: list[set[int]] = []
            for x in sorted(zone):
                if region[x] >= 0:
                    continue
                part, todo = {x}, [x]
                while todo:
                    u = todo.pop()
                    for a, b, _ in moves:
                        for v, w in ((a, b), (b, a)):
                            if v == u and w in zone and w not in part:
                                part.add(w)
                                todo.append(w)
                for y in part:
                    region[y] = len(regions)
                regions.append(part)
            extra = [max(0.0, min((c - alpha[b] - beta[a] for a, b, c in moves if region[a] == r and region[b] != r),
                                  default=0.0)) for r in range(len(regions))]
            finals = [(a, b, region[a] if region[a] >= 0 and region[b] != region[a] else -1) for a, b, _ in moves
                      if b not in zone]
            per_group.append((region, regions, extra, finals))
        memo: dict[tuple, float] = {}

        def bound(s: State) -> float:
            for g, (slots, counted, _) in enumerate(groups):
                if counted:
                    x = next((c for c in range(min(L, len(slots))) if s[slots[c]]), -1)
                else:
                    x = next((s[i] for i in slots if s[i] < L), -1)
                if x >= 0:
                    break
            else:
                return 0.0
            needy = frozenset(y for i, n, y in wanted_at if s[i] < n)
            key = (g, x, needy)
            off = memo.get(key)
            if off is None:
                region, regions, extra, finals = per_group[g]
                charged = {r for r in range(len(regions)) if r == region[x] or regions[r] & needy}
                exits = sum(extra[r] for r in charged)
                slack = 0.0
                for a, b, r in finals:
                    charge = (alpha[b] if b in needy else 0.0) + (beta[a] if a in needy else 0.0)
                    if r in charged and (r != region[x] or needy - regions[r] <= {b}):
                        charge += extra[r]
                    slack = max(slack, charge)
                off = memo[key] = exits - slack
            return self.table_value(table, s) + off

        return bound

    def _room(self, forbidden: dict[str, set[str]], wanted: list[tuple[int, int]]) -> Callable[[State], bool] | None:
        """Whether the visits T still needs fit under the visit caps (False: T is never reached; None: no location
        is capped). Each arrival at v is a move from a neighbour u by an undamaged agent that stands at u now or
        arrives there later, and a capped u takes at most cap - visits more arrivals: v's missing visits are at most
        the sum over the sources of its routes of that room plus the undamaged agents there. Each arrival at v is
        followed by a departure unless its agent ends at v (at most the undamaged agents allowed to end there), and
        each departure is an arrival at a target of v's routes: the missing visits plus the undamaged agents at v,
        less those, are at most the room of those targets. Damage only stops agents, so this holds on every run,
        whatever happens."""
        p = self.problem
        L = len(p.locations)
        index = {n: i for i, n in enumerate(self.model.names)}
        counters = self.encoded.counters
        caps = p.mission.caps
        cap_of: list[tuple[int, int] | None] = []
        for loc in p.locations:
            c = counters.get(loc)
            cap_of.append((index[c.variable], caps[loc]) if c is not None and c.capped and loc in caps else None)
        if not any(cap_of):
            return None
        sources: list[set[int]] = [set() for _ in range(L)]
        targets: list[set[int]] = [set() for _ in range(L)]
        for m in p.moves:
            a, b = p.locations.index(m.source), p.locations.index(m.target)
            sources[b].add(a)
            targets[a].add(b)
        loc_of = {i: p.locations.index(loc) for (i, _), loc in zip(self._counters, p.counters)}
        groups = self._agents
        barred = [{p.locations.index(loc) for loc, who in forbidden.items() if set(agents) <= who}
                  for _, _, agents in groups]
        INF = 1 << 30
        # per location its cap and counter variable (INF, None where it is not capped); per check: the visits it
        # needs, its location, the sources and the targets of its routes, and the groups whose agents may end there
        room_of = [(INF, None) if cy is None else (cy[1], cy[0]) for cy in cap_of]
        checks = [(i, n, loc_of[i], sorted(sources[loc_of[i]]), sorted(targets[loc_of[i]]),
                   [g for g in range(len(groups)) if loc_of[i] not in barred[g]]) for i, n in wanted]

        def fits(s: State) -> bool:
            # (the same integers as sums over every location's room and agents: the same verdict, in loops)
            at = [0] * L
            undamaged = []  # per group
            for slots, counted, _ in groups:
                n = 0
                for x, k in _placed(s, slots, counted, L):
                    at[x] += k
                    n += k
                undamaged.append(n)
            free = None
            for i, n, v, src, dst, ending in checks:
                missing = n - s[i]
                if missing <= 0:
                    continue
                if free is None:
                    free = [cap if var is None else cap - s[var] for cap, var in room_of]
                arrivals = 0
                for u in src:
                    arrivals += free[u] + at[u]
                if missing > arrivals:
                    return False
                departures = 0
                for w in dst:
                    departures += free[w]
                for g in ending:
                    missing -= undamaged[g]
                if missing + at[v] > departures:
                    return False
            return True

        return fits

    def _wanted(self, cond: Cond) -> list[tuple[int, int]]:
        """The visits every state satisfying cond has: per counter, its model variable and the least count."""
        from amarlc.search.problem import conjunctive_needs

        needs = conjunctive_needs(cond)
        return [(i, min(needs[loc], high)) for (i, high), loc in zip(self._counters, self.problem.counters)
                if needs.get(loc, 0) > 0]

    def moves_to_go(self, cond: Cond) -> Callable[[State], float]:
        """An estimate of the moves still needed to reach cond in the relaxation, to order choices whose bounds tie
        (not a bound: only an order): the visits still needed (the relaxation's table at one per move) plus, for
        the undamaged agent nearest to a location that still needs a visit, the moves before it gets there; and, a
        thousandth of a move per visit already made where the undamaged agents stand, ties go to the least visited
        places (under visit caps, the order that keeps room where it is needed: on the damage patrol it cuts the
        states expanded 100 to 1,000 times against the first choice in the model's order)."""
        from amarlc.search.engine import heuristic_table
        from amarlc.search.problem import conjunctive_needs

        p = self.problem
        L = len(p.locations)
        table = heuristic_table(p, np.ones(len(p.moves)), cond)
        needs = conjunctive_needs(cond)
        wanted = [(i, min(needs[loc], high), p.locations.index(loc)) for (i, high), loc in
                  zip(self._counters, p.counters) if needs.get(loc, 0) > 0]
        groups = self._agents
        agent_group = {a: g for g, (_, _, agents) in enumerate(groups) for a in agents}
        INFD = L + 1
        dist = []  # per group: location -> location -> least moves (BFS over its agents' routes)
        for g in range(len(groups)):
            succ: list[set[int]] = [set() for _ in range(L)]
            for m in p.moves:
                if agent_group.get(p.agents[m.agent]) == g:
                    succ[p.locations.index(m.source)].add(p.locations.index(m.target))
            rows = []
            for x in range(L):
                d = [INFD] * L
                d[x] = 0
                todo = [x]
                for u in todo:
                    for v in succ[u]:
                        if d[v] == INFD:
                            d[v] = d[u] + 1
                            todo.append(v)
                rows.append(d)
            dist.append(rows)

        counter_at = {p.locations.index(loc): i for (i, _), loc in zip(self._counters, p.counters)}
        visit_var = [counter_at.get(x) for x in range(L)]
        def guide(s: State) -> float:
            needy = [y for i, n, y in wanted if s[i] < n]
            h = self.table_value(table, s)
            if not needy:
                return h
            near = INFD
            crowd = 0
            for g, (slots, counted, _) in enumerate(groups):
                rows = dist[g]
                for x, _ in _placed(s, slots, counted, L):
                    near = min(near, min(rows[x][y] for y in needy))
                    crowd += s[visit_var[x]] if visit_var[x] is not None else 0
            return h + max(0, near - 1) + 1e-3 * crowd

        return guide

    def _entries(self, cost: np.ndarray, cond: Cond, forbidden: dict[str, set[str]]) -> list:
        """The regions no agent may end in (connected over routes), each with the counters of its locations that
        the target needs visited, its location codes, and the least cost of entering it from outside: a run that
        must visit a region no agent is in has to enter it, and a damage on entering is fatal."""
        from amarlc.search.problem import conjunctive_needs

        p = self.problem
        zone = {loc for loc, who in forbidden.items() if set(p.agents) <= who}
        needs = conjunctive_needs(cond)
        adjacent: dict[str, set[str]] = {loc: set() for loc in zone}
        for m in p.moves:
            if m.source in zone and m.target in zone:
                adjacent[m.source].add(m.target)
                adjacent[m.target].add(m.source)
        out = []
        left = set(zone)
        while left:
            first = left.pop()
            part, todo = {first}, [first]
            while todo:
                for w in adjacent[todo.pop()] - part:
                    part.add(w)
                    todo.append(w)
            left -= part
            need = [(c, min(needs.get(loc, 0), high)) for c, (loc, high) in
                    enumerate(zip(p.counters, p.counter_high)) if loc in part and needs.get(loc, 0) > 0]
            if not need:
                continue
            enter = min((cost[k] for k, m in enumerate(p.moves) if m.target in part and m.source not in part),
                        default=math.inf)
            codes = {p.locations.index(loc) + st for loc in part for st in (0, len(p.locations))}
            out.append((need, codes, enter))
        return out

    def _active(self, s: State) -> int:
        """The agents not damaged."""
        L = len(self.problem.locations)
        n = 0
        for slots, counted, _ in self._agents:
            n += sum(k for _, k in _placed(s, slots, counted, L))
        return n

    def _entry_cost(self, entries: list, s: State) -> float:
        total = 0.0
        for need, codes, enter in entries:
            if not any(s[self._counters[c][0]] < n for c, n in need):
                continue  # its visits are made
            occupied = False
            for slots, counted, _ in self._agents:
                if counted:
                    occupied = occupied or any(s[slots[c]] for c in codes if c < len(slots))
                else:
                    occupied = occupied or any(s[i] in codes for i in slots)
            if not occupied:
                total += enter
        return total

    def _transition_rewards(self, structure: str) -> None:
        """The engine searches only non-negative transition rewards: anything else is Storm's (UnsupportedError)."""
        rewards = self.model.rewards
        if structure not in rewards:
            raise UnsupportedError(f"the reward structure {structure}")
        if rewards[structure][1]:
            raise UnsupportedError("state rewards")
        if any(v < 0 for items in rewards[structure][0].values() for _, v in items):
            raise UnsupportedError("negative rewards")

    def cost(self, structure: str, f: Formula) -> Objective:
        """The least expected `structure` until f: lower bounds from the relaxation's least cost."""
        target = self.target(f)
        self._transition_rewards(structure)
        if isinstance(f, Atom) and f.label == "end" and structure != "goal":
            heuristic, refine = self.over_bounds(structure)
            return Objective("cost", target, heuristic, structure, refine=refine)
        if not self._relaxed(f):
            return Objective("cost", target, lambda s: 0.0, structure)
        from amarlc.search.engine import heuristic_table

        p = self.problem
        cost = np.array([float(p.quantity(m, structure)) if structure != "goal" else 0.0 for m in p.moves])
        table = heuristic_table(p, cost, self.condition(f))
        return Objective("cost", target, lambda s: self.table_value(table, s), structure)

    def most(self, structure: str, f: Formula) -> Objective:
        """The greatest expected `structure` until f (Rmax [F f]): upper bounds from what can still be collected.

        Storm's value is infinite where some policy misses f with positive probability. When f holds whenever
        the mission is over (f is "end", or a disjunction with it), searched only if every run is finite
        (`finite_runs`): then every policy reaches f surely and there is no end component. For another f (the
        mission complete), the upper bound is infinite until a state is expanded: the search proves the value
        infinite by finding a state over without f that a policy reaches with positive probability (its lower
        bound infinite), or exact once everything a policy may reach is expanded. The bound of a state (f the
        mission over): for every capped location, its visits left times the most a move into it pays apart from
        flags, plus, for every flag variable not yet set, the most a move collecting it pays (such a reward is
        guarded by the flag being unset, and every outcome of the move sets it: it is paid once). Rewards must be
        non-negative transition rewards of moves."""
        from amarlc.ir.expr import Lit, Op, Var

        target = self.target(f)
        self._transition_rewards(structure)
        model = self.model
        if not _covers_end(f):
            return Objective("rmax", target, lambda s: math.inf, structure)
        why = self.finite_runs()
        if why is not None:
            raise UnsupportedError(f"the greatest expected reward when {why}")
        ir = self.encoded.ir
        moves = self.encoded.moves
        structure_ir = next(r for r in ir.rewards if r.name == structure)
        commands: dict[str, list] = {}
        for c in ir.commands:
            commands.setdefault(c.action, []).append(c)

        def sets_true(action: str, name: str) -> bool:
            return all(any(n == name and isinstance(e, Lit) and e.value is True for n, e in u.assignments)
                       for c in commands.get(action, ()) for u in c.updates)

        reset = {n for c in ir.commands for u in c.updates for n, e in u.assignments
                 if not (isinstance(e, Lit) and e.value is True)}
        per_move: dict[str, float] = {}  # action -> what it pays on every visit
        once: dict[tuple[str, str], float] = {}  # (action, flag variable) -> what it pays while the flag is unset
        for item in structure_ir.items:
            v = float(item.value)
            if v < 0:
                raise UnsupportedError("negative rewards")
            if item.action not in moves:
                raise UnsupportedError(f"a reward on the action {item.action} (not a move)")
            g = item.guard
            if (isinstance(g, Op) and g.op == "not" and isinstance(g.args[0], Var) and g.args[0].name not in reset
                    and sets_true(item.action, g.args[0].name)):
                key = (item.action, g.args[0].name)
                once[key] = once.get(key, 0.0) + v
            else:
                per_move[item.action] = per_move.get(item.action, 0.0) + v
        index = {n: i for i, n in enumerate(model.names)}
        caps = self.problem.mission.caps
        per_visit: dict[str, float] = {}
        for action, v in per_move.items():
            loc = moves[action].target
            per_visit[loc] = max(per_visit.get(loc, 0.0), v)
        visits = [(index[self.encoded.counters[loc].variable], caps[loc], v) for loc, v in per_visit.items() if v > 0]
        flags: dict[int, tuple[float, int]] = {}  # flag variable -> what collecting it pays, where it is collected
        locations = self.problem.locations
        for (action, name), v in once.items():
            where = locations.index(moves[action].target)
            flags[index[name]] = (max(flags.get(index[name], (0.0, where))[0], v), where)
        flag_items = sorted((i, v, where) for i, (v, where) in flags.items())
        collect = self._collect_chance()

        def heuristic(s: State) -> float:
            total = 0.0
            for i, cap, v in visits:
                if s[i] < cap:
                    total += (cap - s[i]) * v
            left = [(i, v, where) for i, v, where in flag_items if not s[i]]
            if left:
                chance = collect(s)
                for _, v, where in left:
                    total += v * chance[where]
            return total

        return Objective("rmax", target, heuristic, structure)

    def _collect_chance(self) -> Callable[[State], list[float]]:
        """Per location, an upper bound of the probability that some agent still enters it (and so collects its
        flags): an undamaged agent enters y with probability at most the greatest product of (1 - d) over the moves
        before its last on a path to y (it arrives, damaged or not), every location entered having a visit left
        under its cap; agents' damage is independent, so some agent does with probability at most 1 - the product
        over agents of (1 - that). (For any policy: an agent's chance given everything the others do is at most its
        own bound, and the union of such events is bounded by induction over the agents.) The expected number of
        flags collected is the sum of these probabilities, each flag's at most its location's bound."""
        p = self.problem
        L = len(p.locations)
        caps = p.mission.caps
        index = {n: i for i, n in enumerate(self.model.names)}
        capped = [(p.locations.index(loc), index[c.variable], caps[loc]) for loc, c in self.encoded.counters.items()
                  if c.capped and loc in caps]
        groups = self._agents
        agent_group = {a: g for g, (_, _, agents) in enumerate(groups) for a in agents}
        routes: list[list[list[tuple[int, float]]]] = [[[] for _ in range(L)] for _ in groups]
        for m in p.moves:
            g = agent_group.get(p.agents[m.agent])
            if g is not None:
                x, y = p.locations.index(m.source), p.locations.index(m.target)
                keep = 1.0 - float(m.attributes.damage)
                out = routes[g][x]
                old = next((k for k, (t, _) in enumerate(out) if t == y), None)
                if old is None:
                    out.append((y, keep))
                elif out[old][1] < keep:
                    out[old] = (y, keep)
        cache: dict[tuple[int, int, frozenset], list[float]] = {}

        def enter(g: int, x: int, full: frozenset) -> list[float]:
            key = (g, x, full)
            got = cache.get(key)
            if got is not None:
                return got
            alive = [0.0] * L  # the greatest chance of standing undamaged at each location
            alive[x] = 1.0
            reach = [0.0] * L
            done = [False] * L
            while True:
                u, best = -1, 0.0
                for k in range(L):
                    if not done[k] and alive[k] > best:
                        u, best = k, alive[k]
                if u < 0:
                    break
                done[u] = True
                for y, keep in routes[g][u]:
                    if y in full:
                        continue
                    if best > reach[y]:
                        reach[y] = best
                    if best * keep > alive[y]:
                        alive[y] = best * keep
            cache[key] = reach
            return reach

        places = [i for slots, _, _ in groups for i in slots]
        known: dict[tuple, list[float]] = {}

        def chance(s: State) -> list[float]:
            full = frozenset(x for x, i, cap in capped if s[i] >= cap)
            key = (full, *[s[i] for i in places])
            got = known.get(key)
            if got is not None:
                return got
            miss = [1.0] * L
            for g, (slots, counted, _) in enumerate(groups):
                at = _placed(s, slots, counted, L)
                for x, n in at:
                    reach = enter(g, x, full)
                    for y in range(L):
                        if reach[y] > 0:
                            miss[y] *= (1.0 - reach[y]) ** n
            got = known[key] = [1.0 - m for m in miss]
            return got

        return chance

    def finite_runs(self) -> str | None:
        """Why a run of the model may be infinite (None: every run is finite): every move must enter a location
        with a visit cap and count the visit in each of its outcomes, so that a run makes at most as many moves
        as the caps allow (`stop` and `done` end the mission; `end` only loops once it is over)."""
        caps = self.problem.mission.caps
        counters = self.encoded.counters
        moves = self.encoded.moves
        for c in self.encoded.ir.commands:
            if c.action in ("end", "stop", "done"):
                continue
            m = moves.get(c.action)
            if m is None:
                return f"the action {c.action} is not a move"
            counter = counters.get(m.target)
            if counter is None or not counter.capped or m.target not in caps:
                return f"agents can move through {m.target} without a visit cap (a run may never end)"
            if not all(any(n == counter.variable for n, _ in u.assignments) for u in c.updates):
                return f"a move into {m.target} does not count the visit"
        return None

    def over_bound(self, structure: str, standing: bool = False) -> Callable[[State], float]:
        """A lower bound on the least expected `structure` until the mission is over: `over_bound_parts`'s bound
        for every state (with the flows where agents x locations is at most FLOW_SIZE)."""
        return self.over_bound_parts(structure, standing)[0]

    def _flows_apply(self, size: int | None = None) -> bool:
        """Whether over_bound's flow bounds are built where it weighs where the agents stand: teams of 2 or more
        agents without `agents may stop`, agents x locations at most `size` (FLOW_SIZE: for every state;
        REFINE_SIZE: as the search's refine, `over_bounds`)."""
        agents = len(self.problem.agents)
        return "stop" not in self.model.actions and 2 <= agents and agents * len(self.problem.locations) <= \
            (FLOW_SIZE if size is None else size)

    def over_bound_parts(self, structure: str, standing: bool = False) \
            -> tuple[Callable[[State], float], Callable[[State], float] | None]:
        """Lower bounds on the least expected `structure` until the mission is over (done or stuck), where
        damage can end it early, as (bound, refine): the larger of (1) and (2) below, from phi(s) = min(D(s),
        B(s)), and, with `standing`, the same with the flow bounds (below): the bound itself where agents x
        locations is at most FLOW_SIZE, else (up to REFINE_SIZE) `refine`, taken by the search only for the states
        of its greedy graph when it stops open (`stochastic.Objective.refine`), where it would cost more than it
        guides for every state (0.04-0.5 ms a state on the bench's patrols); refine is None where neither.

        Why it is admissible (for every policy that ends the mission with probability 1; any other is worth
        infinity to Storm; an optimal policy is deterministic): along any run from s, at most K(s) moves can damage
        (each damaging move is charged to an arrival at a capped location, of which cap - visits remain, or to a
        departure from one, of which at most the remaining arrivals plus the undamaged agents there remain:
        `_damage_cover`), each with probability at most d. A run without damage is a run of the deterministic
        relaxation that ends over: either done, which costs at least D(s) (the A* table of the done condition;
        infinite when a damaged agent stands where the done condition lets no agent end), or stuck, in which every
        undamaged agent stands where every route out leads to a location at its visit cap (amarlc's encoding
        enables a move exactly when its agent is there undamaged, the mission not finished and its target below
        its cap), which costs at least B(s): the least, over the places those agents can end in, of the visits
        still missing to fill the caps of every location their routes lead to (the union), each visit costing at
        least the cheapest move into its location, plus, for each location of the union with no route into the
        union ("alone"), the cheapest move out of it per missing visit and per undamaged agent there now, less the
        agents that may end there (each other visit, and each agent there now that does not end there, is followed
        by a move out of it, into a location out of the union: not a visit counted already), plus, for each
        location out of the union with no route into the union ("apart"), the cheapest move out of it per
        undamaged agent there now less the agents that may end there (such an agent leaves, into a location out of
        the union: a move not counted already, and from another place than those of the alone locations, so
        counted once); and a placement where more agents end in a location than stand there now plus its visits
        left (in the union, its missing visits exactly) is impossible, each arrival being a visit. Where the
        agents stand only adds to a placement's cost, so the placements are weighed where they stand in the order
        of their cost anywhere (the SHORTLIST cheapest first; the others only if none of those is below the next
        one's cost anywhere). With `agents may stop`, B = 0. Where the agents stand is weighed only with
        `standing` (the search's bound, `over_bounds`; the front's weighted sums take the bound without it, which
        is cheaper per state: a state's bound is then shared by every state with the same visits); with it, and
        without `agents may stop`, sharp's D and B are the flow bounds of `_ending_flows` instead (D the larger of
        the table and the flow), and phi_1, phi_2 of (2) too (with at most one, two agents ending damaged where a
        damaging move leads; the done table where larger, which counts visits only and so holds with damage;
        phi_m beyond SPARE_FLOWS only its m damaging moves).
        (1) The damage-free run of the policy is followed to its t-th move with probability at least
        (1 - d)^(damaging moves before t), and a move's reward is paid whatever its outcome: the expected cost is
        at least sum_t c_t (1 - d)^(damaging moves before t), least when the (at most K) damaging moves come first
        at the cheapest damaging move's cost (`ordered`). (2) A run on which m more agents are damaged costs at
        least phi_m (done, or the other undamaged agents stuck, m agents free to end damaged where a damaging move
        leads, where the agents stand not counted; and at least m damaging moves), made non-increasing in m; the
        number of damage events is stochastically at most binomial (K, d), so the expected cost is at least
        E[phi_min(N, agents)] (`damaged`)."""
        from itertools import combinations, combinations_with_replacement, product

        from amarlc.search.engine import forbidden_ends, heuristic_table

        p = self.problem
        model = self.model
        L = len(p.locations)
        cost = np.array([float(p.quantity(m, structure)) for m in p.moves])
        done_cond = self.problem.conditions.get("done")
        zero: Callable[[State], float] = lambda s: 0.0  # noqa: E731
        if done_cond is None or any(c < 0 for c in cost):
            return zero, None
        table = heuristic_table(p, cost, done_cond)
        forbidden = forbidden_ends(done_cond)
        index = {n: i for i, n in enumerate(model.names)}
        counters = self.encoded.counters
        # per location code: the variable of its visit counter and the cap (None: not capped, never blocks)
        cap_of: list[tuple[int, int] | None] = []
        caps = p.mission.caps  # the visit caps (a counter's range can be wider: the thesis's share one bound N)
        for loc in p.locations:
            c = counters.get(loc)
            cap_of.append((index[c.variable], caps[loc]) if c is not None and c.capped and loc in caps else None)
        alpha = [math.inf] * L
        for k, m in enumerate(p.moves):
            t = p.locations.index(m.target)
            alpha[t] = min(alpha[t], cost[k])
        beta = np.full(L, math.inf)  # the cheapest move out of each location (0: none)
        out_of: list[set[int]] = [set() for _ in range(L)]  # where any agent's routes from it lead
        for k, m in enumerate(p.moves):
            x = p.locations.index(m.source)
            out_of[x].add(p.locations.index(m.target))
            beta[x] = min(beta[x], cost[k])
        beta[np.isinf(beta)] = 0.0
        harmed = np.zeros(L)  # 1 where an agent can arrive damaged (and stay)
        for m in p.moves:
            if m.attributes.damage > 0:
                harmed[p.locations.index(m.target)] = 1.0
        groups = self._agents
        agent_group = {a: g for g, (_, _, agents) in enumerate(groups) for a in agents}
        succ: list[list[set[int]]] = [[set() for _ in range(L)] for _ in groups]
        for m in p.moves:
            succ[agent_group[p.agents[m.agent]]][p.locations.index(m.source)].add(p.locations.index(m.target))
        may_stop = "stop" in model.actions
        dead = [{p.locations.index(loc) + L for loc, who in forbidden.items() if set(agents) & who}
                for _, _, agents in groups]
        cover, d = self._damage_cover(cap_of)
        if cover and cover[0][0] == "never":
            return zero, None
        survive = 1.0 - d
        # the least the structure charges for a damaging move (its reward is paid whatever the outcome)
        cheapest = min((cost[k] for k, m in enumerate(p.moves) if m.attributes.damage > 0), default=0.0)

        ycap = [(y, cy[0], cy[1], alpha[y] if alpha[y] < math.inf else 0.0) for y, cy in enumerate(cap_of)
                if cy is not None]
        uncapped = np.array([cy is None for cy in cap_of])
        placements: dict[tuple[int, ...], np.ndarray | None] = {}
        leaving: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        adjacency = np.zeros((L, L))  # adjacency[x, y]: some agent has a route from x to y
        for x in range(L):
            adjacency[x, list(out_of[x])] = 1.0
        room_of = [(y, cy[0], cy[1]) for y, cy in enumerate(cap_of) if cy is not None]

        def union_matrix(placed: tuple[int, ...]) -> np.ndarray | None:
            """Per placement of the undamaged agents (groups `placed`) where none of them has a route to an
            uncapped location: the locations their routes lead to, as 0/1 rows (None: too many placements)."""
            if placed not in placements:
                places = [[x for x in range(L) if not any(uncapped[y] for y in succ[g][x])] for g in placed]
                size = 1
                for xs in places:
                    size *= len(xs)
                if len(set(placed)) == 1 and places[0]:  # one group: its placements as multisets
                    size = math.comb(len(places[0]) + len(placed) - 1, len(placed))
                if size > 20000:
                    placements[placed] = None
                else:
                    if len(set(placed)) == 1:
                        combos = [tuple(zip(placed, xs)) for xs in combinations_with_replacement(places[0],
                                                                                                   len(placed))]
                    else:
                        combos = [tuple(zip(placed, xs)) for xs in product(*places)]
                    rows = np.zeros((len(combos), L))
                    ends = np.zeros((len(combos), L))
                    for r, combo in enumerate(combos):
                        for g, x in combo:
                            rows[r, list(succ[g][x])] = 1.0
                            ends[r, x] += 1.0
                    # a location with no route into the union: in the union ("alone"), every visit to it and every
                    # agent there now, but the agents who end there, is followed by a move out of the union; out of
                    # it ("apart"), every agent there now but those who end there makes such a move
                    into = (rows @ adjacency.T) > 0
                    alone = (rows > 0) & ~into
                    apart = (rows == 0) & ~into
                    if len(combos) >= COMPILED_PLACEMENTS:  # the compiled loops read bytes: a fifth of the time
                        placements[placed] = rows.astype(np.uint8)
                        leaving[placed] = (alone.astype(np.uint8), ends.astype(np.uint8), apart.astype(np.uint8))
                    else:
                        placements[placed] = rows
                        leaving[placed] = (alone.astype(float), ends, apart.astype(float))
            return placements[placed]

        # D and B read only the visit counters (and B the undamaged agents' groups): memoised on them
        count_vars = sorted({i for i, _ in self._counters} | {var for _, var, _, _ in ycap})
        done_memo: dict[tuple, float] = {}
        block_memo: dict[tuple, float] = {}

        def blocking(s: State, placed: tuple[int, ...], counts: tuple, spare: int = 0,
                     now: tuple[int, ...] = ()) -> float:
            if may_stop or not placed:
                return 0.0
            key = (placed, counts, spare, now)
            if key not in block_memo:
                block_memo[key] = _blocking(s, placed, counts, spare, now)
            return block_memo[key]

        shortlists: dict[tuple, tuple[np.ndarray, float]] = {}
        visits_left: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}  # per counts: w, missing, room

        def _blocking(s: State, placed: tuple[int, ...], counts: tuple, spare: int, now: tuple[int, ...]) -> float:
            """B(s): the undamaged agents (their groups, `placed`) all blocked somewhere, `spare` other agents
            free to end anywhere (damaged on the way); `now`: how many undamaged agents stand in each location
            (all of them, the spare ones too; empty: where they stand is not used)."""
            left = visits_left.get(counts)
            if left is None:
                w = np.zeros(L)
                missing = np.zeros(L)
                room = np.full(L, math.inf)
                for y, var, high, a in ycap:
                    missing[y] = max(0, high - s[var])
                    w[y] = missing[y] * a
                for y, var, high in room_of:
                    room[y] = max(0, high - s[var])
                left = visits_left[counts] = (w, missing, room)
            w, missing, room = left
            rows = union_matrix(placed)
            if rows is not None and len(rows):
                alone, ends, apart = leaving[placed]
                harm = spare * harmed  # where the spare agents may end, damaged
                # per placement, what it costs wherever the agents stand (their moves into the union, and out of it
                # after each visit to a place of it with no route into it)
                key = (placed, counts, spare)
                short = shortlists.get(key)
                if short is None or not now or spare:
                    anywhere = _loops(len(rows))[0](rows, ends, alone, w, missing, harm, beta)
                    if not now or spare:  # (where they stand is weighed for the undamaged team alone)
                        return float(anywhere.min())
                    if len(anywhere) > SHORTLIST:  # the cheapest placements first: where the agents stand only adds
                        idx = np.argpartition(anywhere, SHORTLIST)[:SHORTLIST + 1]
                        idx = idx[np.argsort(anywhere[idx], kind="stable")]
                        short = shortlists[key] = (idx[:SHORTLIST].astype(np.int32), float(anywhere[idx[SHORTLIST]]))
                    else:
                        short = shortlists[key] = (np.arange(len(anywhere), dtype=np.int32), math.inf)
                here = np.array(now, dtype=float)
                # each agent there now in a place of the union with no route into it, or out of the union in a place
                # with no route into it, but those who end there, moves out of the union once more; the agents that
                # end in a place and are not there now enter it, no more than its visits left (in the union, exactly
                # its missing visits): amarlc.search.placements.standing
                idx, cutoff = short
                standing = _loops(len(rows))[1]
                v = standing(rows, ends, alone, apart, idx, w, missing, room, beta, here)
                # a placement off the shortlist costs at least the cutoff anywhere: the least is v if v is below it
                if v <= cutoff:
                    return v
                return standing(rows, ends, alone, apart, np.arange(len(rows), dtype=np.int32), w, missing, room,
                                beta, here)
            if rows is None:  # too many placements: the dearest single agent's least (a union costs at least that;
                # a location of it with no route into it is left after each visit but by the agents that may end there)
                others = len(placed) - 1
                return max(min((sum(w[y] + (beta[y] * max(missing[y] - others - spare * harmed[y], 0.0)
                                            if not out_of[y] & succ[g][x]
                                            else 0.0) for y in succ[g][x]) for x in range(L)
                                if not any(uncapped[y] for y in succ[g][x])), default=math.inf) for g in placed)
            return math.inf  # no placement where they are all blocked

        flows = self._ending_flows(structure, cap_of, alpha, beta, succ, forbidden, done_cond) \
            if standing and self._flows_apply(max(FLOW_SIZE, REFINE_SIZE)) else None
        eager = flows is not None and self._flows_apply()
        # with the flows for every state, only they weigh where the agents stand: the cheap bound's placements where
        # they stand cost more than the flows (8 x 3: 3.6 s of 8.6 against 1.9 s for the flows), and are less sharp
        weighs = standing and not eager

        # what state_key reads, gathered once: per group, its location variables (counted: the agents per location
        # below L; else one variable an agent) and where a damaged agent makes done impossible; K(s)'s terms
        plan = []
        for g, (slots, counted, _) in enumerate(groups):
            if counted:
                plan.append((g, True, slots[:L], [slots[c] for c in dead[g] if c < len(slots)]))
            else:
                plan.append((g, False, slots, dead[g]))
        k_base = sum(cap_of[y][1] for _, y in cover)
        k_vars = [cap_of[y][0] for _, y in cover]
        k_deps = [y for kind, y in cover if kind == "dep"]
        counts_of = _getter(count_vars)

        def state_key(s: State, weigh: bool) -> tuple:
            """What the bound reads of s: (the undamaged agents' groups, the visit counts, whether a damaged agent
            stands where done is impossible, K(s), with `weigh` the undamaged agents per location, else ())."""
            placed: list[int] = []
            at = [0] * L
            fatal = False
            for g, counted, slots, deadly in plan:
                if counted:
                    for c, i in enumerate(slots):
                        n = s[i]
                        if n:
                            placed.extend([g] * n)
                            at[c] += n
                    if not fatal:
                        for i in deadly:
                            if s[i]:
                                fatal = True
                                break
                else:
                    for i in slots:
                        x = s[i]
                        if x < L:
                            placed.append(g)
                            at[x] += 1
                        elif x in deadly:
                            fatal = True
            k = k_base
            for i in k_vars:
                k -= s[i]
            for y in k_deps:
                k += at[y]
            return tuple(placed), counts_of(s), fatal, k, tuple(at) if weigh else ()

        def cheap_of(s: State, key: tuple) -> float:
            v = bound_memo.get(key)
            if v is None:
                v = bound_memo[key] = _bound(s, *key)
            return v

        def bound(s: State) -> float:
            return cheap_of(s, state_key(s, weighs))

        def sharp(s: State) -> float:
            """The flow bound (`_flow_bound`), where no undamaged agent is left the cheap one (0: nothing moves)."""
            key = state_key(s, True)
            v = sharp_memo.get(key)
            if v is None:
                v = sharp_memo[key] = _flow_bound(s, *key, done_of(s, key[1], key[2])) if key[0] else \
                    cheap_of(s, key[:4] + ((),))
            return v

        bound_memo: dict[tuple, float] = {}
        sharp_memo: dict[tuple, float] = {}

        def done_of(s: State, counts: tuple, fatal: bool) -> float:
            if fatal:
                return math.inf
            done = done_memo.get(counts)
            if done is None:
                done = done_memo[counts] = self.table_value(table, s)
            return done

        def _bound(s: State, placed: tuple[int, ...], counts: tuple, fatal: bool, k: int,
                   now: tuple[int, ...]) -> float:
            done = done_of(s, counts, fatal)
            phi = min(done, blocking(s, placed, counts, 0, now))
            if phi == 0.0:
                return 0.0
            # fewer[m]: a least cost of a run from s on which m more agents are damaged (at least m damaging moves;
            # done, or the other undamaged agents stuck, where the agents stand not counted: the same for every
            # state with these visits), made non-increasing in m
            key = (placed, counts, fatal)
            others = damaged_ends.get(key)
            if others is None:
                others = []
                for m in range(1, len(placed) + 1):
                    rest = len(placed) - m
                    stuck = 0.0 if rest == 0 else min(blocking(s, sub, counts, m)
                                                      for sub in sorted(set(combinations(sorted(placed), rest))))
                    others.append(max(m * cheapest, min(done, stuck)))
                damaged_ends[key] = others
            return _combined(phi, others, k)

        def _flow_bound(s: State, placed: tuple[int, ...], counts: tuple, fatal: bool, k: int,
                        now: tuple[int, ...], done: float) -> float:
            """_bound with the flow bounds (`_ending_flows`) in place of B: phi from the damage-free flows (and the
            done table), fewer[m] for m up to SPARE_FLOWS from the flows in which at most m agents end damaged
            where a damaging move leads (and the done table, which counts visits only: a run with damage too),
            beyond only the m damaging moves."""
            got = flows(s, fatal, now)
            phi = min(max(done, got[0][0]), got[0][1])
            if phi == 0.0:
                return 0.0
            others = [max(m * cheapest, min(max(done, got[m][0]), got[m][1])) if m < len(got) else m * cheapest
                      for m in range(1, len(placed) + 1)]
            return _combined(phi, others, k)

        def _combined(phi: float, others: list[float], k: int) -> float:
            """The larger of (1) and (2) from phi and fewer[1:] = others (made non-increasing)."""
            fewer = [phi]
            for v in others:
                fewer.append(min(fewer[-1], v))
            return max(ordered(phi, k), damaged(tuple(fewer), k))

        damaged_ends: dict[tuple, list[float]] = {}

        damaged_memo: dict[tuple, float] = {}

        def damaged(fewer: tuple[float, ...], k: int) -> float:
            """E[fewer[min(N, n)]] with N binomial (k, d): the damage events of a run are at most its damaging
            moves (k) each damaging with probability at most d, and fewer is non-increasing."""
            key = (fewer, k)
            v = damaged_memo.get(key)
            if v is None:
                n = len(fewer) - 1
                v, left = 0.0, 1.0
                for m in range(min(n, k)):
                    pm = math.comb(k, m) * d ** m * survive ** (k - m)
                    v += pm * fewer[m]
                    left -= pm
                v += max(left, 0.0) * fewer[min(n, k)]
                damaged_memo[key] = v
            return v

        ordered_memo: dict[tuple[float, int], float] = {}

        def ordered(phi: float, k: int) -> float:
            """The least of sum_t c_t (1 - d)^(damaging moves before t) over damage-free runs of cost phi with at
            most k damaging moves, each costing at least `dearest` (see above): the damaging moves first, each at
            `dearest`, the rest after the last."""
            key = (phi, k)
            v = ordered_memo.get(key)
            if v is None:
                if math.isinf(phi):
                    v = phi if survive ** k > 0 else 0.0
                else:
                    v, paid, weight = phi, 0.0, 1.0  # K' = 0: all of phi surely
                    for _ in range(k):
                        paid += cheapest * weight  # the K'-th damaging move, reached without damage so far
                        weight *= survive
                        v = min(v, paid + max(phi - cheapest * (_ + 1), 0.0) * weight)
                        if cheapest * (_ + 1) >= phi:
                            break  # more damaging moves only add to what is paid first
                ordered_memo[key] = v
            return v

        if flows is None:
            return bound, None
        return (sharp, None) if eager else (bound, sharp)

    def _ending_flows(self, structure: str, cap_of: list, alpha: list[float], beta: np.ndarray,
                      succ: list[list[set[int]]],
                      forbidden: dict[str, set[str]], done_cond: Cond):
        """over_bound's flow bounds on a damage-free run's cost until the mission is over, from where the undamaged
        agents stand (amarlc.search.placements.ending_flows): a function (state, fatal, undamaged agents per
        location) -> (done, stuck), or None where they do not apply (more than 60 locations, a move that costs less
        than nothing).

        Why they are lower bounds: a damage-free run is a sequence of moves, each along a route (of some agent),
        each entering its target once (a visit, counted under its cap: amarlc's encoding enables a move only while
        its target is below its cap); so the number of times the run takes each route is a flow: every location is
        left as often as it is entered, give or take the undamaged agents that stand there now and those that end
        there (damaged agents never move again), every location entered at most its visits left. If the run ends
        done, each location is entered at least the visits the done condition still needs (conjunctive needs), and
        no undamaged agent ends where the done condition lets no agent be (a damaged agent standing there: done is
        impossible); if it ends stuck, each agent ends at some x whose every route (of its group) leads to a
        location at its cap, so the union F over the places where agents end of the targets common to every
        group's routes from them is entered up to its caps, and every agent ends where, for some group, every
        route leads into F or to a place already at its cap. The run's cost is then at least the least-cost flow
        of that problem (a network problem: integral, solved exactly), for done, and for stuck the least over the
        unions F of places with as many end places as there are agents at most (more places make a larger
        union). Visits an agent makes in any order are a flow: the order of a run is what the relaxation
        forgets (it may also split into cycles no agent walks), so only cost is kept."""
        from amarlc.search import placements as compiled
        from amarlc.search.problem import conjunctive_needs

        p = self.problem
        L = len(p.locations)
        if L > 60:
            return None
        pair: dict[tuple[int, int], float] = {}
        for m in p.moves:
            c = float(p.quantity(m, structure))
            if c < 0:
                return None
            key = (p.locations.index(m.source), p.locations.index(m.target))
            pair[key] = min(pair.get(key, math.inf), c)
        arcs = sorted(pair)
        rs = np.array([a for a, _ in arcs], dtype=np.int64)
        rt = np.array([b for _, b in arcs], dtype=np.int64)
        rcost = np.array([pair[a] for a in arcs], dtype=float)
        alphas = np.array([a if a < math.inf else 0.0 for a in alpha])
        betas = np.array(beta, dtype=float)
        capped = [cy is not None for cy in cap_of]
        outside = 1 << (L + 1)  # a target with no cap: never full
        masks = np.zeros((len(succ), L), dtype=np.int64)
        for g, rows in enumerate(succ):
            for x in range(L):
                for y in rows[x]:
                    masks[g, x] |= (1 << y) if capped[y] else outside
        # the union's part that every group's routes from x lead to (a place any agent ending at x needs full)
        common = [0] * L
        for x in range(L):
            m = -1
            for g in range(len(succ)):
                m &= int(masks[g, x])
            common[x] = m
        candidates = [x for x in range(L) if not common[x] & outside and any(
            not int(masks[g, x]) & outside for g in range(len(succ)))]
        most = len(p.agents)
        fewest: dict[int, int] = {}  # union -> the fewest end places that make it
        frontier = {0}
        for size in range(1, min(most, len(candidates)) + 1):
            nxt = {u | common[x] for u in frontier for x in candidates} - set(fewest)
            for v in nxt:
                fewest[v] = size
            frontier = nxt
            if len(fewest) > 50_000:
                return None
        fewest[0] = 0  # every agent damaged (`spare`): nothing to fill
        unions = np.array(sorted(fewest), dtype=np.int64)
        union_size = np.array([fewest[u] for u in unions.tolist()], dtype=np.int64)
        index = {n: i for i, n in enumerate(self.model.names)}
        counters = self.encoded.counters
        needs = conjunctive_needs(done_cond)
        high = dict(zip(p.counters, p.counter_high))
        need_of = []  # per location: (its counter variable, the visits done needs) or None
        for loc in p.locations:
            c = counters.get(loc)
            n = min(needs.get(loc, 0), high.get(loc, 0))
            need_of.append((index[c.variable], n) if c is not None and n > 0 else None)
        done_ends = np.array([not set(p.agents) <= forbidden.get(loc, set()) for loc in p.locations])

        harm = np.array([any(m.attributes.damage > 0 and m.target == loc for m in p.moves) for loc in p.locations])
        done_harm = harm & done_ends

        cap_var = np.array([-1 if cy is None else cy[0] for cy in cap_of], dtype=np.int64)
        cap = np.array([0 if cy is None else cy[1] for cy in cap_of], dtype=np.int64)
        need_var = np.array([-1 if ny is None else ny[0] for ny in need_of], dtype=np.int64)
        need = np.array([0 if ny is None else ny[1] for ny in need_of], dtype=np.int64)

        def flows(s: State, fatal: bool, now: tuple[int, ...]) -> list[list[float]]:
            """Rows m = 0..SPARE_FLOWS: (done, stuck) with at most m agents damaged on the way (as lists: Python's
            floats, which the bound's arithmetic takes faster than numpy's scalars, with the same values)."""
            return compiled.ending_bounds(L, rs, rt, rcost, np.array(s, dtype=np.int64), cap_var, cap, need_var,
                                          need, alphas, betas, done_ends, not fatal, unions, union_size, masks,
                                          np.array(now, dtype=np.int64), harm, done_harm, SPARE_FLOWS).tolist()

        return flows

    def over_bounds(self, structure: str) -> tuple[Callable[[State], float], Callable[[State], float] | None]:
        """The lower bounds the search uses for the least expected `structure` until the mission is over, as
        `stochastic.Objective`'s (heuristic, refine): the larger of `over_bound` and the pattern database's
        (`over_pattern`, where it applies and is at least as large at the initial state; elsewhere it guides the
        search less than it costs, and over_bound weighs where the agents stand, `standing`, with its flows as the
        refine where they are not the bound itself: `over_bound_parts`); each is admissible, so their maximum is.
        Built when first asked for a state: asking which requirements the engine answers (engine.unsupported) makes
        the objective without searching, and the pattern database takes about 0.5 s."""
        built: list[tuple[Callable[[State], float], Callable[[State], float] | None]] = []

        def make() -> tuple[Callable[[State], float], Callable[[State], float] | None]:
            first = self.over_bound(structure)
            second = self.over_pattern(structure)
            init = self.model.init
            if second is None or second(init) < first(init):
                # less sharp where the search starts (the patrol family): over_bound alone, weighing where the
                # agents stand (which the pattern database, where it is taken, keeps exactly: every agent's code)
                return self.over_bound_parts(structure, standing=True)
            return (lambda s: max(first(s), second(s))), None

        def parts() -> tuple[Callable[[State], float], Callable[[State], float] | None]:
            if not built:
                built.append(make())
            return built[0]

        def bound(s: State) -> float:
            return parts()[0](s)

        def refine(s: State) -> float:
            sharp = parts()[1]
            return sharp(s) if sharp is not None else -math.inf  # (the pattern database taken: never sharper)

        refines = self._flows_apply(REFINE_SIZE) and not self._flows_apply()
        return bound, (refine if refines else None)

    def over_pattern(self, structure: str, size: int = PATTERN_STATES) -> Callable[[State], float] | None:
        """A pattern-database lower bound on the least expected `structure` until the mission is over: the exact
        least cost until over of a small abstract MDP, solved once by backward induction; None where its
        assumptions fail (a move not counted under a cap, `agents may stop`, negative costs, a group whose agents
        differ in their routes or where they may end) or not even the agents' codes and R fit in `size` states.

        The abstract state keeps every agent's code exactly (its location, damaged or not), the visits of a few
        locations P exactly (amarlc.search.penalised._pattern: the zone where no agent may end first, then the dearest
        to enter, as many as fit), and of the others only their total R. A move of an undamaged agent from x to y pays
        the real move's reward and reaches y undamaged with probability 1 - d, damaged with d (the real outcomes),
        counting the visit in y's counter if y is in P, else in R; it is enabled if y is in P and below its cap, or y
        is not in P and R is below the other locations' caps summed. The controller may end the mission (at no cost)
        where it could be over: done possible (every location of P has the visits the done condition needs, R at least
        the others' needs summed, no agent where the done condition lets it not be) or stuck possible (every undamaged
        agent's routes into P lead to locations at their caps, and R is at least the caps summed of the other
        locations its routes lead to).

        Why it is admissible: map a real state to its abstract one. Every real move enabled (amarlc's encoding
        enables a move exactly when its agent is there undamaged, the mission not finished and its target below
        its cap) is enabled in the abstract state, with the same reward and outcomes mapped to the abstract
        successors; and a real state that is over (done, or stuck: every undamaged agent's targets at their
        caps) maps to one where the controller may end. So every real policy is simulated by an abstract
        (history-dependent) policy with the same distribution of costs until it ends; the abstract optimum is
        at most the real one from every state. Every abstract move counts one visit, so the abstract MDP is
        acyclic, layered by the visits counted (P's and R), and backward induction gives its exact optimum."""
        from amarlc.search.penalised import penalised_pattern  # its general form; it imports this module

        tables = penalised_pattern(self, {structure: 1.0}, [0.0], size=size)
        return None if tables is None else tables[0]

    def _damage_cover(self, cap_of: list) -> tuple[list[tuple[str, int]], float]:
        """Arrivals at and departures from capped locations that every damaging move is one of (chosen greedily,
        fewest remaining at the start), and the largest damage probability; [("never", -1)] when a damaging move
        has no capped end (K is infinite)."""
        p = self.problem
        moves = [(p.locations.index(m.source), p.locations.index(m.target), float(m.attributes.damage))
                 for m in p.moves if m.attributes.damage > 0]
        if not moves:
            return [], 0.0
        d = max(x for _, _, x in moves)
        init = self.model.init
        left = set(range(len(moves)))
        cover: list[tuple[str, int]] = []
        while left:
            best, best_ratio, best_hit = None, -1.0, set()
            for kind in ("arr", "dep"):
                for y in range(len(p.locations)):
                    cy = cap_of[y]
                    if cy is None:
                        continue
                    hit = {k for k in left if (moves[k][1] if kind == "arr" else moves[k][0]) == y}
                    if not hit:
                        continue
                    weight = cy[1] - init[cy[0]] + (len(p.agents) if kind == "dep" else 0)
                    ratio = len(hit) / max(weight, 1)
                    if ratio > best_ratio:
                        best, best_ratio, best_hit = (kind, y), ratio, hit
            if best is None:
                return [("never", -1)], 1.0  # K infinite: the factor is 0
            cover.append(best)
            left -= best_hit
        return cover, d


def _loops(placements: int):
    """over_bound's loops over `placements` placements: (anywhere, standing) of amarlc.search.placements, compiled
    from COMPILED_PLACEMENTS on, else the same in numpy."""
    if placements >= COMPILED_PLACEMENTS:
        from amarlc.search import placements as compiled

        return compiled.anywhere, compiled.standing
    return _anywhere, _standing


def _anywhere(rows, ends, alone, w, missing, harm, beta) -> np.ndarray:
    """amarlc.search.placements.anywhere in numpy."""
    return rows @ w + (alone * np.maximum(missing - ends - harm, 0.0)) @ beta


def _standing(rows, ends, alone, apart, idx, w, missing, room, beta, here) -> float:
    """amarlc.search.placements.standing in numpy."""
    rs, ends_r = rows[idx], ends[idx]
    out = (alone[idx] * np.maximum(missing + here - ends_r, 0.0) + apart[idx] * np.maximum(here - ends_r, 0.0)) @ beta
    fits = (ends_r - here <= np.where(rs > 0, missing, room)).all(axis=1)
    return float(np.where(fits, rs @ w + out, math.inf).min()) if len(rs) else math.inf


def _getter(indices: list[int]) -> Callable[[State], tuple]:
    """The values of s at `indices`, as a tuple (operator.itemgetter's, which returns a single value bare)."""
    if len(indices) == 1:
        i = indices[0]
        return lambda s: (s[i],)
    if not indices:
        return lambda s: ()
    return itemgetter(*indices)


def _placed(s: State, slots: list[int], counted: bool, L: int) -> list[tuple[int, int]]:
    """Where one group's undamaged agents are in `s`, as (location, how many): the counted encoding keeps a count
    per location (its first L slots), the plain one a location per agent (L or more once it is damaged)."""
    if counted:
        return [(c, s[slots[c]]) for c in range(min(L, len(slots))) if s[slots[c]]]
    return [(s[i], 1) for i in slots if s[i] < L]


def _covers_end(f: Formula) -> bool:
    """Whether f holds whenever the mission is over: the label "end", or a disjunction with it."""
    if isinstance(f, Atom):
        return f.label == "end"
    if isinstance(f, FOr):
        return any(_covers_end(a) for a in f.args)
    return isinstance(f, Const) and f.value


__all__ = ["Stochastic"]
