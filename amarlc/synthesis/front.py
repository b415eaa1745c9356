"""Stage three on a domain: the Pareto front of safe abstract policies, and the evidence for each.

The front comes from the dichotomic weighted-sum search (dichotomic.py) over one of two scalarisations: each
weight vector becomes one reward structure of Storm's whole model, minimised until "done" with scheduler
extraction (Rmin [F "done"] only counts policies that complete the mission with probability 1, the mission's
qualitative constraint), or one weighted least-cost problem of the search engine on the mission's graph.

A mission that can fail (no policy completes it with probability 1, or a trade-off or selection names the
probability of completing it) has a stochastic front instead (docs/encoding.md): the probability of completing
(maximised) against each cost until the mission is *over*, over the policies that end it with probability 1.
Each weighted sum is one reward structure minimised until "end": the costs, and the completion probability's
weight on every step into a "stuck" state (its expectation is the probability of failing).

Every vertex's policy is applied to the model and every requirement is checked again on the induced Markov
chain; a policy is safe only on that evidence. Choosing the policy to deploy is select.py's.
"""

from __future__ import annotations

import math
import time
from abc import abstractmethod
from dataclasses import astuple, dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

from amarlc import storm
from amarlc.diagnostics import InternalError, UnsupportedError
from amarlc.front.mission import Mission
from amarlc.front.objectives import COMPLETION, Constraint, Objective, Selection
from amarlc.ir.english import plural
from amarlc.ir.formula import Atom, Reward
from amarlc.ir.pctl import storm_text
from amarlc.search import engine as search
from amarlc.search import space
from amarlc.search.recheck import RunChain, recheck
from amarlc.search.penalised import lexicographic_bound, penalised_pattern
from amarlc.synthesis.dichotomic import EPSILON, Candidate, Scalarisation
from amarlc.synthesis.policy import PolicyChain, Rechecked, Value
from amarlc.verify import SearchSession, is_multi, multi_on_chain

# Storm's multi-objective engine answered False to achievability queries with P>=1 [F "done"] that a
# policy provably meets (numerical reachability comes out just below 1); it is given 1 - 1e-6.
STORM_SURELY = 'P>=0.999999 [F "done"]'
SURELY_DONE = 'P>=1 [F "done"]'  # the front's constraint: policies complete the mission almost surely
SURELY_ENDS = 'P>=1 [F "end"]'  # a stochastic front's: policies end the mission (complete or stuck) almost surely
COMPLETION_FORMULA = 'Pmax=? [F "done"]'  # a stochastic front's first objective, on each policy's chain

Policy = storm.Policy | search.Run  # a scheduler of Storm's whole model, or a run found by search
FRONT_BUDGET = 30_000  # expansions per weighted sum of a stochastic front by search (then the best policy found)
LEX_PENALTY = 2.0  # the lexicographic corner's penalised bounds: penalties of this and 10 times this times its
# relaxed bound at the initial state (`StochasticSearchScalarisation.lexicographic`)
LEX_BUDGET = 20_000  # expansions for the completion probability's extreme, lexicographically (then its interval)
TIE = 1e-7  # weight per move in every weighted sum, so a policy does not wander where wandering is free


def objective_formula(o: Objective, stochastic: bool = False) -> str:
    """R{"battery"}min=? [F "done"]: the objective as Storm's query; on a stochastic front each cost until the
    mission is over (R{"battery"}min=? [F "end"]) and the probability of completing (Pmax=? [F "done"])."""
    if o.name == COMPLETION:
        return COMPLETION_FORMULA
    return storm_text(Reward(o.name, "reach", o.direction, target=Atom("end" if stochastic else "done")))


def reward_bound(name: str, op: str, value: float, stochastic: bool = False) -> str:
    """R{"name"}<=v [F "done"] (F "end" on a stochastic front; P>=v [F "done"] for the completion probability),
    with the value printed in full."""
    if name == COMPLETION:
        return f'P{op}{value:.12g} [F "done"]'
    return f'R{{"{name}"}}{op}{value:.12g} [F "{"end" if stochastic else "done"}"]'


def named_objectives(mission: Mission) -> tuple[Objective, ...]:
    """The trade-off's objectives; else the objectives to minimise or maximise; else none."""
    for r in mission.requirements:
        if r.tradeoff is not None:
            return tuple(r.tradeoff.objectives)
    out: list[Objective] = []
    for r in mission.requirements:
        if r.objective is not None and r.objective.name not in [o.name for o in out]:
            out.append(r.objective)
    return tuple(out)


def objectives_of(mission: Mission, stochastic: bool = False) -> tuple[Objective, ...]:
    """The front's objectives: those the mission names; on a stochastic front the probability of completing
    first (added when the mission does not name it)."""
    named = named_objectives(mission)
    if stochastic and all(o.name != COMPLETION for o in named):
        return (Objective(COMPLETION, "max"),) + named
    return named


def mentions_completion(mission: Mission) -> bool:
    """A trade-off, objective or selection names the probability of completing the mission."""
    if any(o.name == COMPLETION for o in named_objectives(mission)):
        return True
    return any(r.selection.objective.name == COMPLETION or any(c.name == COMPLETION for c in r.selection.constraints)
               for r in mission.requirements if r.selection is not None)


