"""Multi-objective requirements Storm answers in the verification stage (achievability, constrained optimisation,
a user's PCTL multi(...)): each in a forked process with a time limit, and, as Storm's multi-objective engine
takes one initial state, asked from each initial state on its own when the model has several."""

from __future__ import annotations

import math

from amarlc import storm
from amarlc.front.mission import Requirement, RequirementKind
from amarlc.ir.formula import Multi, Prob
from amarlc.ir.pctl import storm_text
from amarlc.verify.values import RequirementResult, decide, show

MULTI_KINDS = (RequirementKind.ACHIEVABILITY, RequirementKind.MULTI)  # checked here; a PARETO is the synthesis's


def is_multi(req: Requirement) -> bool:
    """A multi-objective query Storm answers here, in a forked process with a time limit: an English
    achievability or constrained optimisation, or a user's PCTL multi(...)."""
    return req.kind in MULTI_KINDS or (req.kind == RequirementKind.PCTL and req.formula.startswith("multi"))


def multi_results(built: storm.Built | None, description, reqs: list[Requirement], timeout: float,
                   initial_count: int, engine: str, say) -> dict[str, RequirementResult]:
    """Storm's multi-objective answers (achievability: a truth value; numerical: the best value, None with a
    note when the thresholds cannot be met together), each within `timeout` seconds."""
    if not reqs or built is None:
        return {}
    label = f"storm ({engine}, multi-objective)"
    if built.engine != "sparse":
        why = "Storm's multi-objective queries need the sparse engine: use --engine sparse"
        return {r.id: RequirementResult(r, None, None, 0.0, error=why, engine=label) for r in reqs}
    say(f"checking {', '.join(r.id for r in reqs)} (multi-objective, at most {timeout:g} s each) ...")

    def ask() -> list:
        return storm.guarded_multi_queries(built, description, [r.ir if isinstance(r.ir, Multi) else None
                                                                for r in reqs], [r.formula for r in reqs], timeout)

    if initial_count > 1:  # Storm takes one initial state: each is asked on its own, and the answers combined
        per_state = storm.each_initial_state(built, ask)
        return {req.id: over_initial_states(req, [answers[j] for answers in per_state], timeout, label)
                for j, req in enumerate(reqs)}
    answers = ask()
    out = {}
    for req, a in zip(reqs, answers):
        notes: list[str] = list(a.notes)
        value: float | bool | None = None
        error = a.error if a.kind in ("error", "timeout") else None
        if a.kind == "timeout":
            error = f"Storm gave no answer within {timeout:g} s (--storm-timeout)"
        elif a.kind == "truth" and req.verdict is None:  # a numerical query Storm found infeasible
            notes.append("the thresholds cannot be met together: no policy meets them all, so there is no value")
        elif a.kind == "value" and math.isnan(float(a.value)):
            notes.append("the thresholds cannot be met together: no policy meets them all, so there is no value")
        elif a.kind in ("value", "truth"):
            value = a.value
            goal = req.ir.objectives[0] if isinstance(req.ir, Multi) else None
            if isinstance(goal, Prob) and isinstance(value, float) and -1e-4 < value < 0:
                value = 0.0  # a probability Storm approximated from below 0 (its precision is 1e-5)
            elif isinstance(goal, Prob) and isinstance(value, float) and 1 < value < 1 + 1e-4:
                value = 1.0
        elif a.kind == "pareto":
            error = "a Pareto query is answered by the synthesis stage (say it as a trade-off)"
        if a.kind == "truth" and req.verdict == "bool":
            notes.append("one policy meets every threshold at once" if a.value else
                         "no single policy meets every threshold at once")
        out[req.id] = RequirementResult(req, value, req.satisfied_by(value), a.seconds, error=error,
                                        notes=tuple(notes), engine=label, solver=storm.MULTI_SETTINGS)
    return out


def over_initial_states(req: Requirement, answers: list, timeout: float, label: str) -> RequirementResult:
    """One multi-objective requirement asked from each initial state on its own: it holds only if it holds from
    each; a question has one value only if all agree (each is in `initial`), and none if the thresholds cannot be
    met together from some initial state."""
    seconds = sum(a.seconds for a in answers)
    notes = list(dict.fromkeys(n for a in answers for n in a.notes))
    for k, a in enumerate(answers):
        if a.kind in ("error", "timeout", "pareto"):
            why = (f"Storm gave no answer within {timeout:g} s (--storm-timeout)" if a.kind == "timeout" else
                   "a Pareto query is answered by the synthesis stage (say it as a trade-off)" if a.kind == "pareto"
                   else a.error)
            return RequirementResult(req, None, None, seconds, error=f"from initial state {k + 1}: {why}",
                                     notes=tuple(notes), engine=label)
    count = len(answers)
    if req.verdict is None:  # a numerical query: a value from each initial state, unless infeasible there
        infeasible = [k + 1 for k, a in enumerate(answers) if a.kind == "truth" or math.isnan(float(a.value))]
        if infeasible:
            notes.append(f"the thresholds cannot be met together from initial state"
                         f"{'s' if len(infeasible) > 1 else ''} {', '.join(map(str, infeasible))} (of {count}), so "
                         "there is no value")
            return RequirementResult(req, None, None, seconds, notes=tuple(notes), engine=label)
    values = tuple(a.value for a in answers)
    res = storm.CheckResult(values[0], seconds=seconds, initial=values, least=min(values), greatest=max(values))
    value, satisfied, initial = decide(req, res, count)
    notes.append(f"the model has {count} initial states; Storm's multi-objective engine takes one, so each was asked "
                 f"on its own: values from {show(res.least)} to {show(res.greatest)}" +
                 (" (a requirement holds only if it holds from each)" if req.verdict is not None else ""))
    return RequirementResult(req, value, satisfied, seconds, notes=tuple(notes), engine=label, initial=initial,
                             solver=storm.MULTI_SETTINGS)


def multi_on_chain(program, chain: storm.Built, req: Requirement) -> tuple[float | bool | None, bool | None]:
    """A multi-objective requirement on a policy's Markov chain (Storm's multi-objective engine takes no
    chains): each threshold checked, and the optimised objective's value when every threshold holds."""
    if not isinstance(req.ir, Multi):
        return None, None  # a user's PCTL multi(...): its objectives are not read here
    met = True
    value: float | bool | None = None
    for o in req.ir.objectives:
        res = storm.check(chain, storm.parse_property(program, storm_text(o)))
        if res.error:
            return None, None
        if o.bound is not None:
            met = met and bool(res.value)
        else:
            value = float(res.value)
    if req.verdict == "bool":
        return met, met
    return (value if met else None), None
