"""Temporal-logic formulas: PCTL with rewards, and LTL inside P, as Storm reads them.

One tree, two printers: `storm()` writes Storm's property syntax (no `W`, no bounded `G`, no
`=>` in path formulas, every temporal sub-formula parenthesised, all rewritten through
complements), and `english()` reads a formula back in words. The read-back is produced from
this tree, never from the sentence the user wrote, so it shows what will actually be checked.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Callable

from .numeric import decimal_text


class Formula:
    __slots__ = ()


# --- state formulas -------------------------------------------------------------------------


@dataclass(frozen=True)
class Atom(Formula):
    """A label of the model ("done", a requirement's label, a label of a user's model)."""

    label: str


@dataclass(frozen=True)
class Expression(Formula):
    """A Boolean expression over the model's variables, in Storm syntax (checked by Storm)."""

    text: str


@dataclass(frozen=True)
class Const(Formula):
    value: bool


@dataclass(frozen=True)
class Not(Formula):
    arg: Formula


@dataclass(frozen=True)
class And(Formula):
    args: tuple[Formula, ...]


@dataclass(frozen=True)
class Or(Formula):
    args: tuple[Formula, ...]


@dataclass(frozen=True)
class Implies(Formula):
    """Printed as !a | b: Storm accepts no '=>' inside path formulas."""

    left: Formula
    right: Formula


# --- path formulas ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Steps:
    """A step interval [low, high]; None means unbounded on that side."""

    low: int | None = None
    high: int | None = None

    @property
    def trivial(self) -> bool:
        return not self.low and self.high is None


UNBOUNDED = Steps()


@dataclass(frozen=True)
class Next(Formula):
    arg: Formula


@dataclass(frozen=True)
class Until(Formula):
    left: Formula
    right: Formula
    steps: Steps = UNBOUNDED


@dataclass(frozen=True)
class WeakUntil(Formula):
    left: Formula
    right: Formula


@dataclass(frozen=True)
class Globally(Formula):
    arg: Formula
    steps: Steps = UNBOUNDED


TRUE = Const(True)
FALSE = Const(False)


def F(arg: Formula, steps: Steps = UNBOUNDED) -> Formula:
    return Until(TRUE, arg, steps)


def G(arg: Formula, steps: Steps = UNBOUNDED) -> Formula:
    return Globally(arg, steps)


def neg(x: Formula) -> Formula:
    if isinstance(x, Not):
        return x.arg
    if isinstance(x, Const):
        return Const(not x.value)
    return Not(x)


def conj(*xs: Formula) -> Formula:
    items: list[Formula] = []
    for x in xs:
        if x == TRUE:
            continue
        if x == FALSE:
            return FALSE
        items.extend(x.args if isinstance(x, And) else [x])
    items = list(dict.fromkeys(items))
    if not items:
        return TRUE
    return items[0] if len(items) == 1 else And(tuple(items))


def disj(*xs: Formula) -> Formula:
    items: list[Formula] = []
    for x in xs:
        if x == FALSE:
            continue
        if x == TRUE:
            return TRUE
        items.extend(x.args if isinstance(x, Or) else [x])
    items = list(dict.fromkeys(items))
    if not items:
        return FALSE
    return items[0] if len(items) == 1 else Or(tuple(items))


def implies(a: Formula, b: Formula) -> Formula:
    if a == TRUE:
        return b
    if a == FALSE or b == TRUE:
        return TRUE
    return Implies(a, b)


# --- operators --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Bound:
    op: str  # ">=", ">", "<=", "<"
    value: Fraction

    def holds(self, x: float, tolerance: float = 1e-9) -> bool:
        v = float(self.value)
        return {">=": x >= v - tolerance, ">": x > v + tolerance, "<=": x <= v + tolerance,
                "<": x < v - tolerance}[self.op]

    def flipped(self) -> "Bound":
        """The bound on 1 - x that is equivalent to this bound on x."""
        return Bound({">=": "<=", ">": "<", "<=": ">=", "<": ">"}[self.op], 1 - self.value)

    @property
    def is_lower(self) -> bool:
        return self.op in (">=", ">")


