"""Multi-objective requirements, on any model (Storm's multi(...), Forejt et al. 2011, Etessami et al. 2008):

* achievability, 'There is a policy under which A is at least p and B is at most c': one policy meets every
  threshold at once (Storm's `multi(P>=p [...], R{..}<=c [...])`, a true/false verdict);
* constrained optimisation, 'What is the maximum A while B is at most c?' and 'Maximise A while ...': the best
  value of A over the policies that meet the thresholds (`multi(Pmax=? [...], R{..}<=c [...])`; NaN when no
  policy meets them together);
* trade-offs and Pareto questions over probabilities as well as expected rewards, 'Trade off the probability
  that ... against the expected ...' and 'What is the Pareto front of ...?' (`multi(Pmax=? [...], R{..}min=?
  [...])`), for the synthesis stage (amarlc.synthesis.model_front); on a domain, trade-offs stay between costs
  in words (selection.py).

Each objective is checked to be one Storm's multi-objective engine takes: reachability, until, step- or
reward-bounded reachability, invariance (unbounded), expected rewards until a condition, within k steps, in
total or in the long run, and the long-run fraction of time. What it refuses is refused here, located, with the
nearest form it takes (E0514): on a Markov automaton also an expected reward within a time bound, and anywhere a
strict threshold (Storm reads 'greater than c' as 'at least c'), except a probability's 'greater than 0' / 'less
than 1', which amarlc.storm.multi.guard decides exactly with the other thresholds of 0 or 1."""

from __future__ import annotations

from dataclasses import replace

from amarlc.diagnostics import Collector
from amarlc.front.mission_syntax import (
    BoundedObjective,
    MultiSentence,
    ObjectivePhrase,
    TradeOffSentence,
    Words,
)
from amarlc.front.requirements.base import Context, Probability, Quantifier, Reading, RequirementKind, Translation
from amarlc.front.requirements.rewards import reward_expr
from amarlc.ir.english import Vocabulary, bound_phrase, english
from amarlc.ir.formula import (
    TRUE,
    And,
    Atom,
    Bound,
    Const,
    Expression,
    F,
    Formula,
    Globally,
    Implies,
    LongRun,
    Multi,
    Not,
    Or,
    Prob,
    Reward,
    RewardUntil,
    Until,
)

KINDS = (RequirementKind.ACHIEVABILITY, RequirementKind.MULTI, RequirementKind.PARETO)  # the kinds this module makes
CODE = "E0514"
NEAREST = ("Storm's multi-objective engine takes the probability of reaching a condition (optionally within k "
           "steps), of 'a until b', or that a condition always holds, and expected rewards until a condition, "
           "within k steps, in total or in the long run")
REWARD_NOTE = ("an expected reward until a condition counts the reward collected until it holds, whether or not "
               "it is reached (Storm's multi-objective semantics); to require it, add 'the probability that it "
               "eventually holds is at least 1'")


def _state(f: Formula) -> bool:
    """A state formula without temporal operators or nested probabilities (what Storm's objectives take)."""
    if isinstance(f, (Atom, Const, Expression)):
        return True
    if isinstance(f, (And, Or)):
        return all(_state(a) for a in f.args)
    if isinstance(f, Not):
        return _state(f.arg)
    if isinstance(f, Implies):
        return _state(f.left) and _state(f.right)
    return False


