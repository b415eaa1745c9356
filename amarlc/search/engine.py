"""Answering requirements by search on the canonical graph, with the runs that witness the answers.

What is answered, and why it is exact (deterministic domains; amarlc.search.problem):

* `Pmax [F T]`, `Pmax [F<=k T]`: 1 when a run reaches T (within k steps), else 0, which the search
  proves by exhausting the graph;
* `R{r}min [F T]` for costs, risk and flags: the least total of r over runs that reach T (A* with an
  admissible heuristic), infinite when none does;
* `Pmin [G L]`: 1 when no reachable state violates L (a label that holds by construction, such as
  a visit cap's, needs no search), else 0 with a run to a violating state.

Everything else (Pmin of reachability, until with a left side, rewards other than until a state,
"stuck" and "end") is not answered here; Storm answers it on the model. Every run reported is
re-checked by Storm on the chain it induces (amarlc.verify).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from math import lcm
from typing import Callable, Mapping

import numpy as np

from amarlc.diagnostics import InternalError, UnsupportedError
from amarlc.front.mission import Requirement
from amarlc.ir.cond import AgentCount, And, Cond, MissionDone, Not, Or, Truth, Visited
from amarlc.ir.cond_program import (
    AT_BIT,
    AT_COUNT_AT,
    AT_DONE,
    AT_FLAGS,
    AT_TRUE,
    AT_VISITED,
    CMP_AT_LEAST,
    CMP_AT_MOST,
    OP_AND,
    OP_ATOM,
    OP_NOT,
)
from amarlc.ir.formula import Atom, Formula, Globally, Prob, Reward, Until, neg
from amarlc.ir.formula import Not as FNot  # (amarlc.ir.cond's Not is the conditions')
from amarlc.search import space
from amarlc.search.flow import least_flow, patrol_form
from amarlc.search.formula import read_property
from amarlc.search.problem import Problem, Program, conjunctive_needs

METHODS = {"flow": "a minimum-cost flow, optimal", "A*": "A* on the product graph, optimal"}
BYTES_PER_STATE = 110  # kept node, hash slots and heap entries (measured on map A)
_TIE = 1 << 20  # exact mode: cost * _TIE + moves, so ties go to fewer moves


@dataclass(frozen=True)
class Weights:
    """An objective for one search: a weight per reward structure (costs, "risk", "goal"), per move, per flag
    missing when the mission is declared done, and for `done` itself. Fractions search exactly."""

    per_quantity: Mapping[str, Fraction | float] = field(default_factory=dict)
    per_move: Fraction | float = Fraction(0)
    per_missing_flag: Fraction | float = Fraction(0)
    per_done: Fraction | float = Fraction(0)

    @property
    def exact(self) -> bool:
        values = [*self.per_quantity.values(), self.per_move, self.per_missing_flag, self.per_done]
        return all(isinstance(v, (Fraction, int)) for v in values)


@dataclass(frozen=True)
class Run:
    """A run of the canonical graph: its states (keys), the model's actions in order ("done" last when it
    completes the mission), and the total of every reward structure along it."""

    keys: tuple[int, ...]
    codes: tuple[int, ...]  # what led to each key after the first: a move's index, a hand-over or `done`
    actions: tuple[str, ...]
    totals: Mapping[str, Fraction]
    completes: bool
    policy: str = ""  # a stochastic policy instead of a run: its PRISM module (amarlc.search.explicit.policy_module)
    policy_states: int = 0  # the states that policy names

    @property
    def steps(self) -> int:
        return len(self.actions)

    @property
    def describe(self) -> str:
        if self.policy:
            return f"a policy of {self.policy_states:,} states"
        return f"{self.steps} steps"


@dataclass(frozen=True)
class Outcome:
    """One search: FOUND (with its run and value), EXHAUSTED (no state reaches the target), or BUDGET."""

    status: int
    run: Run | None
    explored: int
    seconds: float


@dataclass(frozen=True)
class Answer:
    value: float | bool
    method: str  # how the engine answered, in words
    run: int | None  # the run (index into SearchReport.runs) that attains or witnesses it
    explored: int
    seconds: float
    lower: float | None = None  # the stochastic engine: the optimum's proven interval (the value is the policy's)
    upper: float | None = None


@dataclass(frozen=True)
class SearchReport:
    answers: Mapping[str, Answer]  # requirement id -> the engine's answer
    unanswered: Mapping[str, str]  # requirement id -> why the engine left it to Storm
    runs: tuple[Run, ...]
    explored: int
    seconds: float
    policies: tuple[dict, ...] = ()  # the stochastic engine's policies (state -> action), for the synthesis stage
    stochastic: object | None = field(default=None, compare=False, repr=False)  # the check's
    # amarlc.search.damage.Stochastic (its compiled model, tables and memos), which the stochastic front reuses


# --- costs and heuristics ------------------------------------------------------------------------


def forbidden_ends(c: Cond) -> dict[str, set[str]]:
    """location -> agents that cannot be there in a state satisfying c ("no robot in the zone")."""
    out: dict[str, set[str]] = {}
    if isinstance(c, And):
        for a in c.args:
            for loc, agents in forbidden_ends(a).items():
                out.setdefault(loc, set()).update(agents)
    elif isinstance(c, AgentCount) and c.what == "at" and c.op in ("<=", "=") and c.n <= 0:
        for loc in c.locations:
            out.setdefault(loc, set()).update(c.agents)
    return out


def _weighted_moves(problem: Problem, w: Weights) -> list:
    out = []
    for m in problem.moves:
        total = w.per_move
        for q, k in w.per_quantity.items():
            if k:
                total = total + k * problem.quantity(m, q)
        out.append(total)
    return out


def costs_for(problem: Problem, w: Weights, target: Cond) -> tuple[space.Costs, Fraction | None]:
    """The kernel's costs for an objective and the scale of exact costs (None: floats). The heuristic
    gives each location, per visit it still needs, the least cost of entering it (alpha) and, per visit
    after which an agent must leave, the least cost of leaving it beyond what entering the next place
    costs (beta): for every move u -> v, beta(u) + alpha(v) <= cost, so any run costs at least that."""
    moves = _weighted_moves(problem, w)
    per_flag = w.per_quantity.get("goal", 0) or 0
    extra = [per_flag, w.per_missing_flag, w.per_done]
    scale = None
    if w.exact:
        denominators = [Fraction(x).denominator for x in [*moves, *extra]]
        d = lcm(*denominators) if denominators else 1
        top = max([abs(Fraction(x)) * d for x in [*moves, *extra]] + [1])
        tie = _TIE if top * _TIE * (1 << 16) < (1 << 52) else 1
        scale = Fraction(d * tie)
        values = [float(Fraction(x) * d * tie + (1 if tie > 1 else 0)) for x in moves]
        per_flag, per_missing, per_done = (float(Fraction(x) * d * tie) for x in extra)
    else:
        values = [float(x) for x in moves]
        per_flag, per_missing, per_done = (float(x) for x in extra)
    cost = np.array(values, np.float64)
    table = heuristic_table(problem, cost, target)
    return space.Costs(cost, per_flag, per_missing, per_done, table), scale


def entry_costs(problem: Problem, cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per location, the least cost of a move into it (alpha) and the least extra cost of a move out of it, beyond
    its target's alpha (beta): what `heuristic_table` charges each needed arrival and departure."""
    L = len(problem.locations)
    index = {loc: i for i, loc in enumerate(problem.locations)}
    alpha = np.full(L, np.inf)
    src = np.array([index[m.source] for m in problem.moves], np.int64)
    dst = np.array([index[m.target] for m in problem.moves], np.int64)
    for k in range(len(cost)):
        alpha[dst[k]] = min(alpha[dst[k]], cost[k])
    alpha[np.isinf(alpha)] = 0.0
    beta = np.full(L, np.inf)
    for k in range(len(cost)):
        beta[src[k]] = min(beta[src[k]], cost[k] - alpha[dst[k]])
    beta[np.isinf(beta)] = 0.0
    return alpha, np.maximum(beta, 0.0)


