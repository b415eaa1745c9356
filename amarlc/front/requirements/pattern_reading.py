"""Reading a pattern with what the sentence says around it (`Phrasing`): its probability, policies, time bounds,
duration and scope, then the formula of the catalogue (amarlc.front.patterns), read over the whole run, for every
trigger, or in the long run. The sentence families (requirements/patterns.py) give the pattern and the phrases."""

from __future__ import annotations

from dataclasses import dataclass, replace
from fractions import Fraction

from amarlc.diagnostics import Span, UnsupportedError
from amarlc.front.mission_syntax import (
    Core,
    Duration,
    PolicyPhrase,
    ProbabilityPhrase,
    Scope,
    StepBound,
)
from amarlc.front.patterns import (
    DURATIONS,
    ENTRY_SCOPES,
    TRIGGER_PATTERNS,
    WINDOWED,
    PatternSpec,
    path_formula,
    trigger_formula,
)
from amarlc.front.requirements.base import (
    Context,
    Probability,
    Quantifier,
    Reading,
    RequirementKind,
    Translation,
    position,
)
from amarlc.ir.formula import Atom, Bound, Formula, LongRun, Prob, Steps
from amarlc.ir.pctl import unrolled_steps
from amarlc.numeric import MAX_OCCURRENCES, MAX_STEPS, MAX_UNROLLED_STEPS, decimal_text


@dataclass(frozen=True)
class Phrasing:
    """What a sentence says around its pattern: the scope, the phrases before (`leads`) and after it (`tails`:
    probability, policies, time bounds, durations), and what the sentence gave elsewhere: a probability bound
    (`forced_bound`), a quantifier over policies, or, for a question (`asked`), the query's direction ("max", "min",
    or None on a DTMC)."""

    scope: Scope | None = None
    leads: tuple = ()
    tails: tuple = ()
    forced_bound: Bound | None = None
    quantifier: str | None = None
    asked: bool = False
    direction: str | None = None

    def of(self, *kinds: type) -> list:
        """The phrases of these kinds, leads first."""
        return [p for p in (*self.leads, *self.tails) if isinstance(p, kinds)]


def pattern(cx: Context, span: Span, core: Core | None, said: Phrasing,
            spec: PatternSpec | None = None) -> Translation | None:
    """A pattern with its scope, probability, policies and time bound. `spec` when the caller already read the
    pattern (then `core` is None)."""
    if not _one_of_each(cx, span, said):
        return None
    spec = spec or read_core(cx, core)
    if spec is None:
        return None
    spec = _with_duration(cx, spec, core, said)
    if spec is None:
        return None
    timed = _with_time_bounds(cx, spec, core, said)
    if timed is None:
        return None
    spec, window_bounds, step_bounds = timed
    if said.scope is not None:
        spec = read_scope(cx, said.scope, spec)
        if spec is None:
            return None
    probability = _probability(cx, said)
    if probability is None:
        return None
    bound, where = probability
    quantifier = _quantifier(said)
    # the probability after the pattern: per trigger (a response), per entry to the mode (any pattern in a mode scope)
    per_entry = spec.scope in ENTRY_SCOPES and spec.pattern not in TRIGGER_PATTERNS
    per_trigger = (spec.pattern in TRIGGER_PATTERNS or per_entry) and where == "tail" and bound is not None
    if not per_trigger and not nested_bounds_fit(cx, spec, window_bounds, span):
        return None
    if spec.scope != "globally" and spec.pattern in ("steady_state", "transient"):
        # 'in the long run' and 'at step k' / 'initially' are about the whole run: a scope would be dropped
        return _scope_refused(cx, spec, said.scope)
    if cx.setting.is_chain and not said.asked:  # a chain has no policies: explain says "not applicable"
        quantifier = Quantifier.NONE
    try:
        if spec.pattern == "steady_state":
            return _steady_state(cx, spec, said, bound, quantifier)
        if per_trigger:
            return _per_trigger(cx, spec, bound, quantifier, per_entry, step_bounds, span)
        path = path_formula(spec)
    except UnsupportedError as exc:
        cx.diag.error(f"not supported: {exc}", span, code="E0506")
        return None
    return _over_the_run(cx, spec, said, path, bound, quantifier, step_bounds, span)