def _supported(f: Formula, timed: bool = False, automaton: bool = False) -> str | None:
    """Why Storm's multi-objective engine does not take this objective (None: it does); `timed`: on a
    continuous-time model (bounds are on time), `automaton`: on a Markov automaton."""
    if isinstance(f, Prob):
        p = f.path
        if isinstance(p, Until) and _state(p.left) and _state(p.right) and not p.steps.low:
            return None
        if isinstance(p, Globally) and p.steps.trivial and _state(p.arg):
            return None
        if isinstance(p, RewardUntil) and _state(p.left) and _state(p.right):
            return None
        if isinstance(p, Not) and isinstance(p.arg, Until) and p.arg.left == TRUE and _state(p.arg.right):
            if p.arg.steps.trivial:  # never x, always !x: Storm's G
                return None
            return "an invariant with a step bound ('always ... during the first k steps')"
        if isinstance(p, Globally) and not p.steps.trivial and _state(p.arg):
            return "an invariant with a step bound ('always ... during the first k steps')"
        if isinstance(p, Globally) and p.steps.trivial and isinstance(p.arg, Until) and p.arg.left == TRUE:
            return ("'infinitely often' (G F: Storm's multi-objective engine takes no LTL objective; it answered "
                    "\"Boolean formula must have subformulas with qualitative result\")")
        if isinstance(p, Until) and p.steps.low:
            if timed:
                return "a lower time bound ('at time t', 'after t', 'between t and u')"
            return "a lower step bound ('after k steps', 'between k and l steps')"
        return "a probability of a nested or scoped pattern (a response, a scope, 'in the next step', ...)"
    if isinstance(f, Reward):
        if f.kind == "instant":
            return "an expected reward at a step"
        if f.kind == "cumulative" and automaton:
            return ("an expected reward within a time bound on a Markov automaton (Storm: \"cumulative reward "
                    "formulas are not supported\" for this model type); it takes one until a condition, in total or "
                    "in the long run")
        return None
    if isinstance(f, LongRun):
        return None
    return "this kind of objective"


def _nearest(cx: Context) -> str:
    """NEAREST, for the model at hand: bounds on time on a continuous-time model, no reward within a time bound on
    a Markov automaton."""
    text = NEAREST
    if cx.setting.model_type == "ma":
        text = text.replace("until a condition, within k steps, in total", "until a condition, in total")
    if cx.setting.continuous_time:
        text = text.replace("within k steps", "within a time t")
    return text


def _probability(cx: Context, phrase: ObjectivePhrase, direction: str | None) -> Formula | None:
    from amarlc.front.requirements.patterns import asked  # patterns imports base, as this module does

    t = asked(cx, phrase.span, phrase.body, scope=phrase.scope, leads=phrase.leads, tails=phrase.tails,
              given=phrase.given, direction=direction)
    return None if t is None else t.formula


def objective(cx: Context, phrase: ObjectivePhrase | Words, direction: str | None, bound: Bound | None,
              notes: list[str]) -> Formula | None:
    """One objective as Storm's formula: with `bound` a threshold (no direction), else optimised in
    `direction`; None after reporting why not."""
    if isinstance(phrase, Words):  # a cost in words: its expected total (a user's model has no "done")
        name = cx.structure(phrase, unnamed=True)
        if name is None:
            return None
        direction = direction or ("max" if name == "goal" else "min")
        return Reward(name, "total", None if bound is not None else direction, bound)
    if phrase.kind == "probability":
        f = _probability(cx, phrase, None if bound is not None else direction)
    else:
        got = reward_expr(cx, phrase.expr, single=False)
        if got is None:
            return None
        r, _, more = got
        notes.extend(more)
        if r.kind == "reach" and REWARD_NOTE not in notes:
            notes.append(REWARD_NOTE)
        f = Reward(r.structure, r.kind, None if bound is not None else direction, bound, r.target, r.steps)
    if f is None:
        return None
    if isinstance(f, (Prob, LongRun)) and bound is not None:
        f = replace(f, direction=None, bound=bound)
    why = _supported(f, cx.setting.continuous_time, cx.setting.model_type == "ma")
    if why is not None:
        cx.diag.error(f"Storm's multi-objective queries do not take {why}", phrase.span,
                      hint=_nearest(cx), code=CODE)
        return None
    return f


def _default(phrase: ObjectivePhrase | Words, extremum: str | None) -> str:
    """Probabilities are maximised and rewards minimised unless the phrase says otherwise."""
    if extremum is not None:
        return extremum
    if isinstance(phrase, ObjectivePhrase) and phrase.kind == "probability":
        return "max"
    return "min"


