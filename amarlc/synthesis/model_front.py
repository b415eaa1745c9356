"""Trade-offs on a user's own model (`uses model`): Storm's Pareto front, and a policy per vertex where Storm
can give one.

Storm's Pareto query (`multi(Pmax=? [...], R{..}min=? [...])`) runs in a forked process with a time limit; the
front's vertices come from its under-approximation's halfspaces. Storm 2.0 gives no scheduler for a
multi-objective result from Python, so the policies come from dichotomic weighted sums, as for domain fronts:
where every objective is a sum of rewards per choice over the same horizon (every one an expected reward until
one and the same condition, or every one an expected total), as reward vectors minimised with their scheduler
(deterministic, memoryless); otherwise by Storm's weight-vector checker (developer API), whose scheduler may
need memory. Each vertex's values are Storm's values on the chain its policy induces, and every requirement is
checked again there. An objective with a step or reward bound gets no policy (Storm gives none for those): the
front is then Storm's values alone, with the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable, Mapping

import numpy as np

from amarlc import storm
from amarlc.front.mission import Requirement, RequirementKind
from amarlc.ir.formula import Multi, Prob, Reward, RewardUntil, Until
from amarlc.ir.pctl import storm_text
from amarlc.synthesis.dichotomic import FrontBuilder, Scalarisation
from amarlc.synthesis.policy import Rechecked, Value
from amarlc.verify import Checked, check_requirement, is_multi, multi_on_chain

TOLERANCE = 1e-6  # Storm's values of reward vectors on a chain: this close (relative) is one point
POINT_PRECISION = 1e-3  # a point of Storm's weight-vector checker against the policy's values on its chain


@dataclass(frozen=True)
class ModelObjective:
    formula: str  # Storm's text, with its direction
    direction: str  # "min" | "max"

    def document(self) -> dict:
        return {"formula": self.formula, "direction": self.direction}


@dataclass(frozen=True)
class ModelVertex(Rechecked):
    """A deterministic memoryless policy at a vertex of the front, with its evidence."""

    id: str
    values: tuple[float, ...]  # each objective on the chain the policy induces
    weights: tuple[float, ...]
    checks: Mapping[str, tuple[Value, bool | None]]  # requirement -> (value, holds) on that chain
    choices: tuple[tuple[dict, str], ...]  # the states it reaches: (state valuation, action label)
    on_storm_front: bool | None  # None: Storm's front is not known
    memory: int = 1  # memory states the policy needs (> 1: not written as state -> action; < 0: randomised)

    def document(self, requirement: str, full: bool = True) -> dict:
        """The vertex; `full` with the policy itself (state valuation -> action label), else its file."""
        out = {"id": self.id, "values": list(self.values), "weights": list(self.weights), "safe": self.safe,
               "fails": self.failed, "on_storm_front": self.on_storm_front,
               "requirements": {rid: {"value": v, "satisfied": ok} for rid, (v, ok) in self.checks.items()}}
        if self.memory != 1:
            out["memory"] = abs(self.memory)
            kind = "is randomised" if self.memory < 0 else f"needs {self.memory} memory states"
            out["policy"] = (f"Storm's scheduler {kind}: not written as state -> action; its values are re-checked "
                             "on the chain it induces")
        elif full:
            out["policy"] = [{"state": s, "action": a} for s, a in self.choices]
        else:
            out["file"] = f"policies/{requirement}-{self.id}.json"
        return out


@dataclass(frozen=True)
class ModelFront:
    """One trade-off of a user's model: Storm's front and the vertex policies (or why there are none)."""

    requirement: str
    objectives: tuple[ModelObjective, ...]
    query: str
    storm_points: tuple[tuple[float, ...], ...]
    storm_status: str  # "computed", or why Storm's front is missing
    storm_seconds: float
    vertices: tuple[ModelVertex, ...]
    no_policy: str | None  # why there are no policies (None: there are)
    method: str = ""  # how the policies were found

    def document(self, full: bool = False) -> dict:
        return {"requirement": self.requirement, "query": self.query,
                "objectives": [o.document() for o in self.objectives],
                "storm": {"status": self.storm_status, "points": [list(p) for p in self.storm_points],
                          "seconds": round(self.storm_seconds, 3),
                          "note": "vertices of Storm's under-approximation of the front (from its halfspaces); "
                                  "points between them need randomised policies"},
                "policies": [v.document(self.requirement, full) for v in self.vertices],
                **({"method": self.method} if self.method else {}),
                **({"no_policy": self.no_policy} if self.no_policy else {})}

    @property
    def selection(self) -> None:
        """No selection: a trade-off of a user's model is reported whole, no policy is chosen from it."""
        return None

    def files(self) -> dict[str, dict]:
        """policies/<requirement>-<vertex>.json: each vertex's policy, as state valuations -> action labels."""
        return {f"policies/{self.requirement}-{v.id}.json": {
            "requirement": self.requirement, "objectives": [o.document() for o in self.objectives],
            **v.document(self.requirement, True)} for v in self.vertices}