def heuristic_table(problem: Problem, cost: np.ndarray, target: Cond) -> np.ndarray:
    """Per counter and value, a lower bound on the cost (per move, `cost`) still needed to reach the target (the
    table A* sums over the counters; see costs_for)."""
    index = {loc: i for i, loc in enumerate(problem.locations)}
    alpha, beta = entry_costs(problem, cost)
    needs = conjunctive_needs(target)
    forbidden = forbidden_ends(target)
    A = len(problem.agents)
    H = max(problem.counter_high, default=0)
    table = np.zeros((len(problem.counters), H + 1), np.float64)
    for c, loc in enumerate(problem.counters):
        need = min(needs.get(loc, 0), problem.counter_high[c])
        ends = A - len(forbidden.get(loc, set()) & set(problem.agents))
        v = index[loc]
        for x in range(problem.counter_high[c] + 1):
            r = max(0, need - x)
            table[c, x] = r * alpha[v] + max(0, r - ends) * beta[v]
    return table


# --- one search -------------------------------------------------------------------------------------


def least(problem: Problem, target_f: Formula, w: Weights, budget: int,
          bound: float = math.inf) -> tuple[Outcome, str]:
    """The cheapest run (for the weights) from the start to a state satisfying the target formula, and the
    method that found it: a minimum-cost flow where the mission has that form, else A*."""
    target = problem.target(target_f)
    target_cond = problem.target_condition(target_f)
    try:
        return _least_by_flow(problem, target, target_cond, w, bound), "flow"
    except UnsupportedError:
        pass
    costs, scale = costs_for(problem, w, target_cond)
    if scale is not None and bound != math.inf:
        bound = float(Fraction(bound) * scale) + (_TIE - 1 if scale.numerator % _TIE == 0 else 0)
    start = time.perf_counter()
    from amarlc.search import kernel  # numba: loaded only when a search runs

    found = kernel.astar(problem.space, costs, target, problem.start_key, budget, bound)
    seconds = time.perf_counter() - start
    run = _run(problem, found) if found.status == space.FOUND else None
    return Outcome(found.status, run, int(found.nodes), seconds), "A*"


