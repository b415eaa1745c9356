"""Formulas read back in English: a faithful, if plain, reading of what Storm will check."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from amarlc.ir.expr import prism
from amarlc.ir.formula import (
    TRUE,
    And,
    Atom,
    Bound,
    Const,
    Expression,
    Formula,
    Given,
    Globally,
    Implies,
    LongRun,
    Multi,
    Next,
    Not,
    Or,
    Prob,
    Reward,
    RewardUntil,
    Steps,
    Until,
    WeakUntil,
    conj,
    disj,
    is_temporal,
    neg,
    quantity,
)
from amarlc.numeric import decimal_text


def _num(q) -> str:
    from fractions import Fraction

    return decimal_text(Fraction(q))


@dataclass(frozen=True)
class Vocabulary:
    """How to say an atom in words (labels of amarlc's models carry their conditions' English)."""

    atom: Callable[[str], str]
    structure: Callable[[str], str] = lambda name: f'"{name}"'
    negated_atom: Callable[[str], str | None] = lambda name: None
    chain: bool = False  # a DTMC or CTMC: no policies to speak of
    time_unit: str | None = None  # a continuous-time model: how its time is said ("time units", "seconds")


def _bound_words(b: Bound) -> str:
    return {">=": "at least", ">": "greater than", "<=": "at most", "<": "less than"}[b.op] + f" {_num(b.value)}"


def english(f: Formula, words: Vocabulary) -> str:
    """A faithful, if plain, English reading of a formula."""
    return _e(f, words)


def _steps_words(s: Steps) -> str:
    if s.trivial:
        return ""
    if s.low and s.high is not None and s.low == s.high:
        return f"after exactly {s.say_high()}"
    if s.low and s.high is not None:
        if s.low_text is None and s.high_text is None:
            return f"between {s.say_low().removesuffix(' ' + s.unit)} and {s.say_high()} from then"
        return f"between {s.say_low()} and {s.say_high()} from then"
    if s.high == 0:
        return "initially"
    if s.high is not None:
        return f"within {s.say_high()}"
    return f"after at least {s.say_low()}"


def _implication(f: Formula):
    """(a, b) when f reads as 'if a then b' (that is, !a | b)."""
    if isinstance(f, Implies):
        return f.left, f.right
    if isinstance(f, Or):
        negs = [a for a in f.args if isinstance(a, Not)]
        rest = [a for a in f.args if not isinstance(a, Not)]
        if len(negs) == 1 and rest:
            return negs[0].arg, disj(*rest)
    return None


def _before(f: Formula):
    """(p, r) when f is !r U (p & !r): p happens before r (also m U (p & m), the stretch of a mode: r is !m)."""
    if isinstance(f, Until) and f.left != TRUE and not isinstance(f.left, (And, Or)) and isinstance(f.right, And):
        r = neg(f.left)
        rest = [a for a in f.right.args if a != f.left]
        if len(rest) < len(f.right.args):
            return conj(*rest), r
    return None


def _count_blocks(f: Formula):
    """k and p when f is Dwyer's 'p holds in at most k stretches' chain."""
    k = 0
    p = None
    while isinstance(f, WeakUntil) and isinstance(f.left, Not) and isinstance(f.right, WeakUntil):
        if p is None:
            p = f.left.arg
        if f.left.arg != p or f.right.left != p:
            return None
        k += 1
        f = f.right.right
    if p is not None and isinstance(f, Globally) and f.arg == neg(p):
        return k, p
    return None


# --- events, mode scopes, windows on triggers, durations (amarlc.front.patterns builds these shapes) -----------


def _comps(f: Formula) -> tuple[Formula, ...]:
    return f.args if isinstance(f, And) else (f,)


def _without(f: Formula, drop: Formula) -> list[Formula] | None:
    """f's conjuncts less drop's (None unless every one of drop's is there)."""
    items, gone = list(_comps(f)), _comps(drop) if drop != TRUE else ()
    if any(g not in items for g in gone):
        return None
    return [x for x in items if x not in gone]