def is_stochastic(mission: Mission, completion: float | None) -> bool:
    """Whether the front is over the probability of completing: the mission names it, or it can fail (routes can
    damage agents, and the best probability of completing it, `completion`, the mission row's value, is below 1;
    without damage a mission is completed surely or never, and its front stays the probability-1 one)."""
    damage = mission.domain is not None and mission.domain.has_damage
    failing = damage and isinstance(completion, float) and completion < 1 - 1e-9
    return mentions_completion(mission) or failing


@dataclass(frozen=True)
class CurveCheck:
    """Whether a vertex lies on Storm's own Pareto curve (Storm's numerical multi-objective query)."""

    status: str
    query: str | None = None
    storm: float | None = None  # Storm's best value of the queried objective
    vertex: float | None = None  # the vertex's value of it
    seconds: float | None = None

    def document(self) -> dict:
        return {k: v for k, v in (("status", self.status), ("query", self.query), ("storm", self.storm),
                                  ("vertex", self.vertex), ("seconds", self.seconds)) if v is not None}


@dataclass(frozen=True)
class Vertex(Rechecked):
    id: str
    values: Mapping[str, float]  # objective (and selection quantity) name -> value on the induced chain
    weights: tuple[float, ...]
    policy: Policy
    checks: Mapping[str, tuple[Value, bool | None]]  # requirement -> (value, holds) on the induced chain
    storm_check: CurveCheck | None = None  # None: not asked (without --storm-check)


@dataclass(frozen=True)
class SelectionRule:
    """How one policy of the front is chosen: the mission's selection sentence, or the default (the best
    of the first objective among the safe policies)."""

    selection: Selection
    requirement: str | None  # the selection sentence's ID; None for the default
    text: str

    def document(self) -> dict:
        return dict(self.selection.document(), id=self.requirement)

    @property
    def quantities(self) -> list[str]:
        """Every quantity the rule compares, bounds first."""
        return list(dict.fromkeys([c.name for c in self.selection.constraints] + [self.selection.objective.name]))


@dataclass(frozen=True)
class RandomisedOptimum:
    """What randomised policies could reach for the selection (two objectives, one bound on the other)."""

    objective: Objective
    bound: Constraint
    hull: float | None  # on the convex hull of the vertices; None: no vertex meets the bound
    query: str
    storm: float | str  # Storm's numerical answer, or why there is none
    deterministic: float | None  # the selected policy's value, for comparison

    def document(self) -> dict:
        out = {"objective": self.objective.document(), "bound": self.bound.document(), "hull": self.hull,
               "query": self.query, "storm": self.storm}
        if self.deterministic is not None:
            out["deterministic"] = self.deterministic
        return out


@dataclass(frozen=True)
class TwoJudgements:
    """A requirement judged twice: under its own best policy (the check's value, what 'there is a policy' asks)
    and on the deployed policy's chain, when the two values differ."""

    requirement: str
    own: object  # the value under the requirement's own best policy
    own_satisfied: bool | None
    deployed: object  # the value on the deployed policy's chain
    deployed_satisfied: bool | None
    policy: str  # the deployed vertex

    def document(self) -> dict:
        return {"policy": self.policy, "value": self.deployed, "satisfied": self.deployed_satisfied}


@dataclass(frozen=True)
class Front:
    objectives: tuple[Objective, ...]
    constraints: tuple[str, ...]
    vertices: tuple[Vertex, ...]
    seconds: float
    selection: SelectionRule
    selected: str | None  # None: do not deploy
    diagnosis: tuple[str, ...] = ()  # why not, when nothing is selected
    randomised: RandomisedOptimum | None = None  # None: not computed (the selection is not of that shape)
    method: str = ""  # which engine solved the weighted sums
    stochastic: bool = False  # over the probability of completing and costs until over (a mission that can fail)
    judged: tuple[TwoJudgements, ...] = ()  # requirements whose value on the deployed policy differs from their own

    def formula(self, o: Objective) -> str:
        """An objective as Storm's query, as this front measures it."""
        return objective_formula(o, self.stochastic)

    def vertex(self, vid: str) -> Vertex:
        return next(v for v in self.vertices if v.id == vid)

    @property
    def deploy(self) -> bool:
        return self.selected is not None


class DomainScalarisation(Scalarisation):
    """A domain's weighted problems: Storm on the whole model, or the search engine on the mission's graph with
    Storm on each policy's run. Values are keyed by the objectives' names."""

    objectives: tuple[Objective, ...]
    stochastic: bool = False

    @property
    def keys(self) -> list[str]:
        return [o.name for o in self.objectives]

    @property
    def directions(self) -> list[str]:
        return [o.direction for o in self.objectives]

    @abstractmethod
    def reverify(self, vid: str, policy: Policy) -> dict[str, tuple[Value, bool | None]]:
        """Every checked requirement on the chain the policy induces."""

    @abstractmethod
    def totals(self, policy: Policy, names: list[str]) -> dict[str, float]:
        """Expected rewards until done on the policy's chain."""

    @abstractmethod
    def chain(self, policy: Policy) -> PolicyChain:
        """The chain the policy induces, for reading it back."""

    @property
    def whole_model(self) -> storm.Built | None:
        """Storm's whole model, for its multi-objective queries (None: not built)."""
        return None

    program: storm.ModelDescription | None = None