def pareto_requirements(mission) -> list[Requirement]:
    return [r for r in mission.requirements if r.kind == RequirementKind.PARETO and isinstance(r.ir, Multi)]


def preconditions(policies: bool, built: storm.Built) -> str | None:
    """Why no policy is computed at all (None: policies are computed)."""
    if not policies:
        return "no policies were asked for (amarlc check computes none; amarlc compile and pareto do, unless " \
            "--no-policies)"
    if not built.model.has_choice_labeling():
        return "the model was not built with choice labels"
    return None


def recipe_issue(objectives: tuple) -> str | None:
    """Why the weighted-sum recipe (rewards per choice) does not apply to these objectives (None: it does)."""
    if any(not isinstance(o, Reward) for o in objectives):
        kinds = "a probability" if any(isinstance(o, Prob) for o in objectives) else "a long-run fraction"
        return (f"an objective is {kinds}, not a sum of rewards per choice, so weighted sums of rewards do not "
                "apply (and Storm 2.0's Pareto results give no scheduler to Python)")
    kinds = {"reach" if o.kind == "time" else o.kind for o in objectives}  # T: one per step until the target
    if kinds - {"reach", "total"}:
        return ("an objective is bounded in steps or taken in the long run, so its optimal policies need memory "
                "(a step counter) that a memoryless weighted-sum policy lacks")
    if len(kinds) > 1 or len({storm_text(o.target) for o in objectives if o.target is not None}) > 1:
        return ("the objectives are counted over different horizons (different conditions, or until a condition "
                "and in total), so no single weighted reward covers them all")
    return None


def model_fronts(checked: Checked, policies: bool, timeout: float, say: Callable[[str], None]
                 ) -> tuple[ModelFront, ...]:
    """Every trade-off of a user's model, on the model Storm built (sparse)."""
    built = checked.built
    out = []
    for req in pareto_requirements(checked.mission):
        objectives = tuple(ModelObjective(storm_text(o), o.direction or "min") for o in req.ir.objectives)
        if built is None or built.engine != "sparse":
            out.append(ModelFront(req.id, objectives, req.formula, (), "Storm's multi-objective queries need the "
                                  "sparse engine: use --engine sparse", 0.0, (), "the model was not built sparse"))
            continue
        starts = storm.initial_state_count(built)
        if starts > 1:
            why = f"Storm's multi-objective queries take a model with one initial state; this one has {starts}"
            out.append(ModelFront(req.id, objectives, req.formula, (), why, 0.0, (), why))
            continue
        say(f"computing Storm's Pareto front of {req.id} (at most {timeout:g} s) ...")
        answer = storm.multi_queries(built, checked.program, [req.formula], timeout, precision="1/10000")[0]
        if answer.kind == "pareto":
            points, status = answer.points, "computed"
            points = tuple(p for p in points if not _dominated(p, points, objectives))
        else:
            points = ()
            status = answer.error or f"no answer ({answer.kind})"
        why = preconditions(policies, built)
        recipe = recipe_issue(req.ir.objectives)
        vertices: tuple[ModelVertex, ...] = ()
        method = ""
        known = points if answer.kind == "pareto" else None
        if why is None and recipe is None:
            say(f"weighted sums for the policies of {req.id} ...")
            method = WEIGHTED
            vertices = _vertices(checked, RewardScalarisation(checked, req), known)
            if not vertices:
                why = ("no policy reaches the objectives' condition with probability 1, so every weighted sum is "
                       "infinite (a weighted sum until a condition counts only policies that reach it)")
        elif why is None:
            bounded = step_bounded(req.ir.objectives)
            if bounded or answer.kind != "pareto":
                why = recipe + ("; and Storm gives no scheduler for objectives with a step or reward bound (its "
                                "scheduler retrieval is only implemented for objectives without one)" if bounded else
                                "; and Storm's own front did not come back, so its weight-vector checker is not tried")
            else:
                say(f"Storm's weight-vector checker for the policies of {req.id} ...")
                method = CHECKER
                try:
                    vertices = _vertices(checked, CheckerScalarisation(checked, req), known)
                except ValueError as exc:
                    why = f"{recipe}; and Storm's weight-vector checker failed: {exc}"
                if not vertices and why is None:
                    why = f"{recipe}; and Storm's weight-vector checker gave no finite point"
        out.append(ModelFront(req.id, objectives, req.formula, points, status, answer.seconds, vertices, why,
                              method if vertices else ""))
    return tuple(out)


