"""Every requirement answered: by the search engine on the mission's graph where it applies and is chosen (Storm
re-checking every run it reports), by Storm on the model built once for all the others. Prepared -> Checked."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Callable

from amarlc import storm
from amarlc.diagnostics import Diagnostic, InternalError, Severity, Span
from amarlc.front.mission import Requirement, RequirementKind
from amarlc.ir.formula import Atom, F, Prob, Reward
from amarlc.ir.pctl import storm_text
from amarlc.search import engine as search
from amarlc.search.estimate import Size
from amarlc.search.recheck import RunChain
from amarlc.verify.engine import AUTO_SEARCH_FROM, NOTICE, Plan, choose, search_gaps, whole_size
from amarlc.verify.limits import LimitError, Limits, advice, check_limits
from amarlc.verify.multi import is_multi, multi_results
from amarlc.verify.properties import parse_requirements
from amarlc.verify.values import (
    Checked,
    ModelSize,
    Prepared,
    Recheck,
    RequirementResult,
    SearchSession,
    StateSetValue,
    decide,
    show,
)

Say = Callable[[str], None]


def verify(prepared: Prepared, for_policies: bool = False, progress: Say | None = None) -> Checked:
    """Answer every requirement: by search where it applies and is chosen, by Storm on the model built once
    for every property otherwise. `for_policies` builds Storm's model with choice labels and state
    valuations, so the synthesis stage can read policies back."""
    say = progress or (lambda _msg: None)
    mission = prepared.mission
    description = prepared.description()
    checked = [r for r in mission.requirements if r.checked]
    properties = parse_requirements(mission, description, prepared.source.vocabulary(description))
    limits = Limits.of(prepared.options)
    plan = choose(prepared, checked, for_policies, say)
    if not plan.needs_storm and plan.engine != "search":  # only trade-offs (Storm's Pareto query): still built
        plan.needs_storm = {r.id: "" for r in mission.requirements if r.kind == RequirementKind.PARETO}
    start = time.perf_counter()
    session, answered = answer_by_search(plan, checked, limits, say) if plan.engine == "search" else (None, {})
    built, size, storm_engine = None, plan.size, ""
    if plan.needs_storm:
        storm_engine = "dd" if plan.engine == "dd" else "sparse"
        built, size = build_whole_model(prepared, plan, session, description, properties, checked, storm_engine,
                                        for_policies, limits, say)
    elif size is None:
        size = Size(prepared.source.size_bound())
    initial_count = storm.initial_state_count(built) if built is not None else 1
    results = storm_results(prepared, built, description, properties, answered, plan.needs_storm, storm_engine,
                            initial_count, say)
    say(f"answered in {time.perf_counter() - start:.1f} s")
    return Checked(prepared, tuple(results), built, description, tuple(properties),
                   model_size(built, size, session, storm_engine), session,
                   warnings=initial_states_warning(prepared, initial_count))


# --- the steps ----------------------------------------------------------------------------------------------


def answer_by_search(plan: Plan, checked: list[Requirement], limits: Limits, say: Say
                     ) -> tuple[SearchSession, dict[str, RequirementResult]]:
    """The search engine's answers, each re-checked by Storm on the run it reports; what it leaves is added to
    `plan.needs_storm`."""
    big = plan.size is not None and plan.size.best > AUTO_SEARCH_FROM
    say(f"{NOTICE if big else ''}answering by search on the mission's graph (never built whole) ...")
    searched = [r for r in checked if r.id not in plan.needs_storm]
    report = search.answer(plan.problem, searched, limits.search_budget, say)
    plan.needs_storm.update(report.unanswered)
    chains = plan.search.recheck(report.runs, checked, say)
    session = SearchSession(plan.search, report, chains, limits.search_budget)
    answered = {req.id: search_result(req, report.answers[req.id], chains) for req in checked
                if req.id in report.answers}
    return session, answered


def build_whole_model(prepared: Prepared, plan: Plan, session: SearchSession | None, description, properties,
                      checked: list[Requirement], engine: str, for_policies: bool, limits: Limits, say: Say
                      ) -> tuple[storm.Built, Size]:
    """Storm's whole model, once for every property it answers, after its size is checked against the limits."""
    size = plan.size
    if size is None or (size.states is None and size.more_than is not None and size.more_than < limits.max_states):
        size = whole_size(prepared, plan.search, limits.max_states, say)
    searchable = plan.search is not None
    gaps = plan.needs_storm if session is not None else search_gaps(prepared, plan.problem, checked, for_policies)
    size = check_limits(prepared, searchable, size, engine, for_policies and engine == "sparse", limits, gaps)
    helper_props = [storm.parse_property(description, text) for text in reachability_helpers(checked).values()]
    # a trade-off on a user's model is the synthesis stage's Pareto query: built for too (its targets)
    helper_props += [storm.parse_property(description, r.formula) for r in prepared.mission.requirements
                     if r.kind == RequirementKind.PARETO and r.formula]
    helper_props += state_set_helpers(properties)
    say(f"{NOTICE if size.best >= AUTO_SEARCH_FROM else ''}building the model ({engine} engine, {size.text()}) ...")
    cap = limits.build_cap(size, for_policies and engine == "sparse")
    try:
        if for_policies and engine == "sparse":
            built = storm.build_for_policies(description, properties + helper_props, cap)
        else:
            built = storm.build(description, properties + helper_props, engine, prepared.options.dd_memory_mb,
                                cap if engine == "sparse" else None)
    except storm.TooLarge as exc:
        raise LimitError(f"the model is too large to build: {exc} (Storm's build stops at the limit: "
                         f"{limits.states_words()})", hint=advice(prepared, searchable, gaps)) from None
    s = built.stats
    say(f"model: {s.states:,} states, {s.transitions:,} transitions, built in {s.build_seconds:.1f} s")
    return built, size


