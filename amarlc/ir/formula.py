"""Temporal-logic formulas as one tree: PCTL with rewards, and LTL inside P, as Storm reads them.

`amarlc.ir.pctl` prints a tree in Storm's property syntax and `amarlc.ir.english` reads it back in
words; both work from this tree, never from the sentence the user wrote, so the read-back shows what
will actually be checked.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

from amarlc.ir.expr import Expr
from amarlc.numeric import decimal_text


class Formula:
    __slots__ = ()


# --- state formulas -------------------------------------------------------------------------


@dataclass(frozen=True)
class Atom(Formula):
    """A label of the model ("done", a requirement's label, a label of a user's model)."""

    label: str


@dataclass(frozen=True)
class Expression(Formula):
    """A Boolean expression over a user's model's variables and constants, as a tree (printed from it)."""

    expr: Expr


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
    """A step interval [low, high]; None means unbounded on that side. With `reward`, a bound on the reward
    structure accumulated instead (high, a number, is then its limit; low, a lower bound: the reward accumulated
    has reached it): the catalogue turns such an until into a RewardUntil, so that no consumer of Until reads the
    limit as a number of steps."""

    low: int | Fraction | None = None
    high: int | Fraction | None = None
    reward: str | None = None
    # continuous time (a CTMC or a Markov automaton): the bounds are times in the model's unit, possibly
    # decimals, printed as Storm's own intervals (never unrolled into next-steps, which count jumps)
    time: bool = False
    # how the read-back says them: the unit ("steps", "time units", "seconds"), and a bound said otherwise
    # than "<number> <unit>" ("K (= 5) steps" for a constant of the model, "2 hours (= 7200 seconds)")
    unit: str = field(default="steps", compare=False)
    low_text: str | None = field(default=None, compare=False)
    high_text: str | None = field(default=None, compare=False)

    @property
    def trivial(self) -> bool:
        return not self.low and self.high is None

    def say_low(self) -> str:
        """The lower bound with its unit, as the read-back says it."""
        return self.low_text or quantity(self.low or 0, self.unit)

    def say_high(self) -> str:
        """The upper bound with its unit, as the read-back says it."""
        return self.high_text or quantity(self.high or 0, self.unit)


def quantity(n: int | Fraction, unit: str) -> str:
    """A number with its unit, singular for one: "1 step", "1 time unit", "2.5 seconds"."""
    return f"{decimal_text(Fraction(n))} {unit.removesuffix('s') if n == 1 else unit}"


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


@dataclass(frozen=True)
class RewardUntil(Formula):
    """left U right, reached before the reward structure `structure` accumulated exceeds `limit` (Storm:
    left U{"structure"}<=limit right; F{...} when left is true), or with `lower`, once it has reached `limit`
    (Storm: {"structure"}>=limit)."""

    left: Formula
    right: Formula
    structure: str
    limit: Fraction
    lower: bool = False
    limit_text: str | None = field(default=None, compare=False)  # how the read-back says it: "K (= 30)"


@dataclass(frozen=True)
class Given(Formula):
    """A conditional path formula inside P: the probability of `path` given `condition` (Storm: path || cond;
    Storm computes it for reachability of both, on the sparse engine)."""

    path: Formula
    condition: Formula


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
    'instant' (at step `steps`), 'total', 'lra' (long-run average); kind 'time' is the expected number of
    steps until target, with no structure (Storm's T operator)."""

    structure: str
    kind: str
    direction: str | None = None
    bound: Bound | None = None
    target: Formula | None = None
    steps: int | Fraction | None = None  # a time on a CTMC or Markov automaton (cumulative: C<=2.5)
    # cumulative, read as an average per unit of its horizon ("per hour within 2 hours"): the unit as said and the
    # horizon's length in it. Storm computes the total; the requirement divides its value by the length
    # (Requirement.divisor), the read-back says so
    per: tuple[str, Fraction] | None = field(default=None, compare=False)


@dataclass(frozen=True)
class LongRun(Formula):
    """Long-run fraction of time in states satisfying `arg` (Storm: LRA)."""

    arg: Formula
    direction: str | None = None
    bound: Bound | None = None


@dataclass(frozen=True)
class Multi(Formula):
    objectives: tuple[Formula, ...]


# --- structure -------------------------------------------------------------------------------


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
