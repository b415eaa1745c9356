"""Reward sentences ("The expected risk until the mission is complete shall be at most 0.2"), objectives
("Minimise the expected battery ...") and reward questions: one expected reward of a reward structure, with
its horizon, bounded, optimised or asked for."""

from __future__ import annotations

from fractions import Fraction

from amarlc.front.mission_syntax import (
    ObjectiveSentence,
    PolicyPhrase,
    ProbabilityPhrase,
    RewardExpr,
    RewardQuestion,
    RewardSentence,
    StepBound,
)
from amarlc.front.objectives import Objective
from amarlc.front.requirements.base import (
    UNNAMED,
    Context,
    Probability,
    Quantifier,
    Reading,
    RequirementKind,
    Translation,
)
from amarlc.front.vocabulary import phrase, singular
from amarlc.ir.formula import Atom, Bound, Reward
from amarlc.numeric import MAX_STEPS, decimal_text

# "the expected number of steps until X": Storm's T operator (one step is one transition of the model)
STEP_PHRASES = ("step", "number of step", "time step", "number of time step", "round", "number of round",
                "move", "number of move", "transition", "number of transition")
# "the expected time until X": on a continuous-time model, Storm's T operator too (on a discrete one it would
# pass for a duration it is not: there "time" names a reward structure or cost, or is said as steps)
TIME_PHRASES = ("time", "amount of time", "waiting time", "time elapsed")


def _counts_steps(cx: Context, t: RewardExpr) -> bool:
    """Whether the phrase counts steps rather than naming a reward structure or cost (which win)."""
    _, raw = phrase(t.words)
    norm = " ".join(singular(w) for w in raw)
    if norm not in STEP_PHRASES and not (norm in TIME_PHRASES and cx.setting.continuous_time):
        return False
    if cx.setting.model_rewards is not None:
        return not any(norm == " ".join(singular(w) for w in name.split("_")) for name in cx.setting.model_rewards)
    if cx.v is not None:
        return not any(singular(c) in norm.split() for c in cx.v.domain.costs)
    return False


def _steps_expr(cx: Context, t: RewardExpr) -> tuple[Reward, str | None, list[str]] | None:
    horizon = t.horizon
    if t.kind == "long_run" or horizon is None or horizon.kind != "until":
        what = "the long-run average" if t.kind == "long_run" else "the expected"
        cx.diag.error(f"{what} number of steps is asked until a condition: say 'the expected number of steps "
                      "until ...'", t.span, hint="within k steps it is k; at a step or in total it is not a number "
                      "of steps", code="E0506")
        return None
    target = cx.atom(horizon.cond, "target")
    if target is None:
        return None
    if cx.setting.continuous_time:
        return Reward("", "time", target=target), t.extremum, [
            f"the expected time ({cx.setting.time_words}) until the condition: Storm's T operator"]
    return Reward("", "time", target=target), t.extremum, [
        "the expected number of steps (transitions of the model) until the condition: Storm's T operator"]


