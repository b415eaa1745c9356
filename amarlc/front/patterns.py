"""The specification-pattern catalogue: pattern x scope -> temporal formula.

Patterns follow Dwyer et al. (occurrence and order patterns, five scopes), with Grunske's
probabilistic and time-bounded forms (ProProST) and the per-trigger reading of Grunske and
FRET for response patterns. The table in docs/requirements.md lists every cell with its
sources; tests/test_pattern_semantics.py checks every cell against an independent evaluator
of the English path semantics.

Scopes (Q opens, R closes):
  globally          the whole run
  before R          the run up to the first R; the whole run if R never holds (FRET's reading,
                    so "before R, P never holds" still forbids P on runs without R)
  after Q           the run from the first Q on; nothing is required if Q never holds
  between Q and R   every segment from a Q (where R does not hold) to the next R; segments that
                    R never closes are not constrained (Dwyer)
  after Q until R   like between, but a segment that R never closes runs to the end (Dwyer)

Time bounds count steps from the start of the run (globally, before), from the first Q (after)
or from every Q inside a segment (between, after-until); for response patterns, from the
trigger P.
"""

from __future__ import annotations

from dataclasses import dataclass

from amarlc.ir.formula import (
    TRUE,
    UNBOUNDED,
    Bound,
    F,
    Formula,
    G,
    Prob,
    RewardUntil,
    Steps,
    Until,
    WeakUntil,
    conj,
    disj,
    implies,
    neg,
)

PATTERNS = ("existence", "absence", "universality", "bounded_existence", "precedence", "response",
            "constrained_response", "until", "transient", "steady_state")
SCOPES = ("globally", "before", "after", "between", "after_until")

# patterns whose probability can be read per trigger occurrence
TRIGGER_PATTERNS = ("response", "constrained_response")


class Unsupported(Exception):
    """This pattern/scope/bound combination has no translation; the message says why."""


@dataclass(frozen=True)
class PatternSpec:
    pattern: str
    scope: str = "globally"
    p: Formula | None = None  # the pattern's proposition (the trigger for response)
    s: Formula | None = None  # the second proposition (response, until, precedence)
    z: Formula | None = None  # the constraint of constrained response
    q: Formula | None = None  # scope start
    r: Formula | None = None  # scope end
    steps: Steps = UNBOUNDED
    count: int | None = None  # bounded existence: at most `count` times


def check_supported(spec: PatternSpec, per_trigger: bool) -> None:
    if spec.pattern not in PATTERNS:
        raise Unsupported(f"unknown pattern {spec.pattern!r}")
    if spec.scope not in SCOPES:
        raise Unsupported(f"unknown scope {spec.scope!r}")
    timed = not spec.steps.trivial
    if spec.steps.reward is not None and (spec.pattern != "existence" or spec.scope != "globally" or per_trigger):
        # Storm 2.0's reward-bounded until ignores a left side other than true: "p" U{"cost"}<=4 "s" gave 1 on a
        # model whose initial state has neither p nor s (bench/semantics.py), so only F{..}<=c is emitted
        raise Unsupported("a bound on a cost or reward accumulated ('before the battery used exceeds 30') is "
                          "supported on 'eventually P' in the global scope only, read over the whole run (Storm's "
                          "F{\"battery\"}<=30 P); the nearest supported form is 'The probability that P eventually "
                          "holds before the battery used exceeds 30 ...'")
    if spec.pattern in ("transient", "steady_state") and spec.scope != "globally":
        raise Unsupported(f"a {spec.pattern.replace('_', ' ')} pattern has no scope: it is about one step or "
                          "the long run of the whole run")
    if spec.pattern == "bounded_existence" and spec.scope != "globally":
        raise Unsupported("'at most N times' is supported in the global scope only")
    if spec.pattern in ("bounded_existence", "precedence") and timed:
        raise Unsupported(f"a time bound on {spec.pattern.replace('_', ' ')} is not supported")
    if per_trigger:
        if spec.pattern not in TRIGGER_PATTERNS:
            raise Unsupported("only response patterns have a trigger to read the probability per occurrence")
        if spec.scope == "between":
            raise Unsupported("'between Q and R' per trigger is a conditional probability, which PCTL on MDPs "
                              "cannot express; put the probability first to read it over the whole run, or use "
                              "'after Q until R'")
    if spec.steps.low and spec.steps.high is not None and spec.steps.low > spec.steps.high:
        raise Unsupported(f"the step interval {spec.steps.low}..{spec.steps.high} is empty")
    if spec.q is not None and spec.r is not None and spec.q == spec.r:
        raise Unsupported("the scope opens and closes on the same condition, so it is always empty")


# --- run-level reading: one path formula under P ---------------------------------------------------


def _within(segment_end: Formula | None, goal: Formula, steps: Steps) -> Formula:
    """goal holds before segment_end (if any), within steps: !R U^I (goal & !R)."""
    if segment_end is None:
        return F(goal, steps)
    return Until(neg(segment_end), conj(goal, neg(segment_end)), steps)


