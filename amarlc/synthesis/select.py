"""Choosing the policy to deploy (the thesis's Algorithm 7), saying why none can be when so ("do not
deploy"), and what randomised policies could reach instead."""

from __future__ import annotations

from typing import Mapping

from amarlc import storm
from amarlc.front.mission import Mission, RequirementKind
from amarlc.front.objectives import Constraint, Objective, Selection
from amarlc.ir.formula import Bound
from amarlc.synthesis.front import (
    NOT_ASKED,
    STORM_SURELY,
    RandomisedOptimum,
    SelectionRule,
    TwoJudgements,
    Vertex,
    multi_budget,
    objective_formula,
    reward_bound,
    skip_reason,
)
from amarlc.verify import RequirementResult


def selection_rule(mission: Mission, objectives: tuple[Objective, ...]) -> SelectionRule:
    """The mission's selection sentence; without one, the best first objective among the safe policies."""
    for r in mission.requirements:
        if r.selection is not None:
            return SelectionRule(r.selection, r.id, r.text)
    o = objectives[0]
    return SelectionRule(Selection(o, (), True), None, f"(no selection sentence: the "
                         f"{'least' if o.direction == 'min' else 'most'} {o.name} among the safe policies)")


def _meets(v: Vertex, c: Constraint) -> bool:
    return Bound(c.op, c.value).holds(v.values[c.name])


def meets(v: Vertex, rule: SelectionRule) -> bool:
    return all(_meets(v, c) for c in rule.selection.constraints)


def best(vertices: tuple[Vertex, ...], rule: SelectionRule) -> str | None:
    """Among policies meeting every requirement and the selection's own bounds, the best for the
    selection's objective; None means: do not deploy."""
    candidates = [v for v in vertices if v.safe and meets(v, rule)]
    if not candidates:
        return None
    objective = rule.selection.objective
    sign = 1 if objective.direction == "min" else -1
    return min(candidates, key=lambda v: (sign * v.values[objective.name], v.id)).id


def diagnose(vertices: tuple[Vertex, ...], rule: SelectionRule, mission: Mission,
             results: Mapping[str, RequirementResult], stochastic: bool = False) -> tuple[str, ...]:
    """Which requirement cannot be met, the best value reachable for it, what the closest policy does."""
    out = []
    failing = sorted({rid for v in vertices for rid in v.failed})
    for rid in failing:
        req = mission.requirement(rid)
        found = results.get(rid)
        if found is not None and found.satisfied is False and isinstance(found.value, bool):
            out.append(f"{rid} cannot be met by any policy: {req.text} No policy, not even a randomised one, "
                       f"meets all its thresholds together ({req.formula}).")
        elif found is not None and found.satisfied is False:
            out.append(f"{rid} cannot be met by any policy: {req.text} The best value any policy reaches is "
                       f"{_fmt(found.value)} ({req.formula}).")
        elif all(rid in v.failed for v in vertices):
            randomised = (" Storm finds a policy that meets it, so it needs a randomised policy, which the front's "
                          "deterministic vertices are not") if req.kind == RequirementKind.ACHIEVABILITY else ""
            out.append(f"{rid} fails on every policy of the front: {req.text}{randomised}")
    if not vertices:
        ends = "ends" if stochastic else "completes"
        return (f"no policy {ends} the mission with probability 1, so the front has no vertex",)
    for c in rule.selection.constraints:
        if not any(_meets(v, c) for v in vertices):
            sign = 1 if c.op in ("<=", "<") else -1
            closest = min(vertices, key=lambda v: sign * v.values[c.name])
            out.append(f"the selection asks for {c.name} {c.op} {float(c.value):g}, but no policy of the front "
                       f"has it; the best is {_fmt(closest.values[c.name])} ({closest.id})")

    def violation(v: Vertex) -> float:
        """How far a policy is from its failed bounds, relative to each bound."""
        total = 0.0
        for rid in v.failed:
            req = mission.requirement(rid)
            value = v.checks[rid][0]
            if req.bound is not None and isinstance(value, (int, float)):
                limit = float(req.bound.value)
                total += abs(float(value) - limit) / max(abs(limit), 1e-9)
            else:
                total += 1.0
        return total

    if vertices:
        closest = min(vertices, key=lambda v: (len(v.failed) + (0 if meets(v, rule) else 1), violation(v), v.id))
        vals = ", ".join(f"{k} {_fmt(x)}" for k, x in closest.values.items())
        fails = ", ".join(closest.failed) or "the selection"
        out.append(f"the closest policy is {closest.id} ({vals}); it fails {fails}")
    if not out:
        out.append("no policy of the front meets every requirement")
    return tuple(out)


