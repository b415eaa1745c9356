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

from dataclasses import dataclass, replace

from amarlc.diagnostics import UnsupportedError
from amarlc.ir.formula import (
    TRUE,
    UNBOUNDED,
    Bound,
    F,
    Formula,
    G,
    Next,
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
            "constrained_response", "until", "transient", "steady_state", "min_duration", "consecutive", "recurrence",
            "response_invariance")
SCOPES = ("globally", "before", "after", "between", "after_until", "in_mode", "after_mode")
MODE_SCOPES = ("in_mode", "after_mode")  # FRET's mode scopes; the mode M is `q`
# patterns whose time bound may be nested in a window on where their obligations start (a leading time phrase)
WINDOWED = ("response", "constrained_response", "response_invariance", "min_duration", "consecutive")
DURATIONS = ("min_duration", "consecutive")

# patterns whose probability can be read per trigger occurrence (every other pattern: per mode entry, in a mode scope)
TRIGGER_PATTERNS = ("response", "constrained_response", "response_invariance")
# scopes in which a pattern without a trigger still has a probability per occurrence: per entry to the mode (in mode
# M), at the mode's first exit (after mode M), as probabilistic FRET reads every pattern there
ENTRY_SCOPES = ("in_mode", "after_mode")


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
    # bounded existence: at most `count` times; durations: `count` states; response invariance: the reply S holds in
    # the `count` states from the trigger on (the trigger's included)
    count: int | None = None
    event: bool = False  # response: the trigger is P becoming true (FRET's rising edge), not every P-state
    window: Steps = UNBOUNDED  # where triggers (durations: stretches) may start, counted from the segment's start

    @property
    def nested(self) -> bool:
        """Read with the general triggered form (events, windows, durations, mode scopes), not the classic cells."""
        return (self.event or not self.window.trivial or self.pattern in DURATIONS
                or self.scope in MODE_SCOPES)