class StormScalarisation(DomainScalarisation):
    """Weighted sums as reward vectors of Storm's whole model, minimised with their scheduler."""

    BASE = "Storm's sparse engine on the whole model"

    @property
    def method(self) -> str:
        """How the front was computed; says so when the extreme most likely to complete is not the lexicographic
        corner (refused: a weighted sum instead, which does not claim Storm's greatest probability)."""
        if self.corner is None or self.corner.policy is not None:
            return self.BASE
        return (f"{self.BASE}; the vertex most likely to complete is a weighted sum's (the costs at {EPSILON:g}), not "
                f"the lexicographic corner ({self.corner.why}; Storm's greatest probability of completing is "
                f"{self.corner.pmax:.6g})")

    def __init__(self, mission: Mission, moves: set[str], built: storm.Built, program: storm.ModelDescription,
                 properties: Sequence[storm.Property], stochastic: bool = False):
        self.built = built
        self.program = program
        self.properties = properties  # parsed, one per checked requirement
        self.stochastic = stochastic
        self.target = "end" if stochastic else "done"
        self.objectives = objectives_of(mission, stochastic)
        # the completion probability is minimised as the probability of failing: a step into "stuck" costs 1
        self.vectors = [storm.entry_vector(built, "stuck") if o.name == COMPLETION else
                        storm.reward_vector(built, o.name) for o in self.objectives]
        self.tiebreak = storm.choice_vector(built, moves) * TIE  # moves: the model's move actions
        self.checked = [r for r in mission.requirements if r.checked]
        self.objective_props = [storm.parse_property(program, objective_formula(o, stochastic))
                                for o in self.objectives]
        self.corner: storm.Corner | None = None  # the lexicographic corner, once asked for (None: not asked)

    @property
    def whole_model(self) -> storm.Built:
        return self.built

    def scales(self):
        return [1.0 if o.name == COMPLETION else max(float(np.abs(v).max()), 1e-12)
                for o, v in zip(self.objectives, self.vectors)]

    def weighted(self, coefficients):
        combo = self.tiebreak.copy()
        for o, k, v in zip(self.objectives, coefficients, self.vectors):
            # maximising the completion probability (k < 0) is minimising the probability of failing
            combo = combo + (-k if o.name == COMPLETION else k) * v
        policy = storm.minimise(self.built, self.program, combo, self.target)
        if policy.scheduler is None:
            return None
        return self._values(policy), policy

    def _values(self, policy: storm.Policy) -> dict[str, float]:
        chain = storm.induced_chain(self.built, policy)
        return {o.name: float(storm.check(chain, p).value) for o, p in zip(self.objectives, self.objective_props)}

    def lexicographic(self, first, coefficients):
        """The completion probability's extreme exactly (amarlc.storm.lexicographic_corner): Storm's greatest
        probability of completing, then the least weighted sum of the other objectives (`coefficients` as in
        `weighted`, a maximised one negated, normalised so that their sizes sum to 1, with the tie-break) among the
        policies using only the choices that keep it, checked on its chain. None for another objective's extreme, or
        when Storm has no such corner (`self.corner` says why; then the weighted sum is solved)."""
        if not self.stochastic or self.objectives[first].name != COMPLETION:
            return None
        weights = [(v, k) for o, k, v in zip(self.objectives, coefficients, self.vectors) if o.name != COMPLETION]
        total = sum(abs(k) for _, k in weights)
        if total <= 0:
            return None
        combo = self.tiebreak.copy()
        for v, k in weights:
            combo = combo + (k / total) * v
        self.corner = storm.lexicographic_corner(self.built, self.program, combo, "done", self.target)
        if self.corner.policy is None:
            return None
        return self._values(self.corner.policy), self.corner.policy

    def reverify(self, vid, policy):
        chain = storm.induced_chain(self.built, policy)
        out = {}
        for req, prop in zip(self.checked, self.properties):
            if is_multi(req):  # Storm's multi-objective engine takes no chain: its objectives one by one
                out[req.id] = multi_on_chain(self.program, chain, req)
                continue
            res = storm.check(chain, prop)
            if res.error:
                raise InternalError(f"Storm could not re-check {req.id} on policy {vid}: {res.error}")
            out[req.id] = (res.value, req.satisfied_by(res.value))
        return out

    def totals(self, policy, names):
        chain = storm.induced_chain(self.built, policy)
        return {n: float(storm.check(chain, storm.parse_property(
            self.program, COMPLETION_FORMULA if n == COMPLETION else
            storm_text(Reward(n, "reach", None, target=Atom(self.target))))).value) for n in names}

    def chain(self, policy):
        return PolicyChain(*storm.policy_graph(self.built, policy))