def _thresholds(cx: Context, parts: tuple[BoundedObjective, ...], notes: list[str]) -> list[Formula] | None:
    out = []
    ok = True
    for part in parts:
        probability = part.objective.kind == "probability"
        if part.objective.extremum is not None:
            cx.diag.error("a threshold holds for the one policy sought: drop 'maximum'/'minimum' here",
                          part.span, code=CODE)
            ok = False
            continue
        bound = cx.bound(part.bound, probability=probability)
        if bound is not None and bound.op in (">", "<") and not (probability and bound.value in (0, 1)):
            weak = "at least" if bound.op == ">" else "at most"
            cx.diag.error(f"Storm's multi-objective engine reads a strict threshold as '{weak}' (its own warning), "
                          "so a verdict could be wrong where only the threshold itself is reached", part.span,
                          hint=f"say '{weak} ...' (a probability greater than 0 or less than 1 is decided exactly)",
                          code=CODE)
            ok = False
            continue
        f = objective(cx, part.objective, None, bound, notes) if bound is not None else None
        if f is None:
            ok = False
            continue
        out.append(f)
    return out if ok else None


def _chain(cx: Context, node) -> bool:
    if cx.setting.is_chain:
        cx.diag.error("a Markov chain has no policies to choose between, so a multi-objective query asks nothing "
                      "more than its parts", node.span, hint="state each bound as its own requirement, or ask for "
                      "each value", code=CODE)
        return True
    return False


def multi_sentence(cx: Context, node: MultiSentence) -> Translation | None:
    """Achievability ('There is a policy under which ...') and constrained optimisation ('What is the maximum ...
    while ...?', 'Maximise ... while ...')."""
    if node.kind == "objective" and not node.constraints and node.target.kind == "probability":
        return _single(cx, node)
    if _chain(cx, node):
        return None
    notes: list[str] = []
    thresholds = _thresholds(cx, node.constraints, notes)
    if node.kind == "achievability":
        if thresholds is None:
            return None
        formula = Multi(tuple(thresholds))
        reading = Reading("achievability", "globally", Probability.RUN, Quantifier.EXISTS)
        return cx.translation(RequirementKind.ACHIEVABILITY, formula, None, reading,
                              ["one policy must meet every threshold at once (Storm's achievability query)", *notes])
    target = node.target
    direction = node.direction if node.kind == "objective" else _default(target, target.extremum)
    if node.kind == "query" and target.extremum is None:
        what = "probability" if target.kind == "probability" else "expected value"
        cx.policy_warning(f"on an MDP the {what} depends on the policy; amarlc reports the "
                          f"{'maximum' if direction == 'max' else 'minimum'} (say 'the "
                          f"{'minimum' if direction == 'max' else 'maximum'} ...' for the other)", node.span)
    if node.kind == "objective" and target.extremum is not None and target.extremum != direction:
        cx.diag.error("the verb and the extremum disagree", target.span, code="E0503")
        return None
    goal = objective(cx, replace(target, extremum=None), direction, None, notes)
    if goal is None or thresholds is None:
        return None
    formula = Multi((goal, *thresholds))
    reading = Reading("constrained optimisation", "globally", Probability.RUN, Quantifier.QUERY)
    return cx.translation(RequirementKind.MULTI, formula, None, reading, [
        "the best value over the policies that meet every threshold (Storm's numerical multi-objective query); "
        "no value when no policy meets them together", *notes])


def _single(cx: Context, node: MultiSentence) -> Translation | None:
    """'Maximise the probability that P.' (no 'while'): the single objective it is, 'What is the maximum
    probability that P?'."""
    from amarlc.front.requirements.patterns import asked

    target = node.target
    if target.extremum is not None and target.extremum != node.direction:
        cx.diag.error("the verb and the extremum disagree", target.span, code="E0503")
        return None
    return asked(cx, target.span, target.body, scope=target.scope, leads=target.leads, tails=target.tails,
                 given=target.given, direction=None if cx.setting.is_chain else node.direction)