def _one_of_each(cx: Context, span: Span, said: Phrasing) -> bool:
    """At most one probability bound, one phrase naming the policies and one duration."""
    probabilities = said.of(ProbabilityPhrase)
    policies = said.of(PolicyPhrase)
    durations = said.of(Duration)
    if len(probabilities) + (said.forced_bound is not None) > 1:
        cx.diag.error("this requirement gives two probability bounds", span, code="E0503")
        return False
    if len(policies) > 1:
        cx.diag.error("this requirement names the policies twice", policies[1].span, code="E0503")
        return False
    if len(durations) > 1:
        cx.diag.error("this requirement gives two durations", durations[1].span, code="E0503")
        return False
    return True


def _with_duration(cx: Context, spec: PatternSpec, core: Core | None, said: Phrasing) -> PatternSpec | None:
    """The pattern with the duration the sentence gives; a reply said to remain true needs one."""
    durations = said.of(Duration)
    if durations:
        return duration(cx, spec, durations[0])
    if core is not None and core.remains:
        cx.diag.error("say for how long the reply remains true", core.span, hint="say 'Whenever P, S shall remain "
                      "true for 30 steps' (S in the 30 states from each P), or 'S shall eventually hold' for a reply "
                      "that comes", code="E0506")
        return None
    return spec


def _with_time_bounds(cx: Context, spec: PatternSpec, core: Core | None, said: Phrasing
                      ) -> tuple[PatternSpec, list[StepBound], list[StepBound]] | None:
    """The pattern with its time bounds, and the phrases that gave them (the window's, the pattern's own; when the
    pattern has none of its own, the window's stand for them in later messages). A leading time phrase nests with
    the pattern's own bound on a response (a window on its triggers); on a duration the one time bound is where its
    stretch starts."""
    step_bounds = said.of(StepBound)
    if core is not None and core.steps is not None:
        step_bounds.append(core.steps)
    step_bounds.sort(key=lambda t: position(t.span))
    window_bounds: list[StepBound] = []
    if spec.pattern in DURATIONS:
        window_bounds, step_bounds = step_bounds, []
    elif spec.pattern in WINDOWED:
        window_bounds = [b for b in step_bounds if any(b is lead for lead in said.leads)]
        step_bounds = [b for b in step_bounds if not any(b is lead for lead in said.leads)]
    for bounds in (window_bounds, step_bounds):
        if len(bounds) > 1:
            cx.diag.error("this requirement gives two time bounds", bounds[1].span, code="E0503",
                          hint="two time bounds nest when the first is a window on a response's triggers: 'Within 20 "
                          "steps, whenever X holds, Y shall hold within 3 steps'")
            return None
    if window_bounds:
        window = cx.steps(window_bounds[0])
        if window is None:
            return None
        if window.reward is not None:
            cx.diag.error("a window on where a response's triggers may start is a number of steps",
                          window_bounds[0].span, code="E0506")
            return None
        spec = replace(spec, window=window)
    if step_bounds:
        steps = cx.steps(step_bounds[0])
        if steps is None:
            return None
        if spec.pattern == "transient":
            cx.diag.error("'at step k' already says when; drop the other time bound", step_bounds[0].span,
                          code="E0503")
            return None
        if spec.pattern == "steady_state":
            cx.diag.error("'in the long run' is about the run's limit, so it takes no time bound", step_bounds[0].span,
                          hint="for a bounded horizon, say 'P shall always hold during the first k steps' or ask "
                          "the expected value at step k", code="E0503")
            return None
        spec = replace(spec, steps=steps)
    return spec, window_bounds, step_bounds or window_bounds


def _probability(cx: Context, said: Phrasing) -> tuple[Bound | None, str] | None:
    """The probability bound (None: none given) and where it is said: "lead" (before the pattern, or given
    elsewhere in the sentence) or "tail" (after it: per trigger on a response); None after an error."""
    leading = [p for p in said.leads if isinstance(p, ProbabilityPhrase)]
    trailing = [p for p in said.tails if isinstance(p, ProbabilityPhrase)]
    if leading:
        bound = cx.probability(leading[0])
        return None if bound is None else (bound, "lead")
    if trailing:
        bound = cx.probability(trailing[0])
        return None if bound is None else (bound, "tail")
    return said.forced_bound, "lead"


def _quantifier(said: Phrasing) -> str:
    """Which policies the requirement is about: "exists", "forall", or "query" for a question."""
    if said.asked:
        return Quantifier.QUERY
    if said.quantifier is not None:
        return said.quantifier
    policies = said.of(PolicyPhrase)
    return Quantifier.FORALL if policies and policies[0].every else Quantifier.EXISTS


