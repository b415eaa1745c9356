"""Trade-offs ("Trade off battery against risk") and selections ("Select the policy with the most flags whose
risk is at most 0.3"): not checked here, but kept for the synthesis stage as a TradeOff and a Selection."""

from __future__ import annotations

from amarlc.front.mission_syntax import SelectionSentence, TradeOffSentence, Words
from amarlc.front.objectives import COMPLETION, Constraint, Objective, Selection, TradeOff
from amarlc.front.requirements.base import Context, Probability, Quantifier, Reading, RequirementKind, Translation
from amarlc.front.vocabulary import phrase
from amarlc.ir.formula import F, Atom, Multi, Prob, Reward

# the words that name the probability of completing the mission, as a trade-off's or a selection's quantity
COMPLETION_PHRASES = frozenset({
    "probability of completing", "probability of completion", "completion probability", "probability of success",
    "probability of completing the mission", "probability of completion of the mission", "completion",
    "probability of mission completion", "mission completion probability", "success probability"})


def is_completion(words: Words) -> bool:
    """'the probability of completing (the mission)', 'completion probability', ...: the completion probability."""
    text, _ = phrase(words)
    return text.lower() in COMPLETION_PHRASES


def _objective(cx: Context, words: Words) -> Objective | None:
    if is_completion(words):
        return Objective(COMPLETION, "max")
    name = cx.structure(words)
    if name is None:
        return None
    return Objective(name, "max" if name == "goal" else "min")


def front_formula(objectives: list[Objective], on_domain: bool) -> Multi:
    """The front's objectives as Storm's formulas: each expected reward until the mission is complete (on a
    user's model, which has no "done", the expected total); with the completion probability among them (a
    mission that can fail), the probability of completing and each cost until the mission is over."""
    stochastic = any(o.name == COMPLETION for o in objectives)
    target = (Atom("end") if stochastic else Atom("done")) if on_domain else None
    return Multi(tuple(Prob(F(Atom("done")), "max") if o.name == COMPLETION else
                       Reward(o.name, "reach" if target else "total", o.direction, target=target)
                       for o in objectives))


def tradeoff(cx: Context, node: TradeOffSentence, completion: tuple[int, ...] = ()) -> Translation | None:
    """A domain's trade-off; `completion`: the positions of objectives already read as the completion
    probability ('the probability that the mission is complete')."""
    objectives = [Objective(COMPLETION, "max") if i in completion else _objective(cx, w)
                  for i, w in enumerate(node.objectives)]
    if any(o is None for o in objectives):
        return None
    if len({o.name for o in objectives}) != len(objectives):
        cx.diag.error("a trade-off needs different objectives", node.span, code="E0508")
        return None
    formula = front_formula(objectives, cx.v is not None)
    reading = Reading("trade-off", "globally", Probability.NONE, Quantifier.QUERY)
    return cx.translation(RequirementKind.TRADEOFF, formula, None, reading,
                          ["a Pareto query over policies; the front and its policies come from `amarlc pareto`"],
                          checked=False, tradeoff=TradeOff(tuple(objectives)))


def selection(cx: Context, node: SelectionSentence) -> Translation | None:
    target = COMPLETION if is_completion(node.target) else cx.structure(node.target)
    if target is None:
        return None
    constraints = []
    for c in node.conditions:
        completion = is_completion(c.words)
        name = COMPLETION if completion else cx.structure(c.words)
        bound = cx.bound(c.bound, probability=completion)
        if name is None or bound is None:
            return None
        constraints.append(Constraint(name, bound.op, bound.value))
    reading = Reading("selection", "globally", Probability.NONE, Quantifier.NONE)
    return cx.translation(RequirementKind.SELECTION, None, None, reading,
                          ["chooses one policy of the Pareto front (synthesis stage)"], checked=False,
                          selection=Selection(Objective(target, node.extremum), tuple(constraints), node.every))