def storm_results(prepared: Prepared, built: storm.Built | None, description, properties: list[storm.Property],
                  answered: dict[str, RequirementResult], needs_storm: dict[str, str], engine: str,
                  initial_count: int, say: Say) -> list[RequirementResult]:
    """Every requirement's result, in the mission's order: the search's answers, Storm's multi-objective
    answers, and Storm's answer on the whole model for the rest."""
    mission = prepared.mission
    checked = [r for r in mission.requirements if r.checked]
    if built is not None and prepared.source.may_deadlock and \
            any(storm.counts_state_rewards(r.formula) for r in checked):
        storm.note_deadlock_rewards(built, description)
    multi = multi_results(built, description, [r for r in checked if is_multi(r) and r.id not in answered],
                          prepared.options.storm_timeout, initial_count, engine, say)
    infinite = _InfiniteRewards(built, description, checked)
    asked: dict = {}
    results = []
    for req in mission.requirements:
        if not req.checked:
            results.append(RequirementResult(req, None, None, 0.0))
        elif req.id in answered:
            results.append(answered[req.id])
        elif req.id in multi:
            results.append(multi[req.id])
        else:
            say(f"checking {req.id}: {req.formula}")
            res = check_requirement(built, properties[checked.index(req)], req, asked)
            results.append(_state_set_result(req, res, engine) if req.over is not None else
                           storm_result(req, res, engine, needs_storm.get(req.id, ""), initial_count, infinite))
    return results


def storm_result(req: Requirement, res: storm.CheckResult, engine: str, why_not_search: str, initial_count: int,
                 infinite: _InfiniteRewards) -> RequirementResult:
    """A requirement Storm answered on the whole model, with its notes."""
    notes: list[str] = []
    if res.caveat:
        notes.append(res.caveat)
    if why_not_search:
        notes.append(f"answered by Storm: the search engine does not answer it ({why_not_search})")
    if res.is_infinite and infinite.explains(req):
        notes.append(infinite.note(req))
    value, satisfied, initial = decide(req, res, initial_count)
    if initial is not None:
        notes.append(f"the model has {initial_count} initial states: values from {show(res.least)} "
                     f"to {show(res.greatest)}" + ("; it must hold in every one" if req.verdict else ""))
    lower, upper = (res.lower, res.upper) if initial is None else (None, None)
    return RequirementResult(req, value, satisfied, res.seconds, lower, upper, res.error, tuple(notes),
                             engine=f"storm ({engine})", initial=initial, solver=res.settings)


def model_size(built: storm.Built | None, size: Size, session: SearchSession | None, engine: str) -> ModelSize:
    """Storm's figures when it built the model, else the estimate and the states the search explored."""
    if built is not None:
        s = built.stats
        label = engine if session is None else f"search + {engine}"
        return ModelSize(s.states, s.transitions, s.choices, label, s.build_seconds, size,
                         session.report.explored if session is not None else None)
    return ModelSize(size.states, size.choices, size.choices, "search", 0.0, size, session.report.explored)