def _steady_state(cx: Context, spec: PatternSpec, said: Phrasing, bound: Bound | None,
                  quantifier: str) -> Translation:
    """'In the long run, P shall hold with probability at least p': the long-run fraction of time in P."""
    reading = Reading(spec.pattern, spec.scope, Probability.RUN, quantifier)
    if said.asked:
        return cx.translation(RequirementKind.QUESTION, LongRun(spec.p, said.direction), None, reading)
    bound = bound or Bound(">=", Fraction(1))
    return cx.translation(RequirementKind.PATTERN, LongRun(spec.p, cx.outer_direction(quantifier, bound)), bound,
                          reading)


def _per_trigger(cx: Context, spec: PatternSpec, bound: Bound, quantifier: str, per_entry: bool,
                 step_bounds: list[StepBound], span: Span) -> Translation | None:
    """The probability read for every trigger (a response), or every entry to a mode: Storm's nested P."""
    formula = trigger_formula(spec, bound, cx.outer_direction(quantifier, Bound(">=", 1)))
    if not unrolled(cx, formula, step_bounds, span):
        return None
    reading = Reading(pattern_name(spec), spec.scope, Probability.TRIGGER, quantifier)
    if per_entry:
        occurrence = ("every entry to the mode (from the first state of each stretch of it)"
                      if spec.scope == "in_mode" else "the mode's first exit (from the first state after it)")
        inner = "" if cx.setting.is_chain else "; the inner probability holds under every policy from there on"
        note = f"the probability is read for {occurrence}, as probabilistic FRET reads a mode scope{inner}"
    else:
        inner = "" if cx.setting.is_chain else "; the inner probability holds under every policy from the trigger on"
        note = f"the probability is read for every trigger occurrence{inner} (Storm's nested P)"
    t = cx.translation(RequirementKind.PATTERN, formula, Bound(">=", Fraction(1)), reading, [note])
    lint(cx, spec, bound, span)
    return t


def _over_the_run(cx: Context, spec: PatternSpec, said: Phrasing, path: Formula, bound: Bound | None,
                  quantifier: str, step_bounds: list[StepBound], span: Span) -> Translation | None:
    """The probability read over the whole run: P over the pattern's path formula (a question: its value)."""
    if not unrolled(cx, path, step_bounds, span):
        return None
    if bound is None and not said.asked:
        bound = Bound(">=", Fraction(1))
    reading = Reading(pattern_name(spec), spec.scope, Probability.RUN, quantifier)
    if said.asked:
        return cx.translation(RequirementKind.QUESTION, Prob(path, said.direction), None, reading)
    formula = Prob(path, cx.outer_direction(quantifier, bound))
    lint(cx, spec, bound, span)
    return cx.translation(RequirementKind.PATTERN, formula, bound, reading)


def _scope_refused(cx: Context, spec: PatternSpec, scope: Scope) -> None:
    """A long-run or one-step pattern under a scope: E0506 at the scope, with the nearest form."""
    said = {"in_mode": "in mode M", "after_mode": "after mode M", "before": "before R", "after": "after Q",
            "between": "between Q and R", "after_until": "after Q until R"}[spec.scope]
    if spec.pattern == "steady_state":
        what = "'in the long run' is about the limit of the whole run, so it takes no scope"
        nearest = ("'In the long run, M and P shall hold with probability at least p' (the long-run fraction of "
                   "time in which both hold), or 'In mode M, P shall always hold'")
    else:
        what = "'at step k' and 'initially' are about one step of the whole run, so they take no scope"
        nearest = ("'In mode M, P shall hold between k and k steps' (at step k of every stretch of M)"
                   if spec.scope in ("in_mode", "after_mode") else
                   f"'{said[0].upper() + said[1:]}, P shall eventually hold between k and k steps' (k steps after "
                   "the scope opens), or the sentence without its scope")
    cx.diag.error(f"not supported: {what} ('{said}' would be dropped)", scope.span,
                  hint=f"the nearest supported form is {nearest}", code="E0506")
    return None


# a window and a response bound (a minimum duration's k - 1), both bounded, read over the whole run: Storm's LTL
# automaton for G<=w (P -> F<=r S) grows with both (measured on the die: w, r = 50, 8 or 8, 50 take 0.3 s; 20, 20
# take 43 s; 100, 10 take 42 s; 1000, 5 over a minute; a duration of 21 steps in a window of 50 over 100 s)
NESTED_SMALLER, NESTED_LARGER = 8, 50