def _edge(f: Formula):
    """(p, obligation, end, steps) when f is !(L U^I (!p & L & X (p & L & !obligation))), L = true or !end: no
    position where p becomes true (seen one step early) misses the obligation before end."""
    if not (isinstance(f, Not) and isinstance(f.arg, Until)):
        return None
    u = f.arg
    rest = _without(u.right, u.left)
    if rest is None or len(rest) != 2:
        return None
    nexts = [x for x in rest if isinstance(x, Next)]
    nots = [x for x in rest if isinstance(x, Not)]
    if len(nexts) != 1 or len(nots) != 1 or nots[0] is nexts[0]:
        return None
    p = nots[0].arg
    inside = _without(nexts[0].arg, u.left)
    inside = None if inside is None else _without(conj(*inside), p)
    if not inside or len(inside) != 1:
        return None
    return p, neg(inside[0]), None if u.left == TRUE else neg(u.left), u.steps


def _window_words(low: int | None, high: int | None) -> str:
    if not low and high is None:
        return ""
    if not low:
        return f" in the first {quantity(high, 'steps')}"
    if high is None:
        return f" from step {low} on"
    return f" between steps {low} and {high}"


# the modes whose stretch is being read (innermost last): a segment that ends at !m is "the stretch"
_STRETCHES: list[Formula] = []


def _in_stretch(end: Formula | None) -> bool:
    return end is not None and bool(_STRETCHES) and end == neg(_STRETCHES[-1])


def _end_words(end: Formula | None, w: Vocabulary) -> str:
    if end is None:
        return ""
    if _in_stretch(end):
        return " in the stretch"
    if isinstance(end, Not):  # a mode's stretch: end is "M no longer holds"
        return f" while {_e(end.arg, w)}"
    return f" before {_e(end, w)}"


def _seg(f: Formula, end: Formula | None, w: Vocabulary) -> str:
    """f read inside a segment that ends at `end` (a mode's stretch, patterns._segment_body's shapes with the
    segment's end in every operand): said with the stretch rather than as formulas over `!end`."""
    if not _in_stretch(end):
        return _e(f, w)
    inside = neg(end)
    where = " in the stretch"
    if isinstance(f, Prob) and f.bound is not None and f.direction is None:
        return f"{bound_phrase(f.bound)}{_policy_words(f, w)} from then on, {_seg(f.path, end, w)}"
    if isinstance(f, Until) and f.left == inside:  # existence: m U^I (P & m)
        rest = _without(f.right, inside)
        if rest:
            when = _steps_words(f.steps)
            return f"{_e(conj(*rest), w)} at some point{' ' + when if when else ''}{where}"
    if isinstance(f, Until) and f.left != inside:  # until: (P & m) U^I (S & m)
        left, right = _without(f.left, inside), _without(f.right, inside)
        if left and right:
            when = _steps_words(f.steps)
            return (f"{_clause(conj(*left), w)} until {_e(conj(*right), w)}, which must happen"
                    f"{' ' + when if when else ''}{where}")
    if isinstance(f, Not) and isinstance(f.arg, Until) and f.arg.left == inside:
        rest = _without(f.arg.right, inside)
        if rest:
            steps = f.arg.steps
            missed = [x for x in rest if isinstance(x, Not) and (is_temporal(x.arg) or isinstance(x.arg, Prob))]
            if len(missed) == 1 and len(rest) > 1:  # every trigger (at an offset in the window) meets its obligation
                trigger = conj(*[x for x in rest if x is not missed[0]])
                return (f"every time {_e(trigger, w)}{_window_words(steps.low, steps.high)}{where}, "
                        f"{_seg(missed[0].arg, end, w)}")
            span = (f" in the first {steps.say_high()} of the stretch" if steps.high is not None and not steps.low
                    else (f" {_steps_words(steps)}{where}" if not steps.trivial else where))
            if len(rest) == 1 and isinstance(rest[0], Not):
                return f"{_e(rest[0].arg, w)} at every point{span}"
            return f"{_e(conj(*rest), w)} at no point{span}"
    if isinstance(f, WeakUntil) and isinstance(f.left, Not) and isinstance(f.right, Or) and end in f.right.args:
        first = disj(*[x for x in f.right.args if x != end])  # precedence: !P W (S | !m)
        return f"{_e(f.left.arg, w)} at no point{where} before the first point where {_e(first, w)}"
    return _e(f, w)