def initial_states_warning(prepared: Prepared, initial_count: int) -> tuple[Diagnostic, ...]:
    """W0602 when the model has several initial states (each requirement must hold in every one)."""
    if initial_count <= 1:
        return ()
    mission = prepared.mission
    return mission.lines.quote((Diagnostic(
        f"{prepared.source.model_name} has {initial_count} initial states: a requirement holds only if it holds in "
        "every one, and a question reports the least and the greatest value",
        Span(mission.file, 1, 1) if getattr(mission, "file", None) else None, Severity.WARNING,
        "each initial state's value is in results.json (with the sparse engine)", "W0602"),))


# --- one requirement ----------------------------------------------------------------------------------------


def check_requirement(built: storm.Built, prop: storm.Property, req: Requirement,
                      asked: dict | None = None) -> storm.CheckResult:
    """Storm's answer for a requirement, as the requirement reads it: a question checked through its complement
    (a time-bounded 'always' on a continuous-time model) is 1 minus Storm's value; an average per step is Storm's
    total divided by the horizon's length (Storm's properties have no arithmetic over values). `asked` keeps
    Storm's answers on this model by formula: a bound and a query of the same quantity ("at most 0.3" and
    "minimise") are one check (the second reports 0 s)."""
    key = (req.formula, repr(req.over))
    if asked is not None and key in asked:
        res = replace(asked[key], seconds=0.0)
    else:
        res = storm.check(built, prop)
        if asked is not None:
            asked[key] = res
    if res.error or not isinstance(res.value, float):
        return res
    if req.complement:
        res = _mapped(res, lambda x: 1.0 - x, decreasing=True)
    if req.divisor:
        res = _mapped(res, lambda x, d=float(req.divisor): x / d, decreasing=False)
    return res


def _mapped(res: storm.CheckResult, f, decreasing: bool) -> storm.CheckResult:
    """res with every value through f (a decreasing f swaps the lower and upper bounds and the extremes)."""
    def one(x: float | None) -> float | None:
        return None if x is None else f(x)

    lower, upper, least, greatest = (res.upper, res.lower, res.greatest, res.least) if decreasing else \
        (res.lower, res.upper, res.least, res.greatest)
    return replace(res, value=one(res.value), lower=one(lower), upper=one(upper),
                   initial=tuple(f(v) for v in res.initial), least=one(least), greatest=one(greatest))


def _state_set_result(req: Requirement, res: storm.CheckResult, engine: str) -> RequirementResult:
    """A value over a set of states: one aggregate (whatever the number of initial states), judged by its bound."""
    if res.error:
        return RequirementResult(req, None, None, res.seconds, error=res.error, engine=f"storm ({engine})",
                                 solver=res.settings)
    over = req.over
    said = {"min": "least", "max": "greatest", "avg": "average"}[over.op]
    n = res.states or 0
    which = f"{'initial' if over.kind == 'initial' else 'reachable'} state{'s' if n != 1 else ''}" + (
        f" where {over.said or over.states_text}" if over.kind == "where" else "")
    if not n:
        notes = (f"the set of states is empty (no {which}): there is no {said} value",)
    else:
        notes = (f"the {said} over {n} {which}; values from {show(res.least)} to {show(res.greatest)}",)
    if res.caveat:
        notes = notes + (res.caveat,)
    state_set = StateSetValue(over.op, over.states_text, n, res.least, res.greatest, over.said)
    return RequirementResult(req, res.value, req.satisfied_by(res.value), res.seconds, notes=notes,
                             engine=f"storm ({engine})", state_set=state_set, solver=res.settings)