def nested_bounds_fit(cx: Context, spec: PatternSpec, window_bounds: list[StepBound], span: Span) -> bool:
    lasting = spec.pattern in ("min_duration", "response_invariance")
    w, r = spec.window.high, spec.count - 1 if lasting else spec.steps.high
    if w is None or r is None or spec.pattern not in (*TRIGGER_PATTERNS, "min_duration"):
        return True
    if min(w, r) <= NESTED_SMALLER and max(w, r) <= NESTED_LARGER:
        return True
    cx.diag.error(f"a window on the triggers and a bound on each response, read over the whole run, are checked by "
                  f"Storm as one automaton that grows with both: here the smaller is at most {NESTED_SMALLER} steps "
                  f"and the larger at most {NESTED_LARGER}", window_bounds[0].span if window_bounds else span,
                  hint="put the probability after the response to read it per trigger (no such limit), or shorten "
                  "one of the bounds", code="E0511")
    return False


def pattern_name(spec: PatternSpec) -> str:
    """How `explain` and results.json name the pattern read."""
    name = {"min_duration": "minimum duration", "consecutive": "consecutive duration",
            "response_invariance": "response invariance"}.get(spec.pattern, spec.pattern)
    if spec.event:
        name += " (triggered by a change)"
    if not spec.window.trivial:
        name += " (in a time window)"
    return name


def duration(cx: Context, spec: PatternSpec, t: Duration) -> PatternSpec | None:
    """'X shall hold for at least k steps' (every stretch of X lasts at least k states: FRET's and Konrad and Cheng's
    minimum duration) and 'X shall [eventually] hold for k consecutive steps' (a stretch of k X-states); after a
    response, 'Whenever P, S shall hold (remain true) for [at least] k steps': the reply S holds in the k states from
    the trigger on (the PSP catalogue's response invariance, bounded)."""
    if spec.pattern == "response" and spec.steps.trivial and spec.steps.reward is None:
        count = _duration_count(cx, t)
        if count is None:
            return None
        if cx.setting.continuous_time:
            cx.diag.error("a reply that lasts k steps counts the model's jumps, which on a continuous-time model are "
                          "not time", t.span, hint="say 'Whenever P, not S shall hold within t with probability at "
                          "most 1 - p' (per trigger) for a time", code="E0506")
            return None
        return replace(spec, pattern="response_invariance", count=count)
    if spec.pattern != "existence" or spec.steps.reward is not None:
        cx.diag.error("a duration ('for at least k steps', 'for k consecutive steps') is said of a condition: 'X "
                      "shall hold for at least 3 steps', or of a response's reply: 'Whenever P, S shall hold for 3 "
                      "steps'", t.span, hint="say 'X shall hold for at least k steps' (every stretch of X lasts k "
                      "steps), 'X shall eventually hold for k consecutive steps' (a stretch of k steps) or 'Whenever "
                      "P, S shall hold for k steps' (S in the k states from each P)", code="E0506")
        return None
    if t.kind in ("at_least_consecutive", "for"):
        said = "for at least k consecutive steps" if t.kind != "for" else "for k steps"
        cx.diag.error(f"'{said}' has two readings: every stretch of the condition lasts k steps, or there is a "
                      "stretch of k steps", t.span, hint="say 'X shall hold for at least k steps' (every stretch of X "
                      "lasts at least k steps: the minimum duration) or 'X shall eventually hold for k consecutive "
                      "steps' (a stretch of k steps)", code="E0506")
        return None
    count = _duration_count(cx, t)
    if count is None:
        return None
    return PatternSpec("min_duration" if t.kind == "at_least" else "consecutive", p=spec.p, count=count)


def _duration_count(cx: Context, t: Duration) -> int | None:
    """A duration's number of steps: a whole number or an integer constant of the model, from 1 to
    numeric.MAX_UNROLLED_STEPS (it is written for Storm as a bounded always)."""
    count = t.count
    if t.amount is not None:  # "for at least K steps": a whole-number constant of the model
        value = cx.amount(t.amount, timed=False)
        if value is None:
            return None
        count = int(value)
    if count < 1:
        cx.diag.error("a duration is at least 1 step", t.count_span, code="E0504")
        return None
    if count > MAX_UNROLLED_STEPS:
        cx.diag.error(f"a duration is written for Storm as a bounded always, so it is at most {MAX_UNROLLED_STEPS} "
                      "steps here", t.count_span, code="E0511")
        return None
    return count


def unrolled(cx: Context, f: Formula, step_bounds: list[StepBound], span: Span) -> bool:
    """Whether the lower step bounds Storm is given as nested next-steps are within numeric.MAX_UNROLLED_STEPS,
    reporting the step bound when not."""
    if unrolled_steps(f) <= MAX_UNROLLED_STEPS:
        return True
    cx.diag.error(f"a lower step bound is written for Storm as that many nested next-steps, so it is at most "
                  f"{MAX_UNROLLED_STEPS} here", step_bounds[0].span if step_bounds else span,
                  hint="'within k steps' has no such limit", code="E0511")
    return False