def _lasting(f: Formula):
    """(k, p, end) when f says p holds in the k states from here (this one included), or until `end`: G<=k-1 p, or
    !(!end U<=k-1 (!p & !end)) (a response invariance's reply, patterns._stays)."""
    if isinstance(f, Globally) and not f.steps.low and f.steps.high is not None:
        return f.steps.high + 1, f.arg, None
    if isinstance(f, Not) and isinstance(f.arg, Until) and f.arg.left != TRUE and not f.arg.steps.low \
            and f.arg.steps.high is not None:
        rest = _without(f.arg.right, f.arg.left)
        if rest is not None and len(rest) == 1 and isinstance(rest[0], Not):
            return f.arg.steps.high + 1, rest[0].arg, neg(f.arg.left)
    return None


def _reply(f: Formula, w: Vocabulary) -> str:
    """A reply to a trigger: a lasting one said as the states it lasts (the trigger's included), others as they are."""
    lasting = _lasting(f)
    if lasting is None:
        return _e(f, w)
    k, p, end = lasting
    until = "" if end is None else f" (or until {_e(end, w)})"
    return f"{_e(p, w)} in each of the {k} state{'s' if k != 1 else ''} from then on (this one included){until}"


def _policy_words(f: Prob, w: Vocabulary) -> str:
    return "" if w.chain else f" under {_policies(f)} policy"


def _stays(obligation: Formula, p: Formula):
    """k when the obligation is 'p holds in the next k states' (G<=k-1 p, or !(!end U<=k-1 (!p & !end)))."""
    if isinstance(obligation, Globally) and obligation.arg == p and not obligation.steps.low and \
            obligation.steps.high is not None:
        return obligation.steps.high + 1
    if isinstance(obligation, Not) and isinstance(obligation.arg, Until) and obligation.arg.steps.high is not None \
            and not obligation.arg.steps.low and neg(p) in _comps(obligation.arg.right):
        return obligation.arg.steps.high + 1
    return None


def _events(f: Formula, w: Vocabulary) -> str | None:
    """Every trigger that becomes true ... meets its obligation (patterns.every_trigger with event)."""
    parts = list(_comps(f)) if isinstance(f, And) else [f]
    edges = [(i, _edge(x)) for i, x in enumerate(parts)]
    edges = [(i, e) for i, e in edges if e is not None]
    if len(edges) != 1 or len(parts) > 2:
        return None
    i, (p, obligation, end, steps) = edges[0]
    first = parts[1 - i] if len(parts) == 2 else None
    if first is not None and not (isinstance(first, Implies) and first.right == obligation and
                                  first.left in (p, conj(p, neg(end)) if end is not None else p)):
        return None
    high = None if steps.high is None else steps.high + 1
    low = 0 if first is not None else (steps.low or 0) + 1
    start = " (holding at the start counts)" if first is not None else ""
    k = _stays(obligation, p)
    if k is not None:
        what = f"it goes on holding in at least {k} consecutive states" + (
            "" if end is None else " (or until the stretch ends)" if _in_stretch(end) else
            " (or until the segment ends)")
    else:
        what = _seg(obligation, end, w)
    return f"every time it becomes true that {_e(p, w)}{start}{_window_words(low, high)}{_end_words(end, w)}, {what}"