def reward_expr(cx: Context, t: RewardExpr, single: bool = True) -> tuple[Reward, str | None, list[str]] | None:
    """The reward (without direction), the extremum the sentence named, and notes on how it was read (`single`: a
    query of its own, not an objective of a multi-objective one, which multi.py judges)."""
    if _counts_steps(cx, t):
        return _steps_expr(cx, t)
    name = cx.structure(t.words, unnamed=True)
    if name is None:
        return None
    direction = t.extremum
    notes: list[str] = []
    if t.kind == "long_run" or (t.horizon is not None and t.horizon.kind == "long_run"):
        return Reward(name, "lra"), direction, notes
    horizon = t.horizon
    if horizon is None and name == UNNAMED and phrase(t.words)[1][0].lower() == "total":
        return Reward(name, "total"), direction, notes  # "the expected total reward"
    if horizon is None:
        if cx.v is None:
            return Reward(name, "total"), direction, ["no horizon given: the expected total"]
        notes.append("no horizon given: until the mission is over (done or stuck)")
        return Reward(name, "reach", target=Atom("end")), direction, notes
    if horizon.kind == "until":
        target = cx.atom(horizon.cond, "target")
        if target is None:
            return None
        return Reward(name, "reach", target=target), direction, notes
    k = horizon.steps
    if horizon.kind in ("within", "at_time") and horizon.time is not None:  # a constant, a decimal, a unit of time
        within = cx.steps(horizon.time)
        if within is None:
            return None
        k = within.high
    if k is not None and k > MAX_STEPS and not cx.setting.continuous_time:  # a time is no number of steps
        cx.step_limit(horizon.span)
        return None
    if single and cx.setting.model_type == "ma" and horizon.kind in ("within", "at_step", "at_time"):
        what = "an accumulated reward within a time" if horizon.kind == "within" else "a reward at a time"
        cx.diag.error(f"Storm computes {what} on CTMCs, not on a Markov automaton", horizon.span,
                      hint="the expected reward until a condition, in total or in the long run is computed",
                      code="E0506")
        return None
    if horizon.kind == "within":
        if horizon.per is not None:
            return _average(cx, name, horizon, k, single, direction, notes)
        return Reward(name, "cumulative", steps=k), direction, notes
    if horizon.kind == "at_step" and cx.setting.continuous_time:  # a step of a CTMC's clock is its time unit
        notes.append(f"on a continuous-time model a step is a unit of its time: at step {k} is at time {k} "
                     f"({cx.setting.time_words}), the expected reward rate at that instant (CSL's I={k}), not after "
                     f"{k} jumps")
    if horizon.kind in ("at_step", "at_time"):
        if cx.v is not None:
            if name != "goal":
                cx.diag.error(f"{name} is paid per move, so it has no value at a step; ask for the expected "
                              f"{name} within {k} steps", horizon.span, code="E0506")
                return None
            return Reward("flags_collected", "instant", steps=k), direction, [
                "the number of flags collected at that step"]
        return Reward(name, "instant", steps=k), direction, notes
    return Reward(name, "total"), direction, notes


def _average(cx: Context, name: str, horizon, k, single: bool, direction: str | None,
             notes: list[str]) -> tuple[Reward, str | None, list[str]] | None:
    """'the expected battery per step within 100 steps': the expected total within the horizon divided by its
    length (PRISM's R=? [C<=T]/T). Storm has no arithmetic over values: Storm computes the total, amarlc divides."""
    said = horizon.time.unit if horizon.time is not None else "steps"
    if singular(horizon.per) != singular(said):
        cx.diag.error(f"an average per {singular(horizon.per)} needs a horizon in {said}", horizon.per_span,
                      hint=f"say 'per {singular(said)} within {k} {said}'", code="E0506")
        return None
    amount = horizon.time.amounts[0] if horizon.time is not None and horizon.time.amounts else None
    if amount is not None and not amount.name and said != "steps":
        length = Fraction(amount.text)  # "per hour within 2 hours": 2, whatever the model's unit
    elif said == "steps":
        length = Fraction(k)  # the model's own unit: steps, or a constant of the model in steps
    else:
        cx.diag.error(f"an average per {singular(said)} over a horizon given by a constant is asked in the "
                      "model's own unit", horizon.span, hint="say 'per time unit within K time units'", code="E0506")
        return None
    if not single:
        cx.diag.error("an average per unit of time is asked on its own, not inside a multi-objective query or a "
                      "trade-off", horizon.per_span, hint="bound or optimise the expected total within the same "
                      "horizon: it has the same policies", code="E0514")
        return None
    if length <= 0:
        cx.diag.error("an average needs a horizon longer than 0", horizon.span, code="E0506")
        return None
    notes = [*notes, f"Storm computes the expected {name} accumulated within the horizon; amarlc reports it "
             f"divided by {decimal_text(length)} (the average per {singular(horizon.per)})"]
    return Reward(name, "cumulative", steps=k, per=(singular(horizon.per), length)), direction, notes