def _least_by_flow(problem: Problem, target: Program, target_cond: Cond, w: Weights, bound: float) -> Outcome:
    if (w.per_missing_flag or w.per_quantity.get("goal")) and problem.flags:
        raise UnsupportedError("flags in the objective")
    patrol = patrol_form(problem, target_cond)
    start = time.perf_counter()
    costs = real = [Fraction(x) for x in _weighted_moves(problem, w)]
    if not w.per_move:  # ties go to fewer moves: a weight below any difference of costs
        d = lcm(*[c.denominator for c in costs]) if costs else 1
        costs = [c + Fraction(1, d * (1 << 24)) for c in costs]
    found = least_flow(problem, patrol, costs, real)
    if found is None:
        return Outcome(space.EXHAUSTED, None, 0, time.perf_counter() - start)
    codes: list[int] = []
    for a, walk in enumerate(found.walks):
        if a:
            codes.append(space.MOVE_HANDOVER)
        codes.extend(walk)
    if _requires_done(target_cond):
        codes.append(space.MOVE_DONE)
    run = trace(problem, codes)
    if not holds(problem, target, run.keys[-1]):
        raise InternalError("internal error: the flow method's run does not reach its target")
    steps = len(run.actions)
    if bound != math.inf and w.per_move and steps > bound:
        return Outcome(space.EXHAUSTED, None, found.branches, time.perf_counter() - start)
    return Outcome(space.FOUND, run, found.branches, time.perf_counter() - start)


def _requires_done(c: Cond) -> bool:
    if isinstance(c, MissionDone):
        return True
    if isinstance(c, And):
        return any(_requires_done(a) for a in c.args)
    return False


def reachable(problem: Problem, target: Program, budget: int) -> Outcome:
    """Breadth first: a run to a state satisfying the target, or the proof that none exists."""
    costs, _ = costs_for(problem, Weights(), Truth(True))
    start = time.perf_counter()
    from amarlc.search import kernel  # numba: loaded only when a search runs

    found = kernel.explore(problem.space, costs, target, problem.start_key, budget)
    seconds = time.perf_counter() - start
    run = _run(problem, found) if found.status == space.FOUND else None
    return Outcome(found.status, run, int(found.nodes), seconds)


def _run(problem: Problem, found) -> Run:
    path = []
    v = int(found.goal)
    while v >= 0:
        path.append(v)
        v = int(found.node_parent[v])
    path.reverse()
    keys = tuple(int(found.node_key[v]) for v in path)
    actions: list[str] = []
    totals = {q: Fraction(0) for q in (*problem.cost_names, "risk", "goal")}
    collected: set[str] = set()
    completes = False
    for v in path[1:]:
        mv = int(found.node_move[v])
        if mv == space.MOVE_DONE:
            actions.append("done")
            completes = True
        elif mv >= 0:
            m = problem.moves[mv]
            actions.append(m.action)
            for q in totals:
                totals[q] += problem.quantity(m, q)
            if m.target in problem.flags and m.target not in collected:
                collected.add(m.target)
                totals["goal"] += problem.flags_at(m.target)
    codes = tuple(int(found.node_move[v]) for v in path[1:])
    return Run(keys, codes, tuple(actions), totals, completes)


def trace(problem: Problem, codes: list[int]) -> Run:
    """The run that a sequence of kernel codes (move indices, hand-overs, `done`) makes, state by state,
    exactly as the kernel would (for runs found by other methods than the kernel's)."""
    sp = problem.space
    st = [0] * sp.shifts.shape[0]
    st[1] = int(sp.starts[0])
    shifts = [int(x) for x in sp.shifts]

    def key() -> int:
        return sum(v << s for v, s in zip(st, shifts))

    keys = [key()]
    actions: list[str] = []
    totals = {q: Fraction(0) for q in (*problem.cost_names, "risk", "goal")}
    completes = False
    L = sp.n_locs
    index = {loc: i for i, loc in enumerate(problem.locations)}
    for code in codes:
        if code == space.MOVE_HANDOVER:
            cur = st[0]
            st[sp.off_cls + cur] = int(sp.loc_class[st[1]])
            st[0] = cur + 1
            st[1] = int(sp.starts[cur + 1])
        elif code == space.MOVE_DONE:
            st[sp.off_fin] = 1
            actions.append("done")
            completes = True
        else:
            m = problem.moves[code]
            if m.agent != st[0] or index[m.source] != st[1]:
                raise ValueError("a move that the current agent cannot make")
            dst = index[m.target]
            c = int(sp.counter_of[dst])
            if c >= 0:
                v = st[sp.off_cnt + c]
                if sp.counter_capped[c] and v >= sp.counter_high[c]:
                    raise ValueError("a move into a location at its cap")
                st[sp.off_cnt + c] = min(v + 1, int(sp.counter_high[c]))
            f = int(sp.flag_of[dst])
            if f >= 0 and not st[sp.off_flag + f]:
                st[sp.off_flag + f] = 1
                totals["goal"] += int(sp.flag_count[f])
            b = int(sp.bit_of[st[0] * L + dst])
            if b >= 0:
                st[sp.off_bit + b] = 1
            st[1] = dst
            actions.append(m.action)
            for q in totals:
                totals[q] += problem.quantity(m, q)
        keys.append(key())
    return Run(tuple(keys), tuple(codes), tuple(actions), totals, completes)