def _modes(f: Formula, w: Vocabulary) -> str | None:
    """FRET's mode scopes: (m -> b) & G((!m & X m) -> X b), and !(m & X !m) W (m & X (!m & b))."""
    if isinstance(f, And) and len(f.args) == 2 and isinstance(f.args[0], Implies) and \
            isinstance(f.args[1], Globally) and f.args[1].steps.trivial and isinstance(f.args[1].arg, Implies):
        m, body = f.args[0].left, f.args[0].right
        g = f.args[1].arg
        if g.left == conj(neg(m), Next(m)) and g.right == Next(body):
            _STRETCHES.append(m)
            try:
                text = _seg(body, neg(m), w)
            finally:
                _STRETCHES.pop()
            return (f"in every stretch of steps where {_e(m, w)} (from the step it starts to the last one before it "
                    f"stops), {text}")
    if isinstance(f, WeakUntil) and isinstance(f.left, Not) and isinstance(f.right, And):
        leaving = f.left.arg
        if isinstance(leaving, And) and len(leaving.args) == 2 and isinstance(leaving.args[1], Next):
            m = leaving.args[0]
            rest = [x for x in f.right.args if x != m]
            if leaving.args[1].arg == neg(m) and len(rest) == 1 and isinstance(rest[0], Next):
                inner = _without(rest[0].arg, neg(m))
                if inner is not None:
                    return (f"from the first state after the first stretch where {_e(m, w)}, {_e(conj(*inner), w)} "
                            "(nothing is required if no such stretch ends)")
    return None


def _runs(f: Formula, w: Vocabulary) -> str | None:
    """Eventually, a stretch of k consecutive states where p holds: F^I (G<=k-1 p), or !end U^I (G<=k-1 (p & !end))."""
    if not (isinstance(f, Until) and isinstance(f.right, Globally) and not f.right.steps.low and
            f.right.steps.high is not None):
        return None
    k = f.right.steps.high + 1
    if f.left == TRUE:
        p, end = f.right.arg, None
    else:
        rest = _without(f.right.arg, f.left)
        if not rest:
            return None
        p, end = conj(*rest), neg(f.left)
    win = _window_words(f.steps.low, f.steps.high)
    return (f"eventually{_end_words(end, w)}, there are {k} consecutive states in which {_e(p, w)}" +
            (f", the first of them{win}" if win else ""))


