"""A translated requirement said back in English, from its formula and verdict rule (never from the sentence
the user wrote), so that the read-back shows what will be checked."""

from __future__ import annotations

from amarlc.front.objectives import COMPLETION
from amarlc.front.requirements.base import Probability, Translation
from amarlc.ir.english import Vocabulary, bound_phrase, english
from amarlc.ir.formula import Bound, LongRun, Prob, Reward
from amarlc.numeric import decimal_text


def readback(t: Translation, words: Vocabulary) -> str:
    """The English reading of a translated requirement."""
    r = t.reading
    if t.formula is None:
        sel = t.selection
        def said(name: str) -> str:
            return "probability of completing the mission" if name == COMPLETION else words.structure(name)

        cons = " and ".join(f"{said(c.name)} {c.op} {float(c.value):g}" for c in sel.constraints)
        extra = f" among those with {cons}" if cons else ""
        if sel.satisfies_all:
            extra += " among those that satisfy every requirement"
        most = ("highest" if sel.objective.name == COMPLETION else "most") if sel.objective.direction == "max" \
            else "least"
        return f"choose the policy with the {most} {said(sel.objective.name)}{extra}"
    f = t.formula
    if t.over is not None:  # the least / greatest / average, over a set of states, of the value
        lead = t.over.words(t.over.said)
        text = f"{lead} {english(f, words)}"
        if t.bound is None:
            return text
        return f"{text} is {_BOUND_WORDS[t.bound.op]} {decimal_text(t.bound.value)}"
    if t.bound is None:
        return english(f, words)
    bound_words = {">=": "at least", ">": "greater than", "<=": "at most", "<": "less than"}[t.bound.op]
    value = decimal_text(t.bound.value)
    if isinstance(f, Prob):
        body = english(f.path, words)
        if r.probability == Probability.TRIGGER:
            who = "there is a policy under which" if f.direction == "max" else (
                "under every policy" if f.direction == "min" else "")
            return f"{who}{', ' if who else ''}with probability 1, {body}"
        who = _who(f.direction, t.bound)
        return f"{who}{', ' if who else ''}{bound_phrase(t.bound)}, {body}"
    if isinstance(f, (Reward, LongRun)):
        what = english(type(f)(**{**f.__dict__, "direction": None}), words)
        who = "" if words.chain else _who(f.direction, t.bound)  # a chain's Tmin (a constant T) has no policy
        return f"{who}{' ' if who else ''}{what} is {bound_words} {value}"
    return english(f, words)


_BOUND_WORDS = {">=": "at least", ">": "greater than", "<=": "at most", "<": "less than"}


def _who(direction: str | None, bound: Bound) -> str:
    if direction is None:
        return ""
    exists = (direction == "max") == bound.is_lower
    return "there is a policy under which" if exists else "under every policy"