def search_result(req: Requirement, answer: search.Answer, chains: tuple[RunChain, ...]) -> RequirementResult:
    """A requirement the search answered, with Storm's value on the run that attains or witnesses it."""
    recheck = None
    notes: list[str] = []
    if answer.run is not None:
        chain = chains[answer.run]
        value = chain.values[req.id]
        recheck = Recheck(value, chain.states)
        if not _agrees(answer.value, value, req):
            raise InternalError(f"internal error: the search engine answered {req.id} with {answer.value}, but Storm "
                                f"finds {value} on the run it reported")
    if isinstance(answer.value, float) and math.isinf(answer.value):
        # no run reaches the target (the deterministic search); with damage the stochastic search proved it infinite
        # without the probability of reaching the target
        notes.append(infinite_reward_note(req, 0.0 if answer.lower is None else None))
    if answer.lower is not None:
        notes.append(f"the optimum over all policies is in [{show(answer.lower)}, {show(answer.upper)}] (proven by "
                     "the stochastic search); the value is the found policy's, as Storm checks it")
    return RequirementResult(req, answer.value, req.satisfied_by(answer.value), answer.seconds, answer.lower,
                             answer.upper, notes=tuple(notes), engine="search", method=answer.method, recheck=recheck)


def _agrees(found, on_run, req: Requirement) -> bool:
    """The run attains the search's value (least costs, reachability) or, for an invariant, violates it."""
    if isinstance(found, bool) or isinstance(on_run, bool):
        return True  # a bounded query: the run is a witness of its value, checked in the numbers below
    if on_run is None:
        return False
    if math.isinf(float(found)) or math.isinf(float(on_run)):
        return float(found) == float(on_run)
    return abs(float(found) - float(on_run)) <= 1e-6 * max(1.0, abs(float(found)))


def state_set_helpers(properties: list[storm.Property]) -> list[storm.Property]:
    """The state formulas of the values over sets of states, built with the model: their labels exist then, and
    with more than one property Storm makes no target absorbing, so every reachable state is in the model."""
    return [p.states for p in properties if isinstance(p, storm.StateSetProperty)]


# --- explaining an infinite expected reward ---------------------------------------------------------


class _InfiniteRewards:
    """Why an expected reward is infinite: the probability of reaching its target, checked once per requirement
    when Storm's value is infinite."""

    def __init__(self, built: storm.Built | None, description, checked: list[Requirement]):
        self.built = built
        self.helpers = reachability_helpers(checked)
        self.props = {rid: storm.parse_property(description, text) for rid, text in self.helpers.items()} \
            if built is not None else {}
        self.values: dict[str, float] = {}

    def explains(self, req: Requirement) -> bool:
        return req.id in self.helpers

    def note(self, req: Requirement) -> str:
        if req.id not in self.values:
            self.values[req.id] = storm.check(self.built, self.props[req.id]).value
        return infinite_reward_note(req, self.values[req.id])


def reachability_helpers(requirements: list[Requirement]) -> dict[str, str]:
    """For each expected reward until a target: the probability of reaching it, to explain an infinity.

    Rmin [F t] is finite iff some policy reaches t almost surely (Pmax = 1); Rmax [F t] iff every
    policy does (Pmin = 1)."""
    out = {}
    for req in requirements:
        f = req.ir
        if isinstance(f, Reward) and f.kind in ("reach", "time") and f.target is not None:
            direction = None if f.direction is None else ("max" if f.direction == "min" else "min")
            out[req.id] = storm_text(Prob(F(f.target), direction))
    return out


def infinite_reward_note(req: Requirement, probability: float | None) -> str:
    """Why the expected reward is infinite; `probability` (the greatest, or for a maximum the least, probability of
    reaching the target) None when it is not known (the stochastic search proves the infinity without it)."""
    f = search.requirement_formula(req)  # req.ir, or the user's PCTL read back
    target = f.target.label if isinstance(f.target, Atom) else storm_text(f.target)
    if f.direction == "max":
        least = "" if probability is None else f" (the least probability of reaching it is {probability:.6g})"
        return (f"infinite: some policy reaches \"{target}\" with probability less than 1{least}, and Storm counts "
                "the reward of such runs as infinite")
    what = "number of steps" if f.kind == "time" else "reward"
    if f.direction is None:  # a chain: no policy to choose
        return (f"infinite: \"{target}\" is reached with probability {probability:.6g}, less than 1, so the "
                f"expected {what} until then is infinite")
    best = "" if probability is None else f" (the best is {probability:.6g})"
    return (f"infinite: no policy reaches \"{target}\" with probability 1{best}, so the "
            f"expected {what} until then is infinite; bound it 'within k steps', or trade it off against the "
            f"probability of completing ('Trade off the probability of completing against ...'; until the mission "
            f"is over alone, a policy that gets stuck or stops early can spend less)")