def _idiom(f: Formula, w: Vocabulary) -> str | None:
    for special in (_events, _modes, _runs):
        text = special(f, w)
        if text is not None:
            return text
    if isinstance(f, Not) and isinstance(f.arg, Until) and f.arg.left == TRUE:
        when = _steps_words(f.arg.steps)
        inner = f.arg.right
        if isinstance(inner, Not):
            return (f"for the first {f.arg.steps.say_high()}, " if f.arg.steps.high is not None and not f.arg.steps.low
                    else ("always, " if not when else f"{when}, always ")) + _e(inner.arg, w)
        if isinstance(inner, Atom) and w.negated_atom(inner.label) is not None:
            lead = "always" if not when else (f"for the first {f.arg.steps.say_high()}" if f.arg.steps.high is not None
                                              and not f.arg.steps.low else when)
            return f"{lead}, {w.negated_atom(inner.label)}"
        return f"never {'(' + when + ') ' if when else ''}{_e(inner, w)}"
    if isinstance(f, Not) and _before(f.arg) is not None:
        p, r = _before(f.arg)
        when = _steps_words(f.arg.steps)
        if isinstance(p, Not):
            return f"{_e(p.arg, w)}{' ' + when if when else ''} until {_e(r, w)}, or forever if that never happens"
        return (f"{_e(p, w)} at no point{' ' + when if when else ''} before {_e(r, w)} "
                "(nor ever, if that never happens)")
    if _before(f) is not None:
        p, r = _before(f)
        when = _steps_words(f.steps)
        return f"{_e(p, w)} at some point{' ' + when if when else ''} before {_e(r, w)} (which need not happen)"
    blocks = _count_blocks(f)
    if blocks is not None:
        k, p = blocks
        return f"{_e(p, w)} holds in at most {k} separate stretch{'es' if k != 1 else ''} of steps"
    if isinstance(f, WeakUntil) and isinstance(f.left, Not) and isinstance(f.right, And) and f.left.arg in f.right.args:
        q = f.left.arg
        body = conj(*[a for a in f.right.args if a != q])
        return f"from the first time {_e(q, w)} on, {_e(body, w)} (nothing is required if that never happens)"
    if isinstance(f, WeakUntil) and isinstance(f.left, Not):
        return f"{_e(f.left.arg, w)} at no point before {_e(f.right, w)} (and never, if that never happens)"
    if isinstance(f, Globally) and f.steps.trivial and _implication(f.arg) is not None:
        a, b = _implication(f.arg)
        if isinstance(a, And):
            opens = [x for x in a.args if not is_temporal(x) and not isinstance(x, Not)]
            closes = [x.arg for x in a.args if isinstance(x, Not) and not is_temporal(x.arg)]
            eventually = [x for x in a.args if isinstance(x, Until) and x.left == TRUE]
            if len(opens) == 1 and len(closes) == 1:
                q, r = opens[0], closes[0]
                if eventually:
                    return (f"in every stretch that starts when {_e(q, w)} and ends when {_e(r, w)} (stretches that "
                            f"never end are free), {_e(b, w)}")
                return (f"in every stretch that starts when {_e(q, w)} and runs until {_e(r, w)} (or to the end, "
                        f"if that never happens), {_e(b, w)}")
        return f"every time {_e(a, w)}, {_reply(b, w)}"
    return None


def _clause(f: Formula, w: Vocabulary) -> str:
    """The left side of an until as a clause: atoms and expressions already say "holds" (or "is at")."""
    if isinstance(f, Const):
        return "true holds" if f.value else "false holds"
    return _e(f, w)