def judged_on_deployed(vertices: tuple[Vertex, ...], selected: str | None,
                       results: tuple[RequirementResult, ...]) -> tuple[TwoJudgements, ...]:
    """Every checked requirement whose value on the deployed policy differs from its value under its own best
    policy (none when nothing is deployed)."""
    if selected is None:
        return ()
    v = next(x for x in vertices if x.id == selected)
    out = []
    for r in results:
        if r.requirement.id not in v.checks or r.value is None or r.error:
            continue
        value, ok = v.checks[r.requirement.id]
        if _differs(r.value, value):
            out.append(TwoJudgements(r.requirement.id, r.value, r.satisfied, value, ok, v.id))
    return tuple(out)


def _differs(a, b) -> bool:
    if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, (int, float)) or \
            not isinstance(b, (int, float)):
        return a != b
    return abs(float(a) - float(b)) > 1e-9 * max(1.0, abs(float(a)))


def _fmt(x) -> str:
    if isinstance(x, float):
        return f"{x:.6g}"
    return str(x)


def randomised_optimum(objectives: tuple[Objective, ...], vertices: tuple[Vertex, ...], rule: SelectionRule,
                       selected: str | None, built: storm.Built | None, program: storm.ModelDescription,
                       timeout: float, stochastic: bool = False, ask_storm: bool = True) -> RandomisedOptimum | None:
    """What randomised policies could reach for the selection: on the convex hull of the vertices (two
    objectives, one bound on the other), and, when `ask_storm` (--storm-check), Storm's numerical multi-objective
    answer as a check. None when the selection is not of that shape."""
    obj = rule.selection.objective
    cons = rule.selection.constraints
    if len(objectives) != 2 or len(cons) != 1 or {obj.name, cons[0].name} != {o.name for o in objectives}:
        return None
    other = cons[0]
    limit = float(other.value)
    pts = sorted((v.values[other.name], v.values[obj.name]) for v in vertices)
    hull = None
    lower = other.op in ("<=", "<")

    def better(y: float) -> float:
        return y if hull is None else (max(hull, y) if obj.direction == "max" else min(hull, y))

    for (x1, y1), (x2, y2) in zip(pts, pts[1:] + pts[-1:]):
        for x, y in ((x1, y1), (x2, y2)):
            if (x <= limit + 1e-12) if lower else (x >= limit - 1e-12):
                hull = better(y)
        if x1 < limit < x2:
            hull = better(y1 + (limit - x1) / (x2 - x1) * (y2 - y1))
    surely = [] if stochastic else [STORM_SURELY]
    query = "multi(" + ", ".join([objective_formula(obj, stochastic), *surely,
                                  reward_bound(other.name, other.op, limit, stochastic)]) + ")"
    budget = multi_budget(built, timeout) if ask_storm else None
    value = storm.numerical_multi(built, program, query, budget) if budget is not None else None
    if not ask_storm:
        answer: float | str = NOT_ASKED
    elif budget is None:
        answer = skip_reason(built)
    elif value is None:
        answer = f"no answer within {budget:g} s"
    elif value != value:  # NaN
        answer = "infeasible: no policy, randomised or not, meets the bound"
    else:
        answer = value
    deterministic = None
    if selected is not None and hull is not None:
        deterministic = next(v for v in vertices if v.id == selected).values[obj.name]
    return RandomisedOptimum(obj, other, hull, query, answer, deterministic)