class SearchScalarisation(DomainScalarisation):
    """Weighted sums solved by the search engine (a minimum-cost flow or A*, exact) on the mission's graph;
    each policy is a run, re-checked by Storm on the chain it induces (the run composed with the model)."""

    method = "the search engine on the mission's graph, each policy re-checked by Storm on its run"

    def __init__(self, mission: Mission, session: SearchSession):
        self.session = session
        self.problem = session.problem
        self.model_text = session.input.model_text
        self.ir = session.input.encoded.ir
        self.objectives = objectives_of(mission)
        if mentions_completion(mission):
            raise UnsupportedError("a front over the probability of completing the mission (the search engine's "
                                   "fronts are of costs until the mission is complete; use --engine sparse)")
        self.checked = [r for r in mission.requirements if r.checked]
        self.chains: dict[tuple[str, ...], RunChain] = {c.run.actions: c for c in session.chains}
        for o in self.objectives:
            if o.direction == "max" and (o.name != "goal" or any(m.attributes.reward for m in self.problem.moves)):
                raise UnsupportedError(f"maximising {o.name} (only flags are maximised by search)")

    def scales(self):
        out = []
        for o in self.objectives:
            per_move = [float(self.problem.quantity(m, o.name)) for m in self.problem.moves]
            if o.name == "goal":
                per_move += [float(self.problem.flags_at(loc)) for loc in self.problem.flags]
            out.append(max(per_move + [1e-12]))
        return out

    def weighted(self, coefficients):
        per_quantity: dict[str, float] = {}
        missing = 0.0
        for o, k in zip(self.objectives, coefficients):
            if o.direction == "max":
                missing += -k  # maximise flags: pay for every flag still missing at `done`
            else:
                per_quantity[o.name] = per_quantity.get(o.name, 0.0) + k
        w = search.Weights(per_quantity, per_move=TIE, per_missing_flag=missing)
        out, _ = search.least(self.problem, Atom("done"), w, self.session.budget)
        if out.status == space.BUDGET:
            raise UnsupportedError(f"the search explored {out.explored:,} states (its budget) for one weighted sum")
        if out.run is None:
            return None
        return {o.name: float(out.run.totals[o.name]) for o in self.objectives}, out.run

    def _chain(self, run: search.Run) -> RunChain:
        if run.actions not in self.chains:
            self.chains[run.actions] = recheck(self.model_text, self.ir, run, self.checked)
        return self.chains[run.actions]

    def reverify(self, vid, policy):
        values = self._chain(policy).values
        return {req.id: (values[req.id], req.satisfied_by(values[req.id])) for req in self.checked}

    def totals(self, policy, names):
        return {n: float(policy.totals[n]) for n in names}

    def chain(self, policy):
        return PolicyChain(*self._chain(policy).graph)


@dataclass(frozen=True)
class _Query:
    """An objective as a requirement for the re-check (amarlc.search.recheck reads its id and formula)."""

    id: str
    formula: str


@dataclass(frozen=True)
class _SearchCorner:
    """What the search proved of the front's extreme most likely to complete (`lexicographic`)."""

    probability: float  # the greatest probability of completing, which the vertex attains
    lower: float | None  # the proven lower end of its costs' weighted sum (None: not proven)
    value: float  # the vertex's weighted sum
    settled: bool
    expanded: int  # states expanded
    costs: tuple[str, ...]  # the costs of its weighted sum


