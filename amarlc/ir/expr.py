"""Expressions of generated models, printed as PRISM text or as JANI JSON from one tree."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Iterable, Union

from amarlc.numeric import decimal_text, is_terminating

Number = Union[int, Fraction]


class Expr:
    """Base class; build trees with the helper functions below, not the constructors."""

    __slots__ = ()


@dataclass(frozen=True)
class Var(Expr):
    name: str


@dataclass(frozen=True)
class Lit(Expr):
    value: bool | int | Fraction


@dataclass(frozen=True)
class Op(Expr):
    op: str
    args: tuple[Expr, ...]


TRUE = Lit(True)
FALSE = Lit(False)


def lit(value: bool | int | Fraction | float) -> Lit:
    if isinstance(value, float):
        value = Fraction(value).limit_denominator(10**12)
    if isinstance(value, Fraction) and value.denominator == 1:
        value = int(value.numerator)
    return Lit(value)


def var(name: str) -> Var:
    return Var(name)


def _as_expr(x: Expr | bool | int | Fraction) -> Expr:
    return x if isinstance(x, Expr) else lit(x)


def and_(*xs: Expr | Iterable[Expr]) -> Expr:
    items: list[Expr] = []
    for x in _flatten(xs):
        if x == TRUE:
            continue
        if x == FALSE:
            return FALSE
        if isinstance(x, Op) and x.op == "and":
            items.extend(x.args)
        else:
            items.append(x)
    items = _dedupe(items)
    if not items:
        return TRUE
    if len(items) == 1:
        return items[0]
    return Op("and", tuple(items))


def or_(*xs: Expr | Iterable[Expr]) -> Expr:
    items: list[Expr] = []
    for x in _flatten(xs):
        if x == FALSE:
            continue
        if x == TRUE:
            return TRUE
        if isinstance(x, Op) and x.op == "or":
            items.extend(x.args)
        else:
            items.append(x)
    items = _dedupe(items)
    if not items:
        return FALSE
    if len(items) == 1:
        return items[0]
    return Op("or", tuple(items))


def not_(x: Expr) -> Expr:
    if x == TRUE:
        return FALSE
    if x == FALSE:
        return TRUE
    if isinstance(x, Op) and x.op == "not":
        return x.args[0]
    if isinstance(x, Op) and x.op in _NEGATED:
        return Op(_NEGATED[x.op], x.args)
    return Op("not", (x,))


_NEGATED = {"=": "!=", "!=": "=", "<": ">=", ">=": "<", ">": "<=", "<=": ">"}


def _cmp(op: str, a, b) -> Expr:
    return Op(op, (_as_expr(a), _as_expr(b)))


def eq(a, b) -> Expr:
    return _cmp("=", a, b)


def ne(a, b) -> Expr:
    return _cmp("!=", a, b)


def lt(a, b) -> Expr:
    return _cmp("<", a, b)


def le(a, b) -> Expr:
    return _cmp("<=", a, b)


def ge(a, b) -> Expr:
    return _cmp(">=", a, b)


def add(*xs) -> Expr:
    items = [_as_expr(x) for x in _flatten(xs)]
    if not items:
        return lit(0)
    if len(items) == 1:
        return items[0]
    return Op("+", tuple(items))


def ite(c: Expr, a, b) -> Expr:
    return Op("ite", (c, _as_expr(a), _as_expr(b)))


def min_(a, b) -> Expr:
    return Op("min", (_as_expr(a), _as_expr(b)))


def max_(a, b) -> Expr:
    return Op("max", (_as_expr(a), _as_expr(b)))


def _flatten(xs) -> list:
    out: list = []
    for x in xs:
        if isinstance(x, (list, tuple)) or (not isinstance(x, (Expr, bool, int, Fraction)) and hasattr(x, "__iter__")):
            out.extend(_flatten(list(x)))
        else:
            out.append(x)
    return out


def _dedupe(items: list[Expr]) -> list[Expr]:
    seen: set = set()
    out = []
    for x in items:
        if x not in seen:
            seen.add(x)
            out.append(x)
    return out


# --- PRISM text -----------------------------------------------------------------

# higher binds tighter (PRISM manual, "Expressions"); "neg" is the unary minus. Generated models use ite, or,
# and, not, the comparisons, + , min and max; a user's expressions (amarlc.front.expression) all of them.
_PREC = {"ite": 1, "=>": 2, "<=>": 3, "or": 4, "and": 5, "not": 6, "=": 7, "!=": 7, "<": 8, "<=": 8, ">": 8,
         ">=": 8, "+": 9, "-": 9, "*": 10, "/": 10, "neg": 11}
_PRISM_SYM = {"and": "&", "or": "|", "=": "=", "!=": "!=", "<": "<", "<=": "<=", ">": ">", ">=": ">=", "+": "+",
              "-": "-", "*": "*", "/": "/", "=>": "=>", "<=>": "<=>"}
# PRISM's functions: printed as calls
FUNCTIONS = ("min", "max", "floor", "ceil", "round", "pow", "mod", "log")


def number_text(value: Number) -> str:
    if isinstance(value, Fraction):
        return decimal_text(value)
    return str(value)


def prism(e: Expr, parent: int = 0) -> str:
    """PRISM / Storm expression text, with the fewest parentheses that keep the meaning."""
    if isinstance(e, Var):
        return e.name
    if isinstance(e, Lit):
        if isinstance(e.value, bool):
            return "true" if e.value else "false"
        text = number_text(e.value)
        if isinstance(e.value, Fraction) and not is_terminating(e.value):
            return f"({text})"
        if isinstance(e.value, (int, Fraction)) and e.value < 0:
            return f"({text})"
        return text
    assert isinstance(e, Op)
    if e.op in FUNCTIONS:
        return f"{e.op}({', '.join(prism(a) for a in e.args)})"
    prec = _PREC[e.op]
    if e.op == "not":
        text = "!" + prism(e.args[0], prec + 1)
    elif e.op == "neg":
        text = "-" + prism(e.args[0], prec + 1)
    elif e.op == "ite":
        c, a, b = e.args
        text = f"{prism(c, prec + 1)} ? {prism(a, prec + 1)} : {prism(b, prec + 1)}"
    else:
        sym = _PRISM_SYM[e.op]
        if e.op in ("and", "or", "+", "*"):  # associative
            parts = [prism(a, prec) for a in e.args]
        elif e.op in ("-", "/"):  # left-associative: a - b - c is (a - b) - c
            parts = [prism(e.args[0], prec)] + [prism(a, prec + 1) for a in e.args[1:]]
        else:  # comparisons, => and <=>: both sides tighter
            parts = [prism(a, prec + 1) for a in e.args]
        text = f" {sym} ".join(parts)
    return f"({text})" if prec < parent else text


# --- JANI JSON --------------------------------------------------------------------

_JANI_OP = {"and": "∧", "or": "∨", "=": "=", "!=": "≠", "<": "<", "<=": "≤", ">": ">", ">=": "≥",
            "+": "+", "min": "min", "max": "max"}


def jani(e: Expr):
    """JANI expression (JSON-ready Python value)."""
    if isinstance(e, Var):
        return e.name
    if isinstance(e, Lit):
        v = e.value
        if isinstance(v, bool) or isinstance(v, int):
            return v
        if is_terminating(v):
            return float(v)
        return {"op": "/", "left": v.numerator, "right": v.denominator}
    assert isinstance(e, Op)
    if e.op == "not":
        return {"op": "¬", "exp": jani(e.args[0])}
    if e.op == "ite":
        c, a, b = e.args
        return {"op": "ite", "if": jani(c), "then": jani(a), "else": jani(b)}
    sym = _JANI_OP[e.op]
    args = [jani(a) for a in e.args]
    out = args[0]
    for a in args[1:]:
        out = {"op": sym, "left": out, "right": a}
    return out