def tradeoff(cx: Context, node: TradeOffSentence) -> Translation | None:
    """A trade-off or Pareto question on a user's model: Storm's Pareto query over its objectives."""
    if _chain(cx, node):
        return None
    notes: list[str] = []
    formulas = []
    for item in node.objectives:
        extremum = item.extremum if isinstance(item, ObjectivePhrase) else None
        direction = _default(item, extremum) if isinstance(item, ObjectivePhrase) else None
        f = objective(cx, replace(item, extremum=None) if isinstance(item, ObjectivePhrase) else item, direction,
                      None, notes)
        if f is None:
            return None
        formulas.append(f)
    if len(set(formulas)) != len(formulas):
        cx.diag.error("a trade-off needs different objectives", node.span, code="E0508")
        return None
    reading = Reading("trade-off", "globally", Probability.RUN, Quantifier.QUERY)
    return cx.translation(RequirementKind.PARETO, Multi(tuple(formulas)), None, reading, [
        "Storm's Pareto query over the objectives, with a policy per vertex where Storm can give one "
        "(docs/policies.md)", *notes], checked=False)


def is_completion(cx: Context, item: ObjectivePhrase) -> bool:
    """'the probability that the mission is complete' (and nothing more: no scope, time or condition): the one
    probability a domain's front trades off."""
    if item.kind != "probability" or item.scope or item.leads or item.tails or item.given or item.extremum == "min":
        return False
    quiet = Context(cx.setting, Collector(), cx.rid)
    return _probability(quiet, item, "max") == Prob(F(Atom("done")), "max")


def refuse_on_domain(cx: Context, node: TradeOffSentence) -> None:
    """A trade-off over other probabilities or phrased rewards on a domain: the domain's fronts are weighted sums
    of costs, and of the probability of completing the mission."""
    item = next(o for o in node.objectives if isinstance(o, ObjectivePhrase) and not is_completion(cx, o))
    cx.diag.error("on a domain, a trade-off is between costs, the risk, the flags and the probability that the "
                  "mission is complete", item.span,
                  hint="say 'Trade off battery against risk' or 'Trade off the probability of completing against "
                  "battery'; bound another probability as a requirement, or ask 'What is the maximum probability "
                  "that ... while the expected ... is at most c?'", code=CODE)


# --- read-back -------------------------------------------------------------------------------------------


def _plain(f: Formula, words: Vocabulary) -> str:
    """An objective without its direction and bound, in words."""
    return english(replace(f, direction=None, bound=None), words)


def _threshold(f: Formula, words: Vocabulary) -> str:
    if isinstance(f, Prob):
        return f"{_plain(f, words)} is {bound_phrase(f.bound)[len('with probability '):]}"
    return f"{_plain(f, words)} is {_bound_words(f.bound)}"


def _bound_words(b: Bound) -> str:
    from amarlc.numeric import decimal_text

    return {">=": "at least", ">": "greater than", "<=": "at most", "<": "less than"}[b.op] + " " + \
        decimal_text(b.value)


def readback(t: Translation, words: Vocabulary) -> str:
    f = t.formula
    if t.kind == RequirementKind.ACHIEVABILITY:
        return "there is a (possibly randomised) policy under which, at once, " + " and ".join(
            _threshold(o, words) for o in f.objectives)
    if t.kind == RequirementKind.MULTI:
        goal, *rest = f.objectives
        extremum = "maximum" if goal.direction == "max" else "minimum"
        return (f"the {extremum} of {_plain(goal, words)}, over the policies under which "
                + " and ".join(_threshold(o, words) for o in rest) + " (no value if no policy meets them all)")
    return "the Pareto front over policies of: " + "; ".join(
        f"{'maximise' if o.direction == 'max' else 'minimise'} {_plain(o, words)}" for o in f.objectives)