class StochasticSearchScalarisation(DomainScalarisation):
    """A stochastic front by the search engine, for a mission whose routes can damage an agent: each weighted sum
    of the costs until the mission is over and the probability of failing (a step into a "stuck" state costs its
    weight, as on Storm's model) is minimised until "end" by the stochastic engine (amarlc.search.stochastic),
    its lower bound the pattern database of that very sum (amarlc.search.penalised.penalised_pattern) where it
    applies, with the sums settled before (`_warm`), else `joint_bound`; the policy it finds is deterministic and ends
    the mission with probability 1, and its values are Storm's on the chain it induces. Where a weighted search
    settles within its budget its policy is optimal for those weights; where it does not, the vertex is the best
    policy found (the front is then an inner approximation, said in the method)."""

    BASE = ("the stochastic search engine on the model with damage (weighted sums until the mission is over), "
            "each policy re-checked by Storm on the chain it induces")
    corner: _SearchCorner | None = None  # the lexicographic extreme, once `lexicographic` found it

    @property
    def method(self) -> str:
        """How the front was computed; says so when it is an inner approximation (a weighted sum the search did
        not settle within its budget: its vertex is the best policy found, its values exact, not proven
        optimal)."""
        open_sums = sum(1 for _, settled in self.searched if not settled)
        if not open_sums and (self.corner is None or self.corner.settled):
            return self.BASE
        base = f"{self.BASE}; {self._corner_text()}" if self.corner is not None else self.BASE
        sums = (f"{plural(open_sums, 'weighted sum')} of {len(self.searched)} did not settle within the search's "
                f"budget ({FRONT_BUDGET:,} states expanded each): " if open_sums else "")
        return (f"{base}; {sums}the front is an inner approximation, its vertices are policies found and their "
                "values exact, but better policies may exist")

    def _corner_text(self) -> str:
        """What is proven of the extreme most likely to complete (`lexicographic`)."""
        probability, lower, value, settled, expanded, costs = astuple(self.corner)
        what = " and ".join(costs) if len(costs) < 3 else "the costs' sum"
        head = (f"the most likely to complete (probability {probability:.6g}) found lexicographically, {what} "
                f"least among the policies that keep that probability")
        if settled:
            return f"{head} (exact, {expanded:,} states expanded)"
        if lower is None:
            return f"{head}: not settled within {LEX_BUDGET:,} states expanded, its {what} not proven least"
        return (f"{head}: not settled within {LEX_BUDGET:,} states expanded, that least proven in [{lower:.6g}, "
                f"{value:.6g}] ({what} of the vertex {value:.6g}, a tie-break of {TIE:g} per move included)")

    def __init__(self, mission: Mission, session: SearchSession):
        from amarlc.search.damage import Stochastic

        self.session = session
        self.problem = session.problem
        self.model_text = session.input.model_text
        self.ir = session.input.encoded.ir
        self.stochastic = True
        self.objectives = objectives_of(mission, True)
        for o in self.objectives:
            if o.name != COMPLETION and (o.direction != "min" or o.name == "goal"):
                raise UnsupportedError(f"maximising {o.name} on a stochastic front by search")
        self.checked = [r for r in mission.requirements if r.checked]
        # the check's (its compiled model, heuristic tables and pattern databases are the front's too), else a new one
        shared = session.report.stochastic
        self.st = shared if isinstance(shared, Stochastic) and shared.problem is self.problem else \
            Stochastic(self.problem, self.problem.encoded)
        model = self.st.model
        self.model = model
        # per state, bounds that do not depend on the weights, computed once for every weighted sum (`bound_of`)
        self.bounds: dict[tuple[str, str], Callable] = {}
        self.labels: dict[str, Callable] = {}  # the labels the searches ask, remembered (`label`)
        self.found: list[dict] = []  # the policies of the weighted sums so far (tried again when one does not settle)
        stuck = model.labels.get("stuck")
        self.stuck = _remembered(stuck) if stuck is not None else None  # asked of every outcome of every choice
        self.moves = {i for i, a in enumerate(model.actions) if a not in ("done", "end", "stop")}
        self.queries = [_Query(o.name, objective_formula(o, True)) for o in self.objectives]
        self.chains: dict[str, RunChain] = {}
        self.searched: list[tuple[int, bool]] = []  # per weighted sum: states expanded, settled
        self.abstract: dict = {}  # the pattern databases' abstract state of each state, per pattern (`penalised`)
        self.settled: list[tuple[np.ndarray, Callable, Callable]] = []  # per weighted sum settled: its coefficients,
        # its search's proven lower bounds and its own bound (`_warm`)

    def bound_of(self, name: str, until: str) -> Callable:
        """A bound per state, remembered across the weighted sums: for a cost, its least until the mission is over
        (`until` "over": amarlc.search.damage.Stochastic.over_bound) or the least a run that completes the mission
        pays ("done": the relaxation's least cost to done); for the completion probability, an upper bound."""
        key = (name, until)
        if key not in self.bounds:
            if name == COMPLETION:
                f = self.st.probability(Atom("done")).heuristic
            elif until == "over":
                f = self.st.over_bound(name)
            else:
                f = self.st.cost(name, Atom("done")).heuristic
            self.bounds[key] = _remembered(f)
        return self.bounds[key]

    def label(self, name: str) -> Callable:
        """A label of the model as a function of a state, each state's truth remembered across the weighted sums (the
        search asks it of every state it meets: "end" computes whether the state is stuck)."""
        if name not in self.labels:
            self.labels[name] = _remembered(self.st.target(Atom(name)))
        return self.labels[name]

    def penalised(self, weights: list[tuple[str, float]], penalties: list[float]) -> list[Callable] | None:
        """Per penalty l, the pattern database's lower bound of the least expected weighted cost until the mission
        is over plus l if it ends stuck (amarlc.search.penalised.penalised_pattern); None where the pattern database
        does not apply. Each state's abstract state is remembered across the sums (`abstract`), so a value is one
        lookup in the table: cheaper than remembering it (a search asks it once per state it meets)."""
        return penalised_pattern(self.st, {name: k for name, k in weights if k > 0}, penalties, TIE,
                                 memo=self.abstract)

    def scales(self):
        out = []
        for o in self.objectives:
            if o.name == COMPLETION:
                out.append(1.0)
                continue
            out.append(max([float(self.problem.quantity(m, o.name)) for m in self.problem.moves] + [1e-12]))
        return out

    def weighted(self, coefficients):
        from amarlc.search import stochastic

        model = self.model
        weights = []
        fail = 0.0
        for o, k in zip(self.objectives, coefficients):
            if o.name == COMPLETION:
                fail = -k  # maximising the completion probability is minimising the probability of failing
            else:
                weights.append((o.name, k))
        stuck = self.stuck
        paid = _weighted_reward(model, weights)
        moves = self.moves

        def reward(action: int, s, outcomes) -> float:
            r = paid(action, s)
            if fail:
                q = 0.0
                for p, t in outcomes:
                    if stuck(t):
                        q += p
                r += fail * q
            return r + (TIE if action in moves else 0.0)

        joint = joint_bound([(self.bound_of(name, "over"), self.bound_of(name, "done"), k)
                             for name, k in weights if k > 0], fail, self.bound_of(COMPLETION, "done"))
        # the pattern database of this very sum (its moves' tie-break left out), where it applies: sharper than the
        # joint bound on map A with damage (the completing vertex's sum 1.6932 at the initial state, optimum 1.7038)
        tables = self.penalised(weights, [fail])
        own = tables[0] if tables is not None else joint
        vector = np.array([fail] + [k for _, k in weights], dtype=float)  # the sum's coefficients, each >= 0
        heuristic = self._warm(vector, own, tables[0].moves + 1) if tables is not None else own

        objective = stochastic.Objective("cost", self.label("end"), heuristic, "", reward)
        solved = stochastic.solve(model, objective, FRONT_BUDGET, decided=lambda lo, hi: True)
        self.searched.append((solved.expanded, solved.converged))
        if solved.converged and solved.lows is not None:
            self.settled.append((vector, solved.lows, own))
        policy, value = solved.policy, solved.value
        if not solved.converged:
            # not settled: the policies the check found (the most likely to complete among them), each closed
            # greedily where it stops, and those of the weighted sums before, may be better for these weights
            for seed in self.session.report.policies:
                alt = stochastic.completed(model, objective, seed, stochastic.CLOSING)
                if alt is not None:
                    v = stochastic.evaluate(model, alt, objective)
                    if v < value:
                        policy, value = alt, v
            for alt in self.found:
                v = stochastic.evaluate(model, alt, objective)
                if v < value:
                    policy, value = alt, v
        if policy and value != float("inf") and all(policy is not f for f in self.found):
            self.found.append(policy)
        if not policy or value == float("inf"):
            return None
        return self._values(policy)

    def _warm(self, vector: np.ndarray, own: Callable, moves: int) -> Callable:
        """The sum's lower bound `own`, and where its coefficients are a combination a x u + b x v (a, b >= 0) of two
        sums settled before (u, v; or v = failing alone, whose least is at least 1 - the completion probability's
        upper bound), the larger of it and a x Lu(s) + b x Lv(s), Lu the proven lower bound of u's search where it
        explored s and its own bound elsewhere: the least of a sum of two objectives is at least the sum of their
        least (the moves' tie-break, TIE per move whatever the weights, counted once: less (a + b - 1) x TIE per
        move when a + b > 1, at most `moves` of them). The two nearest in direction are taken."""
        completes = self.bound_of(COMPLETION, "done")
        failing = np.zeros(len(vector))
        failing[0] = 1.0
        known = [*self.settled, (failing, lambda s: None, lambda s: 1.0 - completes(s))]
        unit = vector / max(float(np.linalg.norm(vector)), 1e-300)
        best = None
        for n in range(len(known)):
            for m in range(n + 1, len(known)):
                u, v = known[n][0], known[m][0]
                basis = np.stack([u, v], axis=1)
                (a, b), *_ = np.linalg.lstsq(basis, vector, rcond=None)
                if a < 0 or b < 0 or np.linalg.norm(basis @ np.array([a, b]) - vector) > 1e-9 * np.linalg.norm(vector):
                    continue
                spread = float(np.dot(u / np.linalg.norm(u), unit) + np.dot(v / np.linalg.norm(v), unit))
                if best is None or spread > best[0]:
                    best = (spread, float(a), float(b), known[n], known[m])
        if best is None:
            return own
        _, a, b, (_, lows_u, own_u), (fv, lows_v, own_v) = best
        extra = max(0.0, a + b - 1.0) * TIE * moves

        def combined(s) -> float:
            lu = lows_u(s)
            lv = lows_v(s)
            return a * (own_u(s) if lu is None else lu) + b * (own_v(s) if lv is None else lv) - extra

        def bound(s) -> float:
            return max(own(s), combined(s))

        if fv is not failing:
            return bound

        def bound_failing(s) -> float:
            # v is failing alone (always the last known): its bound 1 - U(s) is at most 1 (U >= 0, and rounding is
            # monotone), so where `own` is at least the combination with 1 in its place, it is the larger, and the
            # completion's upper bound U (the dearest part of the bound to compute) is not needed; else `combined`,
            # with u's part computed once (lows_v is None everywhere: v's bound is own_v)
            o = own(s)
            lu = lows_u(s)
            xu = a * (own_u(s) if lu is None else lu)
            if o >= xu + b * 1.0 - extra:
                return o
            return max(o, xu + b * own_v(s) - extra)

        return bound_failing

    def _values(self, policy: dict) -> tuple[dict[str, float], search.Run]:
        """The policy as a run, and its objectives' values: Storm's, on the chain it induces."""
        from amarlc.search.explicit import policy_module

        run = search.Run((), (), (), {}, False, policy_module(self.model, policy), len(policy))
        values = self._chain(run).values
        return {o.name: float(values[o.name]) for o in self.objectives}, run

    def lexicographic(self, first, coefficients):
        """The completion probability's extreme exactly (amarlc.search.stochastic.lexicographic): the greatest
        probability of completing, then the least weighted sum of the costs (`coefficients`, normalised to sum 1)
        among the policies that keep it, within LEX_BUDGET expansions; its lower bound per state is the larger of the
        penalised pattern databases' Lagrangian bounds (amarlc.search.penalised.lexicographic_bound, penalties
        LEX_PENALTY and 10 x LEX_PENALTY times the relaxed bound at the initial state) where they apply, else, for
        each cost, the larger of its least until over and U(s) x the relaxation's least cost to done (a policy that
        keeps the greatest probability completes with probability U(s) from every state it reaches, and a run that
        completes pays at least that). None for another objective's extreme, or when the search has no such policy
        (then the weighted sum is solved)."""
        from amarlc.search import stochastic

        if self.objectives[first].name != COMPLETION:
            return None
        model = self.model
        weights = [(o.name, k) for o, k in zip(self.objectives, coefficients) if o.name != COMPLETION and k > 0]
        total = sum(k for _, k in weights)
        if not weights or total <= 0:
            return None
        weights = [(name, k / total) for name, k in weights]
        completes = self.bound_of(COMPLETION, "done")
        bounds = [(self.bound_of(name, "over"), self.bound_of(name, "done"), k) for name, k in weights]

        paid = _weighted_reward(model, weights)
        moves = self.moves

        def reward(action: int, s, outcomes) -> float:
            return paid(action, s) + (TIE if action in moves else 0.0)

        def relaxed(s) -> float:
            u = completes(s)  # 0: the policy is stuck surely from here, and pays at least the least until over
            return sum(k * max(o(s), u * d(s) if u > 0 else 0.0) for o, d, k in bounds)

        heuristic = relaxed
        first = relaxed(model.init)
        penalties = [LEX_PENALTY * max(first, 1e-6), 10 * LEX_PENALTY * max(first, 1e-6)]
        tables = self.penalised(weights, penalties)
        if tables is not None:
            # a tight policy completes with probability at least U(s) less the tightness's tolerance over each move
            slack = (tables[0].moves + 1) * (stochastic.LEX_TOLERANCE + 1e-15) + 1e-12
            parts = [lexicographic_bound(t, k, completes, slack) for t, k in zip(tables, penalties)]

            def heuristic(s) -> float:
                return max([f(s) for f in parts])

        done = self.label("done")
        second = stochastic.Objective("cost", self.label("end"), heuristic, "", reward)
        found = stochastic.lexicographic(model, completes, done, second, LEX_BUDGET)
        if found is None:
            return None
        solved = found.solved
        policy, value = solved.policy, solved.value
        if not solved.converged:  # the policies found before, where they keep the greatest probability
            likely = stochastic.Objective("prob", done, lambda s: 1.0)
            seeds = [stochastic.completed(model, second, seed, stochastic.CLOSING)
                     for seed in self.session.report.policies]
            for alt in [*seeds, *self.found]:
                if alt is None:
                    continue
                v = stochastic.evaluate(model, alt, second)
                if v < value and abs(stochastic.evaluate(model, alt, likely) - found.probability) <= 1e-9:
                    policy, value = alt, v
        if not policy or math.isinf(value):
            return None
        self.corner = _SearchCorner(found.probability, solved.lower if found.proven else None, value,
                                    solved.converged, solved.expanded, tuple(name for name, _ in weights))
        self.found.append(policy)
        return self._values(policy)

    def _chain(self, run: search.Run) -> RunChain:
        if run.policy not in self.chains:
            self.chains[run.policy] = recheck(self.model_text, self.ir, run, [*self.checked, *self.queries])
        return self.chains[run.policy]

    def reverify(self, vid, policy):
        values = self._chain(policy).values
        return {req.id: (values[req.id], req.satisfied_by(values[req.id])) for req in self.checked}

    def totals(self, policy, names):
        values = self._chain(policy).values
        out = {}
        for n in names:
            if n not in values:
                f = COMPLETION_FORMULA if n == COMPLETION else storm_text(Reward(n, "reach", "min",
                                                                                 target=Atom("end")))
                self.chains.pop(policy.policy)
                self.queries.append(_Query(n, f))
                values = self._chain(policy).values
            out[n] = float(values[n])
        return out

    def chain(self, policy):
        return PolicyChain(*self._chain(policy).graph)