def _e(f: Formula, w: Vocabulary) -> str:
    special = _idiom(f, w)
    if special is not None:
        return special
    if isinstance(f, Atom):
        return w.atom(f.label)
    if isinstance(f, Expression):
        return f"{{{prism(f.expr)}}} holds"
    if isinstance(f, Const):
        return "true" if f.value else "false"
    if isinstance(f, Not):
        if isinstance(f.arg, (Atom, Expression)):
            return f"not {_e(f.arg, w)}"
        return f"not ({_e(f.arg, w)})"
    if isinstance(f, And):
        return " and ".join(_paren(a, w) for a in f.args)
    if isinstance(f, (Or, Implies)):
        imp = _implication(f)
        if imp is not None:
            return f"if {_paren(imp[0], w)} then {_paren(imp[1], w)}"
        return " or ".join(_paren(a, w) for a in f.args)
    if isinstance(f, Next):
        return f"{'at the next jump' if w.time_unit else 'in the next step'}, {_e(f.arg, w)}"
    if isinstance(f, Until):
        when = _steps_words(f.steps)
        if f.left == TRUE:
            return f"{when + ', ' if when else 'eventually '}{_e(f.right, w)}"
        return f"{_clause(f.left, w)} until {_e(f.right, w)}{' ' + when if when else ''}, which must happen"
    if isinstance(f, WeakUntil):
        return f"{_clause(f.left, w)} until {_e(f.right, w)}, or forever if that never happens"
    if isinstance(f, Globally):
        if f.steps.trivial and isinstance(f.arg, Until) and f.arg.left == TRUE and f.arg.steps.trivial:
            return f"{_e(f.arg.right, w)} infinitely often (at infinitely many steps)"  # G F p
        if f.steps.trivial:
            return f"always, {_e(f.arg, w)}"
        return f"for the first {f.steps.say_high()}, {_e(f.arg, w)}"
    if isinstance(f, RewardUntil):
        limit = f.limit_text or _num(f.limit)
        before = (f"after the {w.structure(f.structure)} accumulated reaches {limit}" if f.lower else
                  f"before the {w.structure(f.structure)} accumulated exceeds {limit}")
        if f.left == TRUE:
            return f"eventually, {before}, {_e(f.right, w)}"
        return f"{_clause(f.left, w)} until {_e(f.right, w)}, which must happen {before}"
    if isinstance(f, Given):
        return f"{_e(f.path, w)}, given that {_e(f.condition, w)}"
    if isinstance(f, Prob):
        if f.bound is not None:
            return f"{bound_phrase(f.bound)}{_policy_words(f, w)} from then on, {_reply(f.path, w)}"
        if f.direction is None:
            return f"the probability that {_e(f.path, w)}"
        extremum = "maximum" if f.direction == "max" else "minimum"
        return f"the {extremum} probability, over all policies, that {_e(f.path, w)}"
    if isinstance(f, Reward):
        name = w.structure(f.structure)
        unit = w.time_unit or "steps"
        what = {
            "reach": lambda: f"the expected {name} accumulated until {_e(f.target, w)}",
            "cumulative": lambda: (f"the expected {name} per {f.per[0]} over the first {quantity(f.steps, unit)} (the "
                                   f"expected {name} accumulated, divided by {_num(f.per[1])})" if f.per else
                                   f"the expected {name} accumulated in the first {quantity(f.steps, unit)}"),
            # continuous time: the expected reward rate at an instant (CSL's I=t), not after t jumps
            "instant": lambda: (f"the expected {name} at time {quantity(f.steps, unit)}" if w.time_unit else
                                f"the expected {name} at step {f.steps}"),
            "total": lambda: f"the expected total {name}",
            "lra": lambda: f"the long-run average {name} per {unit.removesuffix('s')}",
            "time": lambda: f"the expected number of steps until {_e(f.target, w)}",
        }[f.kind]()
        if f.bound is not None:
            return f"{'' if w.chain else f'under {_policies(f)} policy, '}{what} is {_bound_words(f.bound)}"
        if f.direction is None or w.chain:  # a chain has one value (Tmin=? where the model has a constant T)
            return what
        return f"the {'maximum' if f.direction == 'max' else 'minimum'}, over all policies, of {what}"
    if isinstance(f, LongRun):
        what = f"the long-run fraction of time in which {_e(f.arg, w)}"
        if f.bound is not None:
            return f"{'' if w.chain else f'under {_policies(f)} policy, '}{what} is {_bound_words(f.bound)}"
        return f"the {'maximum' if f.direction == 'max' else 'minimum'} of {what}" if f.direction else what
    if isinstance(f, Multi):
        return "the Pareto front of: " + "; ".join(_e(o, w) for o in f.objectives)
    raise TypeError(f)


def _policies(f) -> str:
    """'some' for Storm's Pmax>=p / Pmin<=p (there is a policy), 'every' otherwise (Storm's P>=p on an MDP)."""
    return "some" if f.direction is not None and (f.direction == "max") == f.bound.is_lower else "every"


def bound_phrase(b: Bound) -> str:
    """'with probability at least 0.9', or 'with probability 1' for the sure cases."""
    if b.op == ">=" and b.value == 1:
        return "with probability 1"
    if b.op == "<=" and b.value == 0:
        return "with probability 0"
    return f"with probability {_bound_words(b)}"


def _paren(f: Formula, w: Vocabulary) -> str:
    text = _e(f, w)
    if isinstance(f, (And, Or)) and _implication(f) is None:
        return f"({text})"
    return text


def plural(n: int, one: str, many: str | None = None) -> str:
    """'1 query', '2 queries', '1 vertex', '3 vertices' (`many` defaults to `one` + 's')."""
    return f"{n:,} {one if n == 1 else (many or one + 's')}"