def holds_along(problem: Problem, run: Run, target: Program) -> int | None:
    """The first step (of the model: hand-overs are not steps) at which a run's state satisfies the
    target (None: never)."""
    steps = 0
    for i, key in enumerate(run.keys):
        if i > 0 and run.codes[i - 1] != space.MOVE_HANDOVER:
            steps += 1
        if holds(problem, target, key):
            return steps
    return None


def holds(problem: Problem, program: Program, key: int) -> bool:
    """A program on one state, in Python (the kernel's evaluation, for the few states of a run)."""
    sp = problem.space
    st = [(key >> int(s)) & int(m) for s, m in zip(sp.shifts, sp.masks)]
    if any(st[sp.off_cnt + c] < n for c, n in enumerate(program.need.tolist())):
        return False
    cur = st[0]

    def cls(a: int) -> int:
        if a < cur:
            return st[sp.off_cls + a]
        return int(sp.loc_class[st[1] if a == cur else sp.starts[a]])

    def atom(kind: int, a: int, b: int, cmp: int, n: int) -> bool:
        if kind == AT_VISITED:
            return st[sp.off_cnt + a] >= n
        if kind == AT_DONE:
            return st[sp.off_fin] == 1
        if kind == AT_BIT:
            return st[sp.off_bit + a] == 1
        if kind == AT_COUNT_AT:
            count = sum(1 for x in range(sp.n_agents) if a >> x & 1 and b >> cls(x) & 1)
            return count >= n if cmp == CMP_AT_LEAST else (count <= n if cmp == CMP_AT_MOST else count == n)
        if kind == AT_FLAGS:
            collected = 0
            for f in range(sp.flag_bits.shape[0]):
                if st[sp.off_flag + f]:
                    collected |= int(sp.flag_bits[f, b])
            return bin(collected & a).count("1") >= n
        return kind == AT_TRUE

    stack: list[bool] = []
    for op, arg in program.ops.tolist():
        if op == OP_ATOM:
            stack.append(atom(*program.atoms[arg].tolist()))
        elif op == OP_NOT:
            stack[-1] = not stack[-1]
        else:
            args, stack = stack[len(stack) - arg:], stack[:len(stack) - arg]
            stack.append(all(args) if op == OP_AND else any(args))
    return stack[0]


# --- requirements -----------------------------------------------------------------------------------


def requirement_formula(req: Requirement) -> Formula:
    return req.ir if req.ir is not None else read_property(req.formula)


def _fold(c: Cond, problem: Problem) -> Cond:
    """Constant-fold a condition as the encodings lower it (visits beyond a counter's range are false)."""
    if isinstance(c, Visited):
        highs = dict(zip(problem.counters, problem.counter_high))
        if c.at_least <= 0:
            return Truth(True)
        if c.location not in highs or c.at_least > highs[c.location]:
            return Truth(False)
        return c
    if isinstance(c, Not):
        inner = _fold(c.arg, problem)
        return Truth(not inner.value) if isinstance(inner, Truth) else Not(inner)
    if isinstance(c, (And, Or)):
        args = [_fold(a, problem) for a in c.args]
        absorbing = isinstance(c, Or)
        if any(isinstance(a, Truth) and a.value == absorbing for a in args):
            return Truth(absorbing)
        args = [a for a in args if not isinstance(a, Truth)]
        if not args:
            return Truth(not absorbing)
        return type(c)(tuple(args))
    return c


class _Session:
    def __init__(self, problem: Problem, budget: int, say: Callable[[str], None]):
        self.problem = problem
        self.budget = budget
        self.say = say
        self.runs: list[Run] = []
        self.explored = 0
        self.cache: dict[tuple, tuple[Outcome, int | None]] = {}
        self.stochastic = None  # amarlc.search.damage.Stochastic, made when a mission with damage is searched
        self.solved: dict[tuple, object] = {}  # the stochastic engine's searches, by objective and target

    def keep(self, run: Run) -> int:
        for i, r in enumerate(self.runs):
            if r.actions == run.actions and r.policy == run.policy:
                return i
        self.runs.append(run)
        return len(self.runs) - 1

    def least(self, target_f: Formula, w: Weights, what: str,
              bound: float = math.inf) -> tuple[Outcome, int | None, str]:
        key = (target_f, tuple(sorted(w.per_quantity.items())), w.per_move, w.per_done, bound)
        if key not in self.cache:
            self.say(f"searching for the {what} ...")
            out, method = least(self.problem, target_f, w, self.budget, bound)
            self.explored += out.explored
            if out.status == space.BUDGET:
                raise UnsupportedError(f"the search explored {out.explored:,} states (its budget) without an answer")
            self.cache[key] = (out, self.keep(out.run) if out.run is not None else None, method)
        return self.cache[key]