def _weighted_reward(model, weights: list[tuple[str, float]]) -> Callable:
    """(action, state) -> the sum of k x the action's `name` reward over `weights` (name, k; k = 0 left out), added
    from 0 in their order; for an action whose rewards are all unguarded (`model.fixed`) that sum is made once, not
    once per choice of every state a weighted search expands."""
    items = [(name, k) for name, k in weights if k]
    cost_of = model.reward
    known: dict[int, float] = {}
    for action in range(len(model.actions)):
        if all(action in model.fixed.get(name, {}) for name, _ in items):
            r = 0.0
            for name, k in items:
                r += k * model.fixed[name][action]
            known[action] = r

    def paid(action: int, s) -> float:
        r = known.get(action)
        if r is None:
            r = 0.0
            for name, k in items:
                r += k * cost_of(name, action, s)
        return r

    return paid


def _remembered(f: Callable) -> Callable:
    """f, each state's value computed once."""
    memo: dict = {}

    def g(s):
        v = memo.get(s)
        if v is None:
            v = memo[s] = f(s)
        return v

    return g


def joint_bound(costs: list[tuple[Callable, Callable, float]], fail: float,
                completes: Callable) -> Callable:
    """A lower bound of a stochastic front's weighted sum, fail x P(stuck) + sum of k x cost until over, from a
    state, over the policies that end the mission with probability 1. With P the probability of completing (then
    1 - P of being stuck), a run that completes pays at least the relaxation's least to done D, so each expected
    cost is at least both its bound until over O and P x D; P is at most the completion's upper bound U. The sum is
    so at least the least of f(P) = fail x (1 - P) + sum k x max(O, P x D) over P in [0, U]; f is convex and
    piecewise linear, so that least is at P = 0, P = U or a breakpoint O / D. Never below the weighted sum of each
    objective's bound (f(U) and f(0) both are at least it), and much above it where failing weighs more than the
    costs: a policy cannot both complete (paying D) and fail cheaply (the lexicographic corner)."""

    def bound(s) -> float:
        u = completes(s) if fail > 0 else 0.0
        parts = [(o(s), d(s), k) for o, d, k in costs]
        if any(math.isinf(o) for o, _, _ in parts):
            return math.inf
        points = {0.0, u}
        for o, d, _ in parts:
            if 0 < o < d and not math.isinf(d) and o / d < u:
                points.add(o / d)
        best = math.inf
        for p in points:
            if p > 0 and any(math.isinf(d) for _, d, _ in parts):
                continue  # completing is impossible (a completing run would pay infinitely)
            v = fail * (1.0 - p) + sum(k * max(o, p * d) for o, d, k in parts)
            best = min(best, v)
        return best

    return bound