@dataclass(frozen=True)
class Prob(Formula):
    """P: with `bound` a state formula (Storm: for every policy); without, a query (direction min/max)."""

    path: Formula
    direction: str | None = None  # "min" | "max" | None (DTMCs)
    bound: Bound | None = None


@dataclass(frozen=True)
class Reward(Formula):
    """R{"structure"}: kind 'reach' (until target), 'cumulative' (first `steps` steps),
    'instant' (at step `steps`), 'total', 'lra' (long-run average)."""

    structure: str
    kind: str
    direction: str | None = None
    bound: Bound | None = None
    target: Formula | None = None
    steps: int | None = None


@dataclass(frozen=True)
class LongRun(Formula):
    """Long-run fraction of time in states satisfying `arg` (Storm: LRA)."""

    arg: Formula
    direction: str | None = None
    bound: Bound | None = None


@dataclass(frozen=True)
class Multi(Formula):
    objectives: tuple[Formula, ...]


# --- normalising for Storm ---------------------------------------------------------------------


def is_temporal(f: Formula) -> bool:
    return isinstance(f, (Next, Until, WeakUntil, Globally)) or (
        isinstance(f, (Not, And, Or, Implies)) and any(is_temporal(a) for a in _children(f)))


def _children(f: Formula):
    if isinstance(f, Not):
        return (f.arg,)
    if isinstance(f, (And, Or)):
        return f.args
    if isinstance(f, Implies):
        return (f.left, f.right)
    return ()


def is_pctl_path(path: Formula) -> bool:
    """One temporal operator over state formulas: what Storm checks without LTL machinery."""
    def state(x):
        return not is_temporal(x)

    if isinstance(path, Next):
        return state(path.arg)
    if isinstance(path, Until):
        return state(path.left) and state(path.right)
    if isinstance(path, Globally):
        return state(path.arg) and path.steps.trivial
    return False


def complement_top(prob: Prob) -> tuple[Prob, bool]:
    """Rewrite P[G^I a] and P[!path] as 1 - P[F^I !a] (Storm has no bounded G); returns (prob, negated)."""
    path = prob.path
    dual = {"min": "max", "max": "min", None: None}[prob.direction]
    if isinstance(path, Globally) and not path.steps.trivial:
        return Prob(F(neg(path.arg), path.steps), dual, prob.bound.flipped() if prob.bound else None), True
    if isinstance(path, Not):
        return Prob(path.arg, dual, prob.bound.flipped() if prob.bound else None), True
    return prob, False


def storm(f: Formula) -> str:
    """Storm property text."""
    return _s(f, top=True)


def _num(q: Fraction) -> str:
    return decimal_text(Fraction(q))


def _op(direction: str | None, bound: Bound | None, letter: str) -> str:
    if bound is not None:
        return f"{letter}{bound.op}{_num(bound.value)}"
    return f"{letter}{direction or ''}=?"


def _steps(s: Steps) -> str:
    if s.trivial:
        return ""
    if s.low and s.high is not None:
        return f"[{s.low},{s.high}]" if s.low != s.high else f"={s.high}"
    if s.high is not None:
        return f"<={s.high}"
    raise ValueError("lower step bounds are rewritten with X before printing")