def check_supported(spec: PatternSpec, per_trigger: bool) -> None:
    if spec.pattern not in PATTERNS:
        raise UnsupportedError(f"unknown pattern {spec.pattern!r}")
    if spec.scope not in SCOPES:
        raise UnsupportedError(f"unknown scope {spec.scope!r}")
    timed = not spec.steps.trivial
    if spec.steps.reward is not None and (spec.pattern != "existence" or spec.scope != "globally" or per_trigger):
        # Storm 2.0's reward-bounded until ignores a left side other than true: "p" U{"cost"}<=4 "s" gave 1 on a
        # model whose initial state has neither p nor s (bench/semantics.py), so only F{..}<=c is emitted
        raise UnsupportedError("a bound on a cost or reward accumulated ('before the battery used exceeds 30', 'after "
                          "the utility accumulated reaches 5') is supported on 'eventually P' in the global scope "
                          "only, read over the whole run (Storm's F{\"battery\"}<=30 P, F{\"utility\"}>=5 P); the "
                          "nearest supported form is 'The probability that P eventually holds before the battery used "
                          "exceeds 30 ...'")
    if spec.event and spec.pattern not in TRIGGER_PATTERNS:
        raise UnsupportedError("only a response has a trigger that can become true; say 'When P becomes true, S shall "
                          "hold ...'")
    if not spec.window.trivial and spec.pattern not in WINDOWED:
        raise UnsupportedError("a leading time phrase nests with a second time bound only on a response (a window on "
                          "its triggers: 'Within 20 steps, whenever P, S shall hold within 3 steps') or a duration")
    if spec.pattern == "recurrence":
        if timed:
            raise UnsupportedError("'infinitely often' takes no time bound: it is about the whole infinite run")
        if spec.scope not in ("globally", "after", "after_mode"):
            raise UnsupportedError("'infinitely often' is about the rest of an infinite run, so it takes a scope that "
                              "never ends: the global scope, 'After Q' or 'After mode M'; the nearest supported form "
                              "is 'After Q, P shall hold infinitely often'")
    if spec.pattern == "response_invariance":
        if timed:
            raise UnsupportedError("a reply that lasts ('S shall hold for k steps') takes no time bound of its own; a "
                              "leading time phrase is a window on the triggers: 'Within 20 steps, whenever P, S "
                              "shall hold for 3 steps'")
        if not spec.count or spec.count < 1:
            raise UnsupportedError("a duration is at least 1 step")
    if spec.pattern in DURATIONS:
        if not spec.steps.trivial:
            raise UnsupportedError("a duration takes one time bound, on where its stretch starts")
        if not spec.count or spec.count < 1:
            raise UnsupportedError("a duration is at least 1 step")
    w = spec.window
    if w.low and w.high is not None and w.low > w.high:
        raise UnsupportedError(f"the step interval {w.low}..{w.high} is empty")
    if spec.scope in MODE_SCOPES and spec.pattern in ("transient", "steady_state", "bounded_existence"):
        nearest = {"transient": "'In mode M, P shall hold between k and k steps' (at step k of every stretch of "
                                "the mode)",
                   "steady_state": "'In the long run, M and P shall hold with probability at least p' (the "
                                   "long-run fraction of time in M with P)",
                   "bounded_existence": "'P shall hold at most k times' in the global scope"}[spec.pattern]
        raise UnsupportedError(f"a {spec.pattern.replace('_', ' ')} pattern has no reading inside a mode scope ('in "
                          f"mode M' / 'after mode M'): it counts steps or stretches of the whole run; the nearest "
                          f"supported form is {nearest}")
    if spec.pattern in ("transient", "steady_state") and spec.scope != "globally":
        raise UnsupportedError(f"a {spec.pattern.replace('_', ' ')} pattern has no scope: it is about one step or "
                          "the long run of the whole run")
    if spec.pattern == "bounded_existence" and spec.scope != "globally":
        raise UnsupportedError("'at most N times' is supported in the global scope only")
    if spec.pattern in ("bounded_existence", "precedence") and timed:
        raise UnsupportedError(f"a time bound on {spec.pattern.replace('_', ' ')} is not supported")
    if per_trigger:
        if spec.pattern not in TRIGGER_PATTERNS and spec.scope not in ENTRY_SCOPES:
            raise UnsupportedError("only response patterns have a trigger to read the probability per occurrence (and "
                              "every pattern in a mode scope: per entry to the mode)")
        if spec.scope == "between":
            raise UnsupportedError("'between Q and R' per trigger is a conditional probability, which PCTL on MDPs "
                              "cannot express; put the probability first to read it over the whole run, or use "
                              "'after Q until R'")
    if spec.steps.low and spec.steps.high is not None and spec.steps.low > spec.steps.high:
        raise UnsupportedError(f"the step interval {spec.steps.low}..{spec.steps.high} is empty")
    if spec.q is not None and spec.r is not None and spec.q == spec.r:
        raise UnsupportedError("the scope opens and closes on the same condition, so it is always empty")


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
    if spec.nested and pat in WINDOWED:
        return _triggered_body(spec, end)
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
    if pat in TRIGGER_PATTERNS:
        if end is None:
            return G(implies(P, _reply(spec, None)))
        return WeakUntil(implies(P, _reply(spec, end)), end)
    if pat == "bounded_existence":
        return _at_most(P, spec.count)
    if pat == "recurrence":  # P at infinitely many positions: G F P (check_supported: no segment that ends)
        return G(F(P))
    raise UnsupportedError(pat)


# --- events, windows, durations (FRET's rising edges and mode scopes, nested time bounds) --------------------


def _reply(spec: PatternSpec, end: Formula | None) -> Formula:
    """A response's reply from the trigger: S (after no Z) within the response's time bound, before `end`; for a
    response invariance, S in the `count` states from the trigger on, or until `end` comes."""
    if spec.pattern == "response_invariance":
        return _stays(spec.s, spec.count, end)
    left = TRUE if spec.pattern == "response" else neg(spec.z)
    if end is None:
        return Until(left, spec.s, spec.steps)
    return Until(conj(left, neg(end)), conj(spec.s, neg(end)), spec.steps)


