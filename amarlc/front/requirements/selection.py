"""Trade-offs ("Trade off battery against risk") and selections ("Select the policy with the most flags whose
risk is at most 0.3"): not checked here, but kept for the synthesis stage as a TradeOff and a Selection."""

from __future__ import annotations

from amarlc.front.mission_syntax import SelectionSentence, TradeOffSentence, Words
from amarlc.front.objectives import Constraint, Objective, Selection, TradeOff
from amarlc.front.requirements.base import Context, Probability, Quantifier, Reading, RequirementKind, Translation
from amarlc.ir.formula import Atom, Multi, Reward


def _objective(cx: Context, words: Words) -> Objective | None:
    name = cx.structure(words)
    if name is None:
        return None
    return Objective(name, "max" if name == "goal" else "min")


def tradeoff(cx: Context, node: TradeOffSentence) -> Translation | None:
    objectives = [_objective(cx, w) for w in node.objectives]
    if any(o is None for o in objectives):
        return None
    if len({o.name for o in objectives}) != len(objectives):
        cx.diag.error("a trade-off needs different objectives", node.span, code="E0508")
        return None
    # the front's objectives: each expected reward until the mission is complete (on a user's model, which has
    # no "done", the expected total)
    target = Atom("done") if cx.v is not None else None
    formula = Multi(tuple(Reward(o.name, "reach" if target else "total", o.direction, target=target)
                          for o in objectives))
    reading = Reading("trade-off", "globally", Probability.NONE, Quantifier.QUERY)
    return cx.translation(RequirementKind.TRADEOFF, formula, None, reading,
                          ["a Pareto query over policies; the front and its policies come from `amarlc pareto`"],
                          checked=False, tradeoff=TradeOff(tuple(objectives)))


def selection(cx: Context, node: SelectionSentence) -> Translation | None:
    target = cx.structure(node.target)
    if target is None:
        return None
    constraints = []
    for c in node.conditions:
        name = cx.structure(c.words)
        bound = cx.bound(c.bound, probability=False)
        if name is None or bound is None:
            return None
        constraints.append(Constraint(name, bound.op, bound.value))
    reading = Reading("selection", "globally", Probability.NONE, Quantifier.NONE)
    return cx.translation(RequirementKind.SELECTION, None, None, reading,
                          ["chooses one policy of the Pareto front (synthesis stage)"], checked=False,
                          selection=Selection(Objective(target, node.extremum), tuple(constraints), node.every))