def _s(f: Formula, top: bool = False) -> str:
    if isinstance(f, Atom):
        return f'"{f.label}"'
    if isinstance(f, Expression):
        return f"({f.text})"
    if isinstance(f, Const):
        return "true" if f.value else "false"
    if isinstance(f, Not):
        a = f.arg
        if isinstance(a, Until) and a.left == TRUE and a.steps.trivial:
            return f"G {_wrap(neg(a.right))}"  # !(F x) is G !x: plain PCTL, no LTL machinery
        return f"!{_wrap(a)}"
    if isinstance(f, And):
        return " & ".join(_wrap(a) for a in f.args)
    if isinstance(f, Or):
        return " | ".join(_wrap(a) for a in f.args)
    if isinstance(f, Implies):
        return f"{_wrap(neg(f.left))} | {_wrap(f.right)}"
    if isinstance(f, Next):
        return f"X {_wrap(f.arg)}"
    if isinstance(f, Until):
        if f.steps.low and (f.steps.high is None or f.left != TRUE):
            # A lower step bound: k next-steps with the left side holding, then the rest. Storm has no
            # F>=k, and its a U[l,u] b with a != true does not require a before step l (measured).
            high = None if f.steps.high is None else f.steps.high - f.steps.low
            inner: Formula = Until(f.left, f.right, Steps(None, high))
            for _ in range(f.steps.low):
                inner = conj(f.left, Next(inner)) if f.left != TRUE else Next(inner)
            return _s(inner)
        if f.left == TRUE:
            return f"F{_steps(f.steps)} {_wrap(f.right)}"
        return f"{_wrap(f.left)} U{_steps(f.steps)} {_wrap(f.right)}"
    if isinstance(f, WeakUntil):
        return f"({_wrap(f.left)} U {_wrap(f.right)}) | (G {_wrap(f.left)})"
    if isinstance(f, Globally):
        if f.steps.trivial:
            return f"G {_wrap(f.arg)}"
        return f"!(F{_steps(f.steps)} {_wrap(neg(f.arg))})"
    if isinstance(f, Prob):
        return f"{_op(f.direction, f.bound, 'P')} [{_s(f.path)}]"
    if isinstance(f, Reward):
        body = {
            "reach": lambda: f"F {_wrap(f.target)}",
            "cumulative": lambda: f"C<={f.steps}",
            "instant": lambda: f"I={f.steps}",
            "total": lambda: "C",
            "lra": lambda: "LRA",
        }[f.kind]()
        return f'R{{"{f.structure}"}}{_op(f.direction, f.bound, "")} [{body}]'
    if isinstance(f, LongRun):
        return f"{_op(f.direction, f.bound, 'LRA')} [{_s(f.arg)}]"
    if isinstance(f, Multi):
        return "multi(" + ", ".join(_s(o) for o in f.objectives) + ")"
    raise TypeError(f)


def _wrap(f: Formula) -> str:
    text = _s(f)
    if isinstance(f, (Atom, Const, Expression)):
        return text
    if isinstance(f, Not) and isinstance(f.arg, (Atom, Const, Expression)):
        return text
    if isinstance(f, Not) and isinstance(f.arg, Until) and f.arg.left == TRUE and f.arg.steps.trivial:
        return f"({text})"
    if isinstance(f, (Prob, Reward, LongRun)):
        return text
    return f"({text})"


# --- reading formulas back in English ---------------------------------------------------------------


@dataclass(frozen=True)
class Vocabulary:
    """How to say an atom in words (labels of amarlc's models carry their conditions' English)."""

    atom: Callable[[str], str]
    structure: Callable[[str], str] = lambda name: f'"{name}"'
    negated_atom: Callable[[str], str | None] = lambda name: None


def _bound_words(b: Bound) -> str:
    return {">=": "at least", ">": "greater than", "<=": "at most", "<": "less than"}[b.op] + f" {_num(b.value)}"


def english(f: Formula, words: Vocabulary) -> str:
    """A faithful, if plain, English reading of a formula."""
    return _e(f, words)


def _steps_words(s: Steps) -> str:
    if s.trivial:
        return ""
    if s.low and s.high is not None and s.low == s.high:
        return f"after exactly {s.high} steps"
    if s.low and s.high is not None:
        return f"between {s.low} and {s.high} steps from then"
    if s.high is not None:
        return f"within {s.high} steps"
    return f"after at least {s.low} steps"


def _is_not(f: Formula) -> bool:
    return isinstance(f, Not)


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
    """(p, r) when f is !r U (p & !r): p happens before r."""
    if isinstance(f, Until) and isinstance(f.left, Not) and isinstance(f.right, And):
        r = f.left.arg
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