def lint(cx: Context, spec: PatternSpec, bound: Bound | None, span: Span) -> None:
    if bound is None:
        return
    if spec.pattern in ("absence", "universality") and not bound.is_lower and bound.value < 1:
        if spec.pattern == "absence":
            message = ("this bounds from above the probability that the condition never holds; to bound how "
                       "likely it is to happen, write '... shall eventually hold with probability at most "
                       f"{decimal_text(bound.value)}'")
        else:
            message = "this bounds from above the probability that the condition always holds, which is unusual"
        cx.diag.warning(message, span, code="W0503")


def read_scope(cx: Context, t: Scope, spec: PatternSpec) -> PatternSpec | None:
    kind = t.kind
    if kind == "globally":
        return spec
    roles = ("q", "r") if kind in ("between", "after_until") else (("r",) if kind == "before" else ("q",))
    conds = [cx.atom(c, role) for c, role in zip(t.conds, roles)]
    if any(c is None for c in conds):
        return None
    if kind == "before":
        return replace(spec, scope="before", r=conds[0])
    if kind == "after":
        return replace(spec, scope="after", q=conds[0])
    if kind in ("in_mode", "after_mode"):
        return replace(spec, scope=kind, q=conds[0])
    q, r = conds
    defined = dict(cx.labels)
    same = defined.get(_label(q)) is not None and defined.get(_label(q)) == defined.get(_label(r))
    if same or q == r:
        cx.diag.error("the scope opens and closes on the same condition, so it is always empty", t.span,
                      code="E0505")
        return None
    return replace(spec, scope=kind, q=q, r=r)


def read_core(cx: Context, t: Core) -> PatternSpec | None:
    kind, conds = t.kind, t.conds
    if kind in ("existence", "absence", "universality", "steady_state", "recurrence"):
        p = cx.atom(conds[0], "p")
        return None if p is None else PatternSpec(kind, p=p)
    if kind == "bounded_existence":
        if t.count.value > MAX_OCCURRENCES:
            cx.diag.error(f"'at most k times' is written for Storm as a chain of 2k + 1 until-operators, so k is at "
                          f"most {MAX_OCCURRENCES}", t.count.span, code="E0511")
            return None
        p = cx.atom(conds[0], "p")
        return None if p is None else PatternSpec(kind, p=p, count=t.count.value)
    if kind == "until":
        p, s = cx.atom(conds[0], "p"), cx.atom(conds[1], "s")
        return None if p is None or s is None else PatternSpec("until", p=p, s=s)
    if kind == "precedence":  # "S shall precede P"
        s, p = cx.atom(conds[0], "s"), cx.atom(conds[1], "p")
        return None if p is None or s is None else PatternSpec("precedence", p=p, s=s)
    if kind == "precedence_if":  # "if P then S shall have held before"
        p, s = cx.atom(conds[0], "p"), cx.atom(conds[1], "s")
        return None if p is None or s is None else PatternSpec("precedence", p=p, s=s)
    if kind in ("response", "followed_by", "event_response"):
        p, s = cx.atom(conds[0], "p"), cx.atom(conds[1], "s")
        z = cx.atom(t.constraint, "z") if t.constraint is not None else None
        if p is None or s is None or (t.constraint is not None and z is None):
            return None
        return PatternSpec("constrained_response" if z is not None else "response", p=p, s=s, z=z,
                           event=kind == "event_response")
    if kind in ("transient", "transient_after"):
        step, said = t.step, None
        if t.step_name is not None:  # "at step K", a constant of the model; a decimal is refused there too
            value = cx.amount(t.step_name, timed=False)
            if value is None:
                return None
            step = int(value)
            said = f"{t.step_name.text} (= {step}) step{'s' if step != 1 else ''}" if t.step_name.name else None
        if step > MAX_STEPS:
            cx.step_limit(t.step_span or t.span)
            return None
        p = cx.atom(conds[0], "p")
        return None if p is None else PatternSpec("transient", p=p, steps=Steps(step, step, low_text=said,
                                                                                  high_text=said))
    if kind == "initially":  # the initial-state condition: P holds at step 0 (in every initial state)
        p = cx.atom(conds[0], "p")
        return None if p is None else PatternSpec("transient", p=p, steps=Steps(0, 0))
    raise ValueError(kind)


def _label(f) -> str | None:
    return f.label if isinstance(f, Atom) else None