def _stays(p: Formula, k: int, end: Formula | None) -> Formula:
    """From here, p holds in the next k states (here included), or until `end` if it comes first."""
    if k <= 1:
        return p
    if end is None:
        return G(p, Steps(None, k - 1))
    return neg(Until(neg(end), conj(neg(p), neg(end)), Steps(None, k - 1)))


def _always(x: Formula, window: Steps) -> Formula:
    """x at every offset of `window` from here (Storm has no bounded G: a lower bound goes through !F)."""
    if window.low:
        return neg(F(neg(x), window))
    return G(x, window)


def every_trigger(trigger: Formula, obligation: Formula, end: Formula | None, window: Steps, event: bool) -> Formula:
    """Path formula from a segment's start: every trigger of the segment (which ends at `end`, or never) at an
    offset in `window` meets `obligation` (a formula read at the trigger). With `event`, the triggers are the
    positions where `trigger` becomes true: it holds there and did not hold one step before; a trigger holding at
    the segment's start counts (FRET's reading of the first state). A rising edge at offset i is seen at offset
    i - 1 (!P & X P: Storm's LTL has no past), so that part's window is `window` shifted by one."""
    if not event:
        if end is None:
            return _always(implies(trigger, obligation), window)
        return neg(Until(neg(end), conj(trigger, neg(end), neg(obligation)), window))
    parts = []
    if not window.low:  # offset 0: the segment's start
        parts.append(implies(trigger if end is None else conj(trigger, neg(end)), obligation))
    if window.high is None or window.high >= 1:
        shifted = Steps(window.low - 1 if window.low and window.low > 1 else None,
                        None if window.high is None else window.high - 1)
        edge = Next(conj(trigger, neg(obligation)) if end is None else conj(trigger, neg(end), neg(obligation)))
        left = TRUE if end is None else neg(end)
        parts.append(neg(Until(left, conj(neg(trigger), left, edge), shifted)))
    return conj(*parts)


def _triggered_body(spec: PatternSpec, end: Formula | None) -> Formula:
    """Responses with an event trigger or a window on their triggers, and durations, on a segment."""
    P, k = spec.p, spec.count
    if spec.pattern in TRIGGER_PATTERNS:
        return every_trigger(P, _reply(spec, end), end, spec.window, spec.event)
    if spec.pattern == "min_duration":  # every stretch of P lasts at least k states (or to the segment's end)
        return every_trigger(P, _stays(P, k, end), end, spec.window, True)
    # consecutive: a stretch of k P-states inside the segment, starting at an offset in the window
    run = _stays(P if end is None else conj(P, neg(end)), k, None)
    return F(run, spec.window) if end is None else Until(neg(end), run, spec.window)


def _in_mode(m: Formula, body: Formula) -> Formula:
    """body holds from the start of every stretch of consecutive m-states: (m -> body) & G((!m & X m) -> X body)."""
    return conj(implies(m, body), G(implies(conj(neg(m), Next(m)), Next(body))))


def _after_mode(m: Formula, body: Formula) -> Formula:
    """body holds from the first state after the first stretch of m (nothing is required if m never ends):
    !(m & X !m) W (m & X (!m & body))."""
    leaving = conj(m, Next(neg(m)))
    return WeakUntil(neg(leaving), conj(m, Next(conj(neg(m), body))))


def _at_most(p: Formula, k: int) -> Formula:
    """p holds in at most k maximal blocks of consecutive steps (Dwyer's bounded existence)."""
    out: Formula = G(neg(p))
    for _ in range(k):
        out = WeakUntil(neg(p), WeakUntil(p, out))
    return out