def _idiom(f: Formula, w: Vocabulary) -> str | None:
    if isinstance(f, Not) and isinstance(f.arg, Until) and f.arg.left == TRUE:
        when = _steps_words(f.arg.steps)
        inner = f.arg.right
        if isinstance(inner, Not):
            return (f"for the first {f.arg.steps.high} steps, " if f.arg.steps.high is not None and not f.arg.steps.low
                    else ("always, " if not when else f"{when}, always ")) + _e(inner.arg, w)
        if isinstance(inner, Atom) and w.negated_atom(inner.label) is not None:
            lead = "always" if not when else (f"for the first {f.arg.steps.high} steps" if f.arg.steps.high is not None
                                              and not f.arg.steps.low else when)
            return f"{lead}, {w.negated_atom(inner.label)}"
        return f"never {'(' + when + ') ' if when else ''}{_e(inner, w)}"
    if isinstance(f, Not) and _before(f.arg) is not None:
        p, r = _before(f.arg)
        when = _steps_words(f.arg.steps)
        if isinstance(p, Not):
            return f"{_e(p.arg, w)} holds{' ' + when if when else ''} as long as {_e(r, w)} has not happened"
        return f"{_e(p, w)} does not happen{' ' + when if when else ''} before {_e(r, w)} (nor ever, if that never happens)"
    if _before(f) is not None:
        p, r = _before(f)
        when = _steps_words(f.steps)
        return f"{_e(p, w)} happens{' ' + when if when else ''} before {_e(r, w)} happens (which need not happen)"
    blocks = _count_blocks(f)
    if blocks is not None:
        k, p = blocks
        return f"{_e(p, w)} holds in at most {k} separate stretch{'es' if k != 1 else ''} of steps"
    if isinstance(f, WeakUntil) and isinstance(f.left, Not) and isinstance(f.right, And) and f.left.arg in f.right.args:
        q = f.left.arg
        body = conj(*[a for a in f.right.args if a != q])
        return f"from the first time {_e(q, w)} on, {_e(body, w)} (nothing is required if that never happens)"
    if isinstance(f, WeakUntil) and isinstance(f.left, Not):
        return f"{_e(f.left.arg, w)} does not happen before {_e(f.right, w)} does (and never, if that never happens)"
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
        return f"every time {_e(a, w)}, {_e(b, w)}"
    return None


def _e(f: Formula, w: Vocabulary) -> str:
    special = _idiom(f, w)
    if special is not None:
        return special
    if isinstance(f, Atom):
        return w.atom(f.label)
    if isinstance(f, Expression):
        return f"{{{f.text}}} holds"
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
        return f"in the next step, {_e(f.arg, w)}"
    if isinstance(f, Until):
        when = _steps_words(f.steps)
        if f.left == TRUE:
            return f"{when + ', ' if when else 'eventually '}{_e(f.right, w)}"
        return f"{_e(f.left, w)} holds until {_e(f.right, w)}{' ' + when if when else ''}, which must happen"
    if isinstance(f, WeakUntil):
        return f"{_e(f.left, w)} holds until {_e(f.right, w)}, or forever if that never happens"
    if isinstance(f, Globally):
        if f.steps.trivial:
            return f"always, {_e(f.arg, w)}"
        return f"for the first {f.steps.high} steps, {_e(f.arg, w)}"
    if isinstance(f, Prob):
        if f.bound is not None:
            return f"{_bound_phrase(f.bound)} under every policy from then on, {_e(f.path, w)}"
        if f.direction is None:
            return f"the probability that {_e(f.path, w)}"
        return f"the {'maximum' if f.direction == 'max' else 'minimum'} probability, over all policies, that {_e(f.path, w)}"
    if isinstance(f, Reward):
        name = w.structure(f.structure)
        what = {
            "reach": lambda: f"the expected {name} accumulated until {_e(f.target, w)}",
            "cumulative": lambda: f"the expected {name} accumulated in the first {f.steps} steps",
            "instant": lambda: f"the expected {name} at step {f.steps}",
            "total": lambda: f"the expected total {name}",
            "lra": lambda: f"the long-run average {name} per step",
        }[f.kind]()
        if f.bound is not None:
            return f"under every policy, {what} is {_bound_words(f.bound)}"
        if f.direction is None:
            return what
        return f"the {'maximum' if f.direction == 'max' else 'minimum'}, over all policies, of {what}"
    if isinstance(f, LongRun):
        what = f"the long-run fraction of time in which {_e(f.arg, w)}"
        if f.bound is not None:
            return f"under every policy, {what} is {_bound_words(f.bound)}"
        return f"the {'maximum' if f.direction == 'max' else 'minimum'} of {what}" if f.direction else what
    if isinstance(f, Multi):
        return "the Pareto front of: " + "; ".join(_e(o, w) for o in f.objectives)
    raise TypeError(f)


def _bound_phrase(b: Bound) -> str:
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