# --- the evidence for each vertex --------------------------------------------------------------------------


class Evidence:
    """The front's vertices P1, P2, ...: every requirement re-checked on each policy's chain, the quantities the
    selection compares evaluated there too, and (if asked) Storm's curve check, the queries side by side, each
    within the budget the model's size allows."""

    def __init__(self, backend: DomainScalarisation, storm_timeout: float, jobs: int = 1,
                 progress: Callable[[str], None] | None = None):
        self.backend = backend
        self.objectives = backend.objectives
        self.storm_timeout = storm_timeout
        self.jobs = jobs
        self.say = progress or (lambda _m: None)

    def vertices(self, candidates: list[Candidate], quantities: list[str],
                 check_with_storm: bool) -> tuple[Vertex, ...]:
        ids = [f"P{i}" for i in range(1, len(candidates) + 1)]
        checks = [self.backend.reverify(vid, c.policy) for vid, c in zip(ids, candidates)]
        curves: list[CurveCheck | None] = [None] * len(candidates)
        if check_with_storm:
            self.say(f"asking Storm whether {', '.join(ids)} are on its Pareto curve ...")
            curves = self.storm_curve_checks(candidates)
        return tuple(Vertex(vid, {**c.values, **self.other_values(c, quantities)}, c.weights, c.policy, check, curve)
                     for vid, c, check, curve in zip(ids, candidates, checks, curves))

    def other_values(self, c: Candidate, names: list[str]) -> dict[str, float]:
        """Expected rewards until done that are not objectives of the front, on the candidate's chain."""
        missing = [n for n in names if n not in c.values]
        return self.backend.totals(c.policy, missing) if missing else {}

    def curve_query(self, c: Candidate) -> tuple[str, int] | None:
        """Storm's numerical multi-objective query for the candidate: the best value of one objective given
        the others at the candidate's values, for policies completing the mission with probability 1; and
        the index of that objective. None: no such query (fewer than two objectives, none minimised)."""
        mins = [i for i, o in enumerate(self.objectives) if o.direction == "min"]
        if not mins or len(self.objectives) < 2:
            return None
        k = mins[-1]
        stochastic = self.backend.stochastic
        parts = [objective_formula(self.objectives[k], stochastic)] + ([] if stochastic else [STORM_SURELY])
        for i, o in enumerate(self.objectives):
            if i == k:
                continue
            value = c.values[o.name]
            slack = 1e-6 * max(1.0, abs(value))
            op, limit = ("<=", value + slack) if o.direction == "min" else (">=", value - slack)
            parts.append(reward_bound(o.name, op, limit, stochastic))
        return "multi(" + ", ".join(parts) + ")", k

    def storm_curve_checks(self, candidates: list[Candidate]) -> list[CurveCheck]:
        """Is each candidate on Storm's own Pareto curve?"""
        queries = [self.curve_query(c) for c in candidates]
        built = self.backend.whole_model
        budget = multi_budget(built, self.storm_timeout)
        if built is None or budget is None:
            why = skip_reason(built)
            return [CurveCheck("not applicable") if q is None else CurveCheck(why, q[0]) for q in queries]
        asked = [q[0] for q in queries if q is not None]
        start = time.perf_counter()
        answers = iter(storm.numerical_multi_many(built, self.backend.program, asked, budget, self.jobs))
        seconds = time.perf_counter() - start
        out = []
        for c, q in zip(candidates, queries):
            if q is None:
                out.append(CurveCheck("not applicable"))
                continue
            query, k = q
            value = next(answers)
            target = c.values[self.objectives[k].name]
            if value is None:
                out.append(CurveCheck(f"no answer within {budget:g} s", query))
            elif value != value:
                out.append(CurveCheck("off Storm's curve (Storm finds the point infeasible)", query))
            else:
                precision = 2e-3 * max(1.0, abs(target))
                out.append(CurveCheck("on Storm's curve" if abs(value - target) <= precision else "off Storm's curve",
                                      query, value, target, round(seconds, 3)))
        return out


NOT_ASKED = "not asked (--storm-check)"
"""Storm's answer to a cross-check that was not asked for (the randomised optimum without --storm-check)."""

MULTI_MAX_STATES = 2_000_000  # Storm's multi-objective queries never answered within minutes beyond (map A)


def multi_budget(built: storm.Built | None, timeout: float) -> float | None:
    """Seconds one of Storm's multi-objective queries may take on this model: more for a larger model, at
    most `timeout`; None when the model is too large for them to answer (or Storm did not build it)."""
    if built is None or built.stats.states > MULTI_MAX_STATES:
        return None
    return min(timeout, max(20.0, built.stats.states / 5000))


def skip_reason(built: storm.Built | None) -> str:
    if built is None:
        return "skipped: Storm did not build the whole model (the search engine answered)"
    return (f"skipped: Storm's multi-objective queries do not answer in reasonable time on "
            f"{built.stats.states:,} states (more than {MULTI_MAX_STATES:,})")