def path_formula(spec: PatternSpec) -> Formula:
    """The run-level path formula of a pattern under its scope."""
    check_supported(spec, per_trigger=False)
    if spec.steps.reward is not None:  # existence, globally (check_supported): F{"cost"}<=c P, or F{"u"}>=c P
        f = _segment_body(spec, None)
        lower = spec.steps.high is None
        return RewardUntil(f.left, f.right, spec.steps.reward, spec.steps.low if lower else spec.steps.high, lower,
                           spec.steps.low_text if lower else spec.steps.high_text)
    Q, R = spec.q, spec.r
    if spec.pattern == "transient":
        return F(spec.p, replace(spec.steps, low=spec.steps.high))  # keeps how the bound is said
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
    if spec.scope == "in_mode" and spec.pattern == "universality" and spec.steps.trivial:
        return G(implies(Q, spec.p))  # FRET's G(M -> P): every M-state is in a stretch, so the same as the segments'
    if spec.scope == "in_mode":  # FRET: every stretch where the mode M (q) holds, ending when M stops
        return _in_mode(Q, _segment_body(spec, neg(Q)))
    if spec.scope == "after_mode":  # FRET: from the first time M ends
        return _after_mode(Q, _segment_body(spec, None))
    raise UnsupportedError(spec.scope)


def _segment_body_closed(spec: PatternSpec, end: Formula) -> Formula:
    """Between Q and R: the segment is known to be closed by R, so weak forms become strong."""
    body = _segment_body(spec, end)
    if isinstance(body, WeakUntil) and spec.pattern in (*TRIGGER_PATTERNS, "precedence"):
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
    if spec.pattern not in TRIGGER_PATTERNS:  # a mode scope (check_supported): per entry, or at the first exit
        return _entry_formula(spec, inner, outer_direction)
    if spec.nested:
        return _trigger_formula_nested(spec, inner, outer_direction)
    P, Q, R = spec.p, spec.q, spec.r

    def answered(end: Formula | None) -> Formula:
        return Prob(_reply(spec, end), None, inner)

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
        raise UnsupportedError(spec.scope)
    return Prob(path, outer_direction, None)


def _entry_formula(spec: PatternSpec, inner: Bound, outer_direction: str | None) -> Formula:
    """Probabilistic FRET's reading of a pattern in a mode scope with its probability: at every entry to the mode M
    (in mode: the first state of every stretch of M), the probability that the pattern holds on that stretch is ~ p
    (under every policy from there, as Storm's nested P reads it); after mode: at the first state after the first
    stretch of M, the probability that the pattern holds from there on."""
    if spec.scope == "in_mode":
        return Prob(_in_mode(spec.q, Prob(_segment_body(spec, neg(spec.q)), None, inner)), outer_direction, None)
    return Prob(_after_mode(spec.q, Prob(_segment_body(spec, None), None, inner)), outer_direction, None)


def _trigger_formula_nested(spec: PatternSpec, inner: Bound, outer_direction: str | None) -> Formula:
    """The per-trigger reading with event triggers, a window on the triggers, or a mode scope: every trigger of a
    segment (as `every_trigger` counts them) satisfies Rs = P~p [reply]; for a scope that opens on a condition,
    from its opening on every path (P>=1 [...]), as the classic after and after-until cells read it."""
    P, Q, R = spec.p, spec.q, spec.r

    def answered(end: Formula | None) -> Formula:
        return Prob(_reply(spec, end), None, inner)

    def all_triggers(end: Formula | None) -> Formula:
        return every_trigger(P, answered(end), end, spec.window, spec.event)

    def surely(end: Formula | None) -> Formula:
        return Prob(all_triggers(end), None, Bound(">=", 1))

    scope = spec.scope
    if scope == "globally":
        path = all_triggers(None)
    elif scope == "before":
        path = all_triggers(R)
    elif scope == "after":
        path = WeakUntil(neg(Q), conj(Q, surely(None)))
    elif scope == "after_until":
        path = G(implies(conj(Q, neg(R)), surely(R)))
    elif scope == "in_mode":
        path = _in_mode(Q, surely(neg(Q)))
    elif scope == "after_mode":
        path = _after_mode(Q, surely(None))
    else:
        raise UnsupportedError(scope)
    return Prob(path, outer_direction, None)


__all__ = ["PatternSpec", "PATTERNS", "SCOPES", "MODE_SCOPES", "WINDOWED", "DURATIONS", "TRIGGER_PATTERNS",
           "ENTRY_SCOPES", "path_formula", "trigger_formula", "check_supported", "every_trigger"]