def answer(problem: Problem, requirements: list[Requirement], budget: int,
           progress: Callable[[str], None] | None = None) -> SearchReport:
    """Every requirement the engine can answer; the others in `unanswered` with the reason."""
    say = progress or (lambda _m: None)
    session = _Session(problem, budget, say)
    answers: dict[str, Answer] = {}
    unanswered: dict[str, str] = {}
    start = time.perf_counter()
    parsed = {}
    for req in requirements:
        try:
            parsed[req.id] = requirement_formula(req)
        except UnsupportedError as exc:
            unanswered[req.id] = str(exc)
    by_id = {r.id: r for r in requirements}
    # rewards first: their runs are witnesses for the reachability questions
    order = sorted(parsed, key=lambda rid: 0 if isinstance(parsed[rid], Reward) else 1)
    for rid in order:
        f = parsed[rid]
        t = time.perf_counter()
        try:
            if problem.damage:
                value, method, run, lower, upper = _answer_stochastic(session, f, by_id[rid])
            else:
                (value, method, run), lower, upper = _answer_one(session, f), None, None
        except UnsupportedError as exc:
            unanswered[rid] = str(exc)
            continue
        answers[rid] = Answer(value, method, run, session.explored, time.perf_counter() - t, lower, upper)
    return SearchReport(answers, unanswered, tuple(session.runs), session.explored, time.perf_counter() - start,
                        tuple(solved.policy for solved in session.solved.values()), session.stochastic)


def unsupported(problem: Problem, requirements: list[Requirement]) -> dict[str, str]:
    """The requirements the engine has no answer for, with why, found without searching (a search may
    still run out of its budget on the others)."""
    session = _Session(problem, 0, lambda _m: None)
    out = {}
    for req in requirements:
        try:
            if problem.damage:
                _answer_stochastic(session, requirement_formula(req), req, dry=True)
            else:
                _answer_one(session, requirement_formula(req), dry=True)
        except UnsupportedError as exc:
            out[req.id] = str(exc)
    return out


def objective_issue(problem: Problem, name: str, direction: str) -> str | None:
    """Why the engine cannot optimise this objective of a front (None: it can)."""
    if problem.damage:  # a stochastic front (amarlc.synthesis.front.StochasticSearchScalarisation)
        from amarlc.front.objectives import COMPLETION

        if name == COMPLETION and direction == "max":
            return None
        if name not in (*problem.cost_names, "risk") or direction != "min":
            return f"{'maximising' if direction == 'max' else 'minimising'} {name} on a front of a mission with damage"
        if problem.encoded is None:
            return "the generated model is not at hand"
        return None
    if name not in (*problem.cost_names, "risk", "goal"):
        return f"the reward structure {name}"
    if direction == "max" and (name != "goal" or any(m.attributes.reward for m in problem.moves)):
        return f"maximising {name} (only flags are maximised by search)"
    return None


def _with_bound(f, value: float) -> float | bool:
    if f.bound is None:
        return value
    return f.bound.holds(value)


def _answer_one(session: _Session, f: Formula, dry: bool = False) -> tuple[float | bool, str, int | None] | None:
    """The engine's answer to one property; with `dry`, only whether it has one (None, or UnsupportedError)."""
    problem = session.problem
    if isinstance(f, Reward):
        names = (*problem.cost_names, "risk", "goal")
        if f.kind != "reach" or f.direction != "min" or f.structure not in names or f.target is None:
            raise UnsupportedError("only least expected costs, risk and flags until a state are searched")
        if f.structure == "goal" and any(m.attributes.reward < 0 for m in problem.moves):
            raise UnsupportedError("negative route rewards")
        problem.target(f.target)
        if dry:
            return None
        out, run, method = session.least(f.target, Weights({f.structure: Fraction(1)}), f"least {f.structure}")
        if out.status == space.EXHAUSTED:
            return _with_bound(f, math.inf), f"no run reaches the target ({METHODS[method]} exhausted)", None
        value = float(out.run.totals[f.structure])
        return _with_bound(f, value), f"least {f.structure} over every run to the target ({METHODS[method]})", run
    if not isinstance(f, Prob):
        raise UnsupportedError(f"{type(f).__name__} properties")
    path = f.path
    if isinstance(path, Until) and path.left == Atom("true") or (isinstance(path, Until) and _is_true(path.left)):
        if f.direction != "max":
            if _is_true(path.right):
                return None if dry else (_with_bound(f, 1.0), "the target holds in every state", None)
            raise UnsupportedError("the least probability of reaching a state (every policy must reach it)")
        if path.steps.low:
            raise UnsupportedError("a lower step bound")
        target = problem.target(path.right)
        if dry:
            return None
        limit = path.steps.high
        for i, run in enumerate(session.runs):
            at = holds_along(problem, run, target)
            if at is not None and (limit is None or at <= limit):
                return _with_bound(f, 1.0), "a run found by the search reaches the target (a witness)", i
        if limit is None:
            session.say("searching for a run to the target ...")
            out = reachable(problem, target, session.budget)
            session.explored += out.explored
            if out.status == space.BUDGET:
                raise UnsupportedError(f"the search explored {out.explored:,} states (its budget) without an answer")
            if out.status == space.EXHAUSTED:
                return _with_bound(f, 0.0), "no run reaches the target (the search exhausted the graph)", None
            return _with_bound(f, 1.0), "a run reaches the target (a witness)", session.keep(out.run)
        out, run, _ = session.least(path.right, Weights(per_move=Fraction(1), per_done=Fraction(1)),
                                    f"fewest steps to the target (at most {limit})", bound=limit)
        if out.status == space.EXHAUSTED:
            return _with_bound(f, 0.0), f"no run reaches the target within {limit} steps (exhaustive)", None
        return _with_bound(f, 1.0), f"a run reaches the target in {out.run.steps} steps (a witness)", run
    if isinstance(path, Globally) and path.steps.trivial:
        problem.target(path.arg)
        cond = _fold(problem.target_condition(path.arg), problem)
        if isinstance(cond, Truth) and cond.value:
            return None if dry else (_with_bound(f, 1.0), "the label holds in every state by construction of the "
                                     "model", None)
        if f.direction != "min":
            raise UnsupportedError("the greatest probability of staying in a set of states")
        if dry:
            return None
        session.say("searching for a state that violates the invariant ...")
        out = reachable(problem, problem.target(neg(path.arg)), session.budget)
        session.explored += out.explored
        if out.status == space.BUDGET:
            raise UnsupportedError(f"the search explored {out.explored:,} states (its budget) without an answer")
        if out.status == space.EXHAUSTED:
            return _with_bound(f, 1.0), "no reachable state violates it (the search exhausted the graph)", None
        return _with_bound(f, 0.0), "a run reaches a state that violates it (a witness)", session.keep(out.run)
    raise UnsupportedError("this kind of path formula")