WEIGHTED = ("weighted sums of the rewards per choice, each minimised by Storm's single-objective engine with its "
            "policy (deterministic, memoryless; only policies that reach the objectives' condition with "
            "probability 1 count)")
CHECKER = ("Storm's weight-vector checker (developer API): for each weight vector a point of Storm's front and a "
           "deterministic policy reaching it, with memory where it needs some")


def step_bounded(objectives) -> bool:
    """Whether an objective has a step or reward bound (Storm gives no scheduler for those)."""
    for o in objectives:
        if isinstance(o, Reward) and o.kind == "cumulative":
            return True
        path = getattr(o, "path", None)
        if isinstance(path, RewardUntil) or (isinstance(path, Until) and not path.steps.trivial):
            return True
    return False


def _better(a: tuple, b: tuple, objectives) -> bool:
    """a at least as good as b in every objective, and better in one."""
    signs = [1 if o.direction == "min" else -1 for o in objectives]
    tol = [1e-6 * max(1.0, abs(y)) for y in b]  # Storm's values are approximations (precision 1e-4)
    ge = all(s * x <= s * y + e for s, x, y, e in zip(signs, a, b, tol))
    return ge and any(s * x < s * y - e for s, x, y, e in zip(signs, a, b, tol))


def _dominated(p: tuple, points, objectives) -> bool:
    return any(_better(q, p, objectives) for q in points if q != p)


@dataclass(frozen=True)
class ModelPolicy:
    """A policy of a user's model found for one weight vector, with the memory it needs (1: memoryless and
    deterministic; more: memory states; negative: randomised)."""

    policy: storm.Policy
    memory: int = 1


class ModelScalarisation(Scalarisation):
    """One trade-off's weighted problems on Storm's model of a user's file: values by objective position, each
    Storm's value on the chain the policy induces."""

    def __init__(self, checked: Checked, req: Requirement):
        self.built = checked.built
        self.program = checked.program
        self.objectives = req.ir.objectives
        self.keys = list(range(len(self.objectives)))
        self.directions = [o.direction or "min" for o in self.objectives]
        n = self.built.model.nr_choices
        self.vectors = [np.ones(n) if not isinstance(o, Reward) or o.kind == "time" else
                        storm.choice_rewards(self.built, o.structure) for o in self.objectives]
        target = getattr(self.objectives[0], "target", None)
        self.target = None if target is None else storm_text(target)
        self.props = [storm.parse_property(self.program, storm_text(replace(o, direction=None, bound=None)))
                      for o in self.objectives]

    def scales(self) -> list[float]:
        return [max(float(np.abs(v).max()), 1e-12) for v in self.vectors]

    def _values(self, policy: storm.Policy) -> tuple[float, ...]:
        chain = storm.induced_chain(self.built, policy)
        return tuple(float(storm.check(chain, p).value) for p in self.props)

    def _found(self, values: tuple[float, ...], policy: storm.Policy, memory: int):
        if any(math.isinf(v) or math.isnan(v) for v in values):
            return None
        return dict(enumerate(values)), ModelPolicy(policy, memory)


