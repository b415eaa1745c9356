"""Structured-English requirements -> formulas, with their reading made explicit.

Every requirement gets: the pattern and scope it was read as; which probability reading it has (over the
whole run, or for every trigger occurrence); which quantifier over policies applies (there is a policy / for
every policy); a formula (amarlc.ir.formula); the verdict bound; and an English read-back produced from the
formula. One module per sentence family: patterns (patterns, probability sentences and questions, obligations
said as patterns; pattern_reading reads a pattern with its phrases), rewards (reward sentences, objectives,
reward questions), selection (trade-offs and selections); base holds what they share, readback the read-back. Checks that need a number from Storm (is an
expected reward infinite?) are made after checking, by the pipeline.
"""

from __future__ import annotations

import re
from dataclasses import replace

from amarlc.diagnostics import Collector
from amarlc.front.mission_syntax import (
    MultiSentence,
    ObjectivePhrase,
    ObjectiveSentence,
    Obligation,
    PatternSentence,
    ProbabilityQuestion,
    ProbabilitySentence,
    RewardQuestion,
    RewardSentence,
    SelectionSentence,
    Sentence,
    TradeOffSentence,
)
from amarlc.front.requirements import multi, patterns, rewards, selection
from amarlc.front.requirements.base import Context, Reading, Setting, Translation
from amarlc.front.requirements.patterns import PATTERN_PREDICATES
from amarlc.front.requirements.readback import readback

_FAMILIES = {
    PatternSentence: patterns.pattern_sentence,
    ProbabilitySentence: patterns.probability_sentence,
    ProbabilityQuestion: patterns.probability_question,
    Obligation: patterns.obligation,
    RewardSentence: rewards.reward_sentence,
    ObjectiveSentence: rewards.objective,
    RewardQuestion: rewards.reward_question,
    TradeOffSentence: lambda cx, node: _tradeoff(cx, node),
    SelectionSentence: selection.selection,
    MultiSentence: multi.multi_sentence,
}


def _tradeoff(cx: Context, node: TradeOffSentence) -> Translation | None:
    """On a user's model, Storm's Pareto query (multi.py); on a domain, a front of costs in words and, for a
    mission that can fail, the probability that the mission is complete."""
    if cx.v is None and not cx.setting.unavailable:
        return multi.tradeoff(cx, node)
    phrases = [i for i, o in enumerate(node.objectives) if isinstance(o, ObjectivePhrase)]
    if phrases and cx.v is None:
        return None
    completion = tuple(i for i in phrases if multi.is_completion(cx, node.objectives[i]))
    if len(completion) < len(phrases):  # a probability other than completing the mission, or an expected reward
        multi.refuse_on_domain(cx, node)
        return None
    return selection.tradeoff(cx, node, completion)


def translate(setting: Setting, diag: Collector, rid: str, sentence: Sentence) -> Translation | None:
    """One requirement's sentence (not a mission goal, not PCTL), or None after reporting why not to `diag`."""
    cx = Context(setting, diag, rid)
    t = _FAMILIES[type(sentence)](cx, sentence)
    t = None if t is None else cx.time_checked(t, sentence.span)
    if t is None:
        return None
    text = multi.readback(t, cx.words()) if t.kind in multi.KINDS else readback(t, cx.words())
    if t.complement:  # a question on a time-bounded 'always' on a continuous-time model (Context.time_checked)
        text = f"1 minus {text}"
    if setting.continuous_time:  # a CTMC's bounds and expected "steps" are time, in the model's unit
        text = re.sub(r"\bsteps\b", setting.time_words, text)
    return replace(t, readback=text)


__all__ = ["translate", "Setting", "Translation", "Reading", "readback", "PATTERN_PREDICATES"]