STOCHASTIC = "improved LAO* on the model with damage, bounded above and below"


def _answer_stochastic(session: _Session, f: Formula, req: Requirement, dry: bool = False):
    """A requirement of a mission with damage, by the stochastic engine (amarlc.search.stochastic): (value, method,
    run, lower, upper), the value being the found policy's (which Storm re-checks) and [lower, upper] the
    optimum's proven interval; with `dry`, only whether it has one (None, or UnsupportedError)."""
    from amarlc.search import stochastic
    from amarlc.search.damage import Stochastic
    from amarlc.search.explicit import policy_module

    problem = session.problem
    if session.stochastic is None:
        if problem.encoded is None:
            raise UnsupportedError("the generated model is not at hand")
        session.stochastic = Stochastic(problem, problem.encoded)
    st = session.stochastic
    complement = False
    if isinstance(f, Reward):
        if f.kind != "reach" or f.target is None:
            raise UnsupportedError("only expected rewards until a state are searched with damage")
        objective = st.cost(f.structure, f.target) if f.direction == "min" else st.most(f.structure, f.target)
        target_of = f.target
        what = f"{'least' if f.direction == 'min' else 'greatest'} expected {f.structure}"
    elif isinstance(f, Prob):
        path = _never_as_globally(f.path)
        if isinstance(path, Until) and _is_true(path.left) and path.steps.trivial and f.direction == "max":
            objective = st.probability(path.right)
            target_of = path.right
        elif isinstance(path, Globally) and path.steps.trivial and f.direction == "min":
            problem.target(path.arg)
            cond = _fold(problem.target_condition(path.arg), problem)
            if isinstance(cond, Truth) and cond.value:
                return None if dry else (_with_bound(f, 1.0), "the label holds in every state by construction of "
                                         "the model", None, None, None)
            objective = st.probability(neg(path.arg))
            target_of = neg(path.arg)
            complement = True  # Pmin [G L] = 1 - Pmax [F !L]
        else:
            raise UnsupportedError("with damage, only the greatest probability of reaching a state and the least of "
                                   "staying in one are searched")
        what = "greatest probability of reaching the target" if not complement else \
            "least probability of staying in the set (one minus the greatest of leaving it)"
    else:
        raise UnsupportedError(f"{type(f).__name__} properties")
    if dry:
        return None

    def flip(x: float) -> float:
        return 1.0 - x if complement else x

    def verdict(x: float):
        v = flip(x)
        return _with_bound(f, v) if f.bound is not None else req.satisfied_by(v)

    def decided(lo: float, hi: float) -> bool:
        a, b = verdict(lo), verdict(hi)
        return a is not None and a == b

    budget = min(session.budget * BYTES_PER_STATE // stochastic.BYTES_PER_EXPANDED, stochastic.MAX_EXPANSIONS)
    key = (objective.kind, objective.structure, target_of)
    prob = _maximises(objective.kind)  # the probability, or the greatest expected reward
    open_query = f.bound is None and req.verdict is None  # a value asked for, no verdict to decide
    solved = session.solved.get(key)  # requirements with the same target (the mission, its goals, a question)
    if solved is None:
        solved = _witnessed(session, st, objective, decided)
        if solved is not None and not solved.converged:
            # a policy found for another requirement decides it; a short search may still settle the optimum
            session.say(f"searching for the {what} (stochastic engine, a found policy decides it) ...")
            try:
                exact = stochastic.solve(st.model, objective, min(budget, stochastic.OPEN_BUDGET // 10))
                session.explored += exact.expanded
                if exact.converged:
                    solved = exact
            except stochastic.Budget:
                pass
    own = budget
    if solved is None or not (solved.converged or decided(*_interval(solved)) or (open_query and key in
                                                                                  session.solved)):
        session.say(f"searching for the {what} (stochastic engine) ...")
        witness = _witnessed(session, st, objective, None) if open_query else None
        # a least cost asked for stops early (its bound until over is weak, the interval closes slowly); a probability
        # has the whole budget
        own = min(budget, stochastic.OPEN_BUDGET // (10 if witness else 1)) if open_query and not prob else budget
        # ... and goes on, up to twice as far again, while its interval narrows fast enough to close there
        extend = min(budget - own, 2 * own) if open_query and objective.kind == "cost" else 0
        if objective.kind == "rmax":  # answered only when it converges or decides (see below): `rmax_budget`
            own = min(budget, stochastic.rmax_budget(st.model, objective))
        try:
            solved = stochastic.solve(st.model, objective, own, decided=(lambda lo, hi: True) if open_query
                                      and objective.kind != "rmax" else decided, extend=extend)
        except stochastic.Budget as exc:
            raise UnsupportedError(str(exc)) from None
        session.explored += solved.expanded
        if witness is not None and _better(witness.value, solved.value, prob):
            solved = stochastic.Solved(solved.lower, solved.upper, witness.policy, witness.value, solved.expanded,
                                       solved.seconds, False, solved.kind)
        if objective.kind == "cost" and open_query and not solved.converged:
            # the search did not prove its policy optimal: the damage-free plans' policy, replanned after each
            # damage (`_seed`), is taken if it is cheaper
            seed = _seed(session, st, objective)
            if seed is not None and _better(seed[1], solved.value, False):
                solved = stochastic.Solved(solved.lower, solved.upper, seed[0], seed[1], solved.expanded,
                                           solved.seconds, False, solved.kind)
        if objective.kind == "cost" and open_query and witness is None and math.isinf(solved.upper):
            # no policy of finite upper bound closed by the search (its value is its greedy policy's, closed): the
            # most likely to complete may be cheaper, made a policy for this objective
            completing = _completing(session, st, objective, budget)
            if completing is not None and _better(completing[1], solved.value, False):
                solved = stochastic.Solved(solved.lower, solved.upper, completing[0], completing[1], solved.expanded,
                                           solved.seconds, False, solved.kind)
        session.solved[key] = solved
    lower, upper = _interval(solved)
    # an interval that only decides the bound answers when the search ran out of its budget (a model too large to
    # settle); an open interval on a small model (an end component) is left to Storm, which gives the optimum; a
    # value asked for (no verdict) is the found policy's, with the interval the search proved
    out_of_budget = solved.expanded >= own
    if objective.kind == "rmax" and not (stochastic.close(lower, upper) or (f.bound is not None or req.verdict is not
                                                                          None) and decided(lower, upper)):
        # the greedy policy of an unfinished search is no optimum: the value asked for is Storm's on the whole model
        raise UnsupportedError(f"the stochastic search proved only [{lower:.6g}, {upper:.6g}] for the greatest "
                               f"expected {f.structure} within {own:,} expansions")
    if not (stochastic.close(lower, upper) or (out_of_budget and (decided(lower, upper) or open_query))
            or solved.expanded == 0):
        proved = f"the stochastic search proved only [{lower:.6g}, {upper:.6g}]"
        if decided(lower, upper):  # sound, but a small model's optimum is Storm's to give (the search stopped early)
            raise UnsupportedError(f"{proved}: that decides the bound, but the search stopped within its budget "
                                   "with the optimum open (an end component may hold it)")
        raise UnsupportedError(f"{proved}, which decides nothing (an end component may hold the bound)")
    # proven infinite: every policy misses the target with positive probability (a least cost), or some policy does
    # (a greatest reward), which Storm reads as an infinite expected reward
    infinite = objective.kind in ("cost", "rmax") and math.isinf(lower)
    if (math.isinf(solved.value) and not infinite) or (objective.kind == "prob" and solved.value <= 0 < upper
                                                       and open_query and not stochastic.close(lower, upper)):
        raise UnsupportedError(f"the stochastic search found no policy within its budget (the optimum is in "
                               f"[{lower:.6g}, {upper:.6g}])")
    run = Run((), (), (), {}, False, policy_module(st.model, solved.policy), len(solved.policy))
    index = session.keep(run)
    lo, hi = (flip(upper), flip(lower)) if complement else (lower, upper)
    value = flip(solved.value)
    found = (f"{solved.expanded:,} states expanded" if solved.expanded else
             "a policy found for another requirement, no search of its own")
    method = (f"{what}: {STOCHASTIC}; {found}, the optimum in [{lo:.6g}, {hi:.6g}], "
              f"a deterministic policy of {len(solved.policy):,} states")
    if f.bound is not None:
        return verdict(solved.value if solved.converged else (lower if prob else upper)), method, index, lo, hi
    return value, method, index, lo, hi


def _better(a: float, b: float, prob: bool) -> bool:
    return a > b if prob else a < b


def _maximises(kind: str) -> bool:
    """Whether an objective of the stochastic engine is a maximum (a probability, or "rmax": a reward)."""
    return kind in ("prob", "rmax")


def _witnessed(session: _Session, st, objective, decided):
    """The best of the policies already found for other requirements, evaluated for this objective (each is a
    policy of the model, so its value bounds the optimum), with the objective's admissible bound at the initial
    state as the other end: a Solved with no expansion, or None. With `decided`, only if that interval decides
    the requirement (a goal row judged at the mission's completion bound, from the policy that completes it)."""
    from amarlc.search import stochastic

    prob = _maximises(objective.kind)
    best = None
    for other in session.solved.values():
        value = stochastic.evaluate(st.model, other.policy, objective)
        if objective.kind == "rmax" and math.isinf(value):
            continue  # a policy that leaves states of the model unnamed (absorbing in its chain): no maximum's witness
        if best is None or _better(value, best[0], prob):
            best = (value, other.policy)
    if best is None:
        return None
    value, policy = best
    h = objective.bound(st.model.init)
    lo, hi = (value, h) if prob else (h, value)
    if prob and objective.target(st.model.init):
        lo = hi = 1.0
    if decided is not None and not (stochastic.close(lo, hi) or decided(lo, hi)):
        return None
    return stochastic.Solved(lo, hi, policy, value, 0, 0.0, stochastic.close(lo, hi), objective.kind)


def _seed(session: _Session, st, objective):
    """A least cost's policy from damage-free plans (`stochastic.replanned`: the cheapest damage-free plan, and a
    plan of its own after each damage it may meet) with its exact value, or None if its plans do not finish within
    stochastic.PLAN_LIMIT expansions (a budget in expansions, not seconds: the answer does not depend on the load),
    or when some move costs nothing. On a team it is what the search does not find within its budget: the search's
    lower bounds spread it over every robot's moves, and the lower bound's greedy policy, closed, wanders until the
    team is stuck (the patrol 8 x 3, the battery until over: 59.81, this policy 38.79). Tried for every team size:
    the bound until over that guides the plans counts where the agents stand (amarlc.search.damage.over_bound), and
    with it the plans of 5 and 6 robots finish (the patrol 8 x 5: 40.88, 12 x 5: 40.88, where the search's own
    policy was 62.16 and 102.09; before, 60,000 expansions found no plan there)."""
    from amarlc.search import stochastic

    problem = session.problem
    if not objective.structure or any(float(problem.quantity(m, objective.structure)) <= 0 for m in problem.moves):
        return None  # a move that costs nothing: the plans' A* would spread over its plateau (map A's risk)
    session.say("planning a policy (damage-free plans, replanned after each damage) ...")
    policy = stochastic.replanned(st.model, objective, limit=stochastic.PLAN_LIMIT)
    return None if policy is None else (policy, stochastic.evaluate(st.model, policy, objective))


def _completing(session: _Session, st, objective, budget: int):
    """The policy most likely to complete the mission (`Pmax [F "done"]`, searched now unless a requirement did,
    and kept for the requirements that ask it), closed for `objective` (`stochastic.completed`: the states its
    search left without an action, those whose probability is 0, take the objective's greedy choice, so that in
    Storm's chain they are no deadlocks), with its exact value; None if either does not finish within its budget."""
    from amarlc.search import stochastic

    done = Atom("done")
    key = ("prob", "", done)
    most = session.solved.get(key)
    if most is None:
        try:
            most = stochastic.solve(st.model, st.probability(done), budget, decided=lambda lo, hi: True)
        except stochastic.Budget:
            return None
        session.explored += most.expanded
        session.solved[key] = most
    policy = stochastic.completed(st.model, objective, most.policy, stochastic.CLOSING)
    if policy is None:
        return None
    return policy, stochastic.evaluate(st.model, policy, objective)


def _interval(solved) -> tuple[float, float]:
    """The optimum's interval, with the found policy's own value as its pessimistic end (Storm re-checks it)."""
    if _maximises(solved.kind):
        return min(solved.value, solved.upper), solved.upper
    return solved.lower, max(solved.lower, solved.value)


def _never_as_globally(path: Formula) -> Formula:
    """`!(true U X)` ("never X", as the requirements read it) as the same path `G !X`, so that its least
    probability is searched as 1 - Pmax [F X]; any other path as it is."""
    if isinstance(path, FNot) and isinstance(path.arg, Until) and _is_true(path.arg.left) and path.arg.steps.trivial:
        return Globally(neg(path.arg.right))
    return path


def _is_true(f: Formula) -> bool:
    from amarlc.ir.formula import Const

    return isinstance(f, Const) and f.value


__all__ = ["Answer", "BYTES_PER_STATE", "Outcome", "Run", "SearchReport", "Weights", "answer", "costs_for", "holds",
           "least", "objective_issue", "reachable", "requirement_formula", "unsupported"]