def _translation(cx: Context, kind: str, r: Reward, direction: str | None, bound: Bound | None, quantifier: str,
                 notes: list[str], objective: Objective | None = None) -> Translation:
    if cx.setting.is_chain:
        direction = None
        if r.kind == "time" and "T" in {c[0] for c in cx.setting.model_constants or ()}:
            # Storm's parser reads "T=?" as the model's constant T (and rejects it): Tmin=? parses, and on a
            # Markov chain the minimum is the value
            direction = "min"
            notes = [*notes, "written Tmin=? because the model has a constant named T, which Storm's parser would "
                     "read in T=?; a Markov chain has one value, its minimum"]
    elif direction is None and bound is not None:
        direction = cx.outer_direction(quantifier, bound)
    formula = Reward(r.structure, r.kind, direction, None, r.target, r.steps, per=r.per)
    reading = Reading("expected reward" if r.kind != "lra" else "long-run average", "globally", Probability.NONE,
                      quantifier if bound is not None else Quantifier.QUERY)
    state_rewards = ("flags_collected",) if r.structure == "flags_collected" else ()
    return cx.translation(kind, formula, bound, reading, notes, objective=objective, state_rewards=state_rewards)


def reward_sentence(cx: Context, node: RewardSentence) -> Translation | None:
    if node.scope is not None and node.scope.kind != "globally":
        cx.diag.error("scopes (before, after, between) apply to patterns, not to expected rewards", node.scope.span,
                      code="E0505")
        return None
    phrases = (*node.leads, *node.tails)
    if any(isinstance(p, ProbabilityPhrase) for p in phrases):
        cx.diag.error("an expected value takes no probability bound", node.span, code="E0503")
        return None
    timed = [p for p in phrases if isinstance(p, StepBound)]
    if timed:  # it was dropped without a word: the horizon is the reward's own
        cx.diag.error("an expected value's time bound belongs to the reward: 'the expected cost within 5 steps' "
                      "(a total up to step 5) or 'the expected cost at step 5'", timed[0].span,
                      hint="move the time bound after the reward's name, or drop it", code="E0503")
        return None
    got = reward_expr(cx, node.expr)
    bound = cx.bound(node.bound, probability=False)
    if got is None or bound is None:
        return None
    r, direction, notes = got
    policies = [p for p in phrases if isinstance(p, PolicyPhrase)]
    quantifier = Quantifier.FORALL if policies and policies[0].every else Quantifier.EXISTS
    if direction is not None:
        if policies:
            cx.diag.error("say either 'maximum/minimum expected ...' or 'under every/some policy', not both",
                          policies[0].span, code="E0503")
            return None
        quantifier = Quantifier.EXISTS if (direction == "max") == bound.is_lower else Quantifier.FORALL
    return cx.over_states(_translation(cx, RequirementKind.REWARD, r, direction, bound, quantifier, notes), node.states,
                          node.over)


def objective(cx: Context, node: ObjectiveSentence) -> Translation | None:
    got = reward_expr(cx, node.expr)
    if got is None:
        return None
    r, _, notes = got  # the direction is the verb's
    if r.kind == "time":
        cx.diag.error("an objective optimises a cost or reward structure, and the number of steps is neither",
                      node.expr.span, hint="ask 'What is the minimum expected number of steps until ...?'" + (
                          ", or declare a cost (e.g. 'cost time') and give each route its time" if cx.v else ""),
                      code="E0506")
        return None
    return _translation(cx, RequirementKind.OBJECTIVE, r, node.direction, None, Quantifier.QUERY, notes,
                        objective=Objective(r.structure, node.direction))


def reward_question(cx: Context, node: RewardQuestion) -> Translation | None:
    got = reward_expr(cx, node.expr)
    if got is None:
        return None
    r, direction, notes = got
    if direction is None and not cx.setting.is_chain:
        cx.policy_warning("on an MDP the expected value depends on the policy; amarlc reports the minimum "
                          "(say 'the maximum expected ...' for the most)", node.span)
        direction = "min"
    return cx.over_states(_translation(cx, RequirementKind.QUESTION, r, direction, None, Quantifier.QUERY, notes),
                          node.states, node.over)