class RewardScalarisation(ModelScalarisation):
    """Weighted sums as reward vectors per choice, minimised by Storm's single-objective engine with their
    scheduler (deterministic, memoryless)."""

    method = WEIGHTED
    precision = TOLERANCE

    def weighted(self, coefficients):
        combo = sum(c * v for c, v in zip(coefficients, self.vectors))
        policy = storm.weighted_policy(self.built, self.program, np.asarray(combo), self.target)
        if policy.scheduler is None:
            return None
        return self._found(self._values(policy), policy, 1)


class CheckerScalarisation(ModelScalarisation):
    """Storm's weight-vector checker (any objective without a step bound): a deterministic policy per weight
    vector, with memory where it needs some."""

    method = CHECKER
    precision = POINT_PRECISION  # the checker's points are Storm's approximations

    def __init__(self, checked: Checked, req: Requirement):
        super().__init__(checked, req)
        self.checker = storm.WeightVectorChecker(self.built, self.program, req.formula)

    def weighted(self, coefficients):
        # the checker takes each objective's direction from the query: its weights are the coefficients' sizes.
        # Its point is not used: for an invariant (G) Storm 2.0 reports it wrongly (measured on its consensus
        # model); the policy's values on the chain it induces are what counts
        _, policy, memory = self.checker.solve([abs(c) for c in coefficients])
        values = self._values(policy)
        if memory > 1 or not policy.scheduler.deterministic:  # the first memory state's choices may do
            simple = self.checker.memoryless(policy)
            if simple.scheduler.deterministic and _same(self._values(simple), values):
                policy, memory = simple, 1
        if not policy.scheduler.deterministic:
            memory = -abs(memory)  # randomised: written as neither state -> action nor with memory
        return self._found(values, policy, memory)


def _vertices(checked: Checked, backend: ModelScalarisation, storm_points) -> tuple[ModelVertex, ...]:
    """The front's vertices by the dichotomic search, each re-checked on the chain its policy induces."""
    out = []
    for i, c in enumerate(FrontBuilder(backend).run(), 1):
        vid = f"P{i}"
        values = tuple(c.values[k] for k in backend.keys)
        policy: ModelPolicy = c.policy
        out.append(ModelVertex(vid, values, c.weights, reverify(checked, vid, policy.policy),
                               readable(backend.built, policy.policy) if policy.memory == 1 else (),
                               _on_front(values, storm_points), policy.memory))
    return tuple(out)


def _on_front(values, storm_points) -> bool | None:
    if storm_points is None:
        return None
    return any(all(abs(a - b) <= 2e-3 * max(1.0, abs(b)) for a, b in zip(values, p)) for p in storm_points)


def _same(a, b, tolerance: float = TOLERANCE) -> bool:
    return all(abs(x - y) <= tolerance * max(1.0, abs(y)) for x, y in zip(a, b))


def readable(built: storm.Built, policy: storm.Policy) -> tuple[tuple[dict, str], ...]:
    """The states the policy reaches from the initial state, each with its valuation and the action taken."""
    _, graph = storm.policy_graph(built, policy)
    return tuple((valuation, action) for _, (valuation, action, _) in sorted(graph.items()))


def reverify(checked: Checked, vid: str, policy: storm.Policy) -> dict[str, tuple[Value, bool | None]]:
    """Every checked requirement on the chain the policy induces: single objectives as Storm checks them there;
    a multi-objective one by checking each of its objectives (a threshold holds or not; the optimised one is
    the value, when every threshold holds)."""
    chain = storm.induced_chain(checked.built, policy)
    reqs = [r for r in checked.mission.requirements if r.checked]
    out: dict[str, tuple[Value, bool | None]] = {}
    for req, prop in zip(reqs, checked.properties):
        if is_multi(req):
            out[req.id] = multi_on_chain(checked.program, chain, req)
            continue
        res = check_requirement(chain, prop, req)
        out[req.id] = (res.value, req.satisfied_by(res.value)) if not res.error else (None, None)
    return out