def _occurs(spec: PatternSpec, p: Formula, end: Formula | None) -> Formula:
    """p occurs in the current segment (which ends at `end`, or never)."""
    return _within(end, p, spec.steps)


def _segment_body(spec: PatternSpec, end: Formula | None) -> Formula:
    """The pattern, evaluated from the current position, on a segment closed by `end` (None: no end)."""
    P, S, Z = spec.p, spec.s, spec.z
    pat = spec.pattern
    if pat == "existence":
        return _occurs(spec, P, end)
    if pat == "absence":
        return neg(_occurs(spec, P, end))
    if pat == "universality":
        return neg(_occurs(spec, neg(P), end))
    if pat == "until":
        if end is None:
            return Until(P, S, spec.steps)
        return Until(conj(P, neg(end)), conj(S, neg(end)), spec.steps)
    if pat == "precedence":
        # S precedes P: P does not hold until S holds (S may coincide with the first P)
        return WeakUntil(neg(P), S if end is None else disj(S, end))
    if pat in ("response", "constrained_response"):
        left = TRUE if pat == "response" else neg(Z)
        if end is None:
            reply = Until(left, S, spec.steps)
            return G(implies(P, reply))
        reply = Until(conj(left, neg(end)), conj(S, neg(end)), spec.steps)
        return WeakUntil(implies(P, reply), end)
    if pat == "bounded_existence":
        return _at_most(P, spec.count)
    raise Unsupported(pat)


def _at_most(p: Formula, k: int) -> Formula:
    """p holds in at most k maximal blocks of consecutive steps (Dwyer's bounded existence)."""
    out: Formula = G(neg(p))
    for _ in range(k):
        out = WeakUntil(neg(p), WeakUntil(p, out))
    return out


def path_formula(spec: PatternSpec) -> Formula:
    """The run-level path formula of a pattern under its scope."""
    check_supported(spec, per_trigger=False)
    if spec.steps.reward is not None:  # existence, globally (check_supported): F{"cost"}<=c P
        f = _segment_body(spec, None)
        return RewardUntil(f.left, f.right, spec.steps.reward, spec.steps.high)
    Q, R = spec.q, spec.r
    if spec.pattern == "transient":
        return F(spec.p, Steps(spec.steps.high, spec.steps.high))
    if spec.scope == "globally":
        return _segment_body(spec, None)
    if spec.scope == "before":
        return _segment_body(spec, R)
    if spec.scope == "after":
        # from the first Q on: !Q W (Q & body)
        return WeakUntil(neg(Q), conj(Q, _segment_body(spec, None)))
    if spec.scope == "between":
        return G(implies(conj(Q, neg(R), F(R)), _segment_body_closed(spec, R)))
    if spec.scope == "after_until":
        return G(implies(conj(Q, neg(R)), _segment_body(spec, R)))
    raise Unsupported(spec.scope)


def _segment_body_closed(spec: PatternSpec, end: Formula) -> Formula:
    """Between Q and R: the segment is known to be closed by R, so weak forms become strong."""
    body = _segment_body(spec, end)
    if isinstance(body, WeakUntil) and spec.pattern in ("response", "constrained_response", "precedence"):
        return Until(body.left, body.right)
    return body


# --- per-trigger reading: nested P ------------------------------------------------------------------


def trigger_formula(spec: PatternSpec, inner: Bound, outer_direction: str | None) -> Formula:
    """Every trigger P is answered by S with probability `inner` (Grunske/FRET reading).

    The result is a query for the probability (maximised or minimised over policies by
    `outer_direction`) that every trigger is answered in that sense; requirements ask it to be 1.
    The inner bound is Storm's: for every policy from the trigger on.
    """
    check_supported(spec, per_trigger=True)
    P, S, Z, Q, R = spec.p, spec.s, spec.z, spec.q, spec.r
    left = TRUE if spec.pattern == "response" else neg(Z)

    def answered(end: Formula | None) -> Formula:
        if end is None:
            return Prob(Until(left, S, spec.steps), None, inner)
        return Prob(Until(conj(left, neg(end)), conj(S, neg(end)), spec.steps), None, inner)

    def all_triggers(end: Formula | None) -> Formula:
        """State formula: from here, no trigger before `end` goes unanswered, on every path."""
        if end is None:
            return Prob(G(implies(P, answered(None))), None, Bound(">=", 1))
        return Prob(Until(neg(end), conj(P, neg(end), neg(answered(end)))), None, Bound("<=", 0))

    if spec.scope == "globally":
        path = G(implies(P, answered(None)))
    elif spec.scope == "before":
        path = neg(Until(neg(R), conj(P, neg(R), neg(answered(R)))))
    elif spec.scope == "after":
        path = G(implies(Q, all_triggers(None)))
    elif spec.scope == "after_until":
        path = G(implies(conj(Q, neg(R)), all_triggers(R)))
    else:
        raise Unsupported(spec.scope)
    return Prob(path, outer_direction, None)


__all__ = ["PatternSpec", "PATTERNS", "SCOPES", "TRIGGER_PATTERNS", "Unsupported", "path_formula",
           "trigger_formula", "check_supported"]
