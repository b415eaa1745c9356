"""Formulas in Storm's property syntax: no `W`, no bounded `G`, no `=>` in path formulas, every temporal
sub-formula parenthesised, all rewritten through complements."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

from amarlc.ir.expr import prism
from amarlc.ir.formula import (
    FALSE,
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
    neg,
)
from amarlc.numeric import decimal_text


def storm_text(f: Formula) -> str:
    """Storm property text."""
    return _s(f, top=True)


def _num(q: Fraction) -> str:
    return decimal_text(Fraction(q))


def reward_operator(structure: str) -> str:
    """Storm's R operator over a reward structure: `R{"name"}`, or `R` for a model's unnamed structure (name "":
    `R{""}` does not parse), which means it only where it is the model's one structure (front/requirements/base.py,
    unnamed_structure)."""
    return f'R{{"{structure}"}}' if structure else "R"


def _op(direction: str | None, bound: Bound | None, letter: str) -> str:
    if bound is not None:  # with a direction too: Storm's Pmax>=p (some policy), Pmin>=p (every policy)
        return f"{letter}{direction or ''}{bound.op}{_num(bound.value)}"
    return f"{letter}{direction or ''}=?"


def _time(q: int | Fraction) -> str:
    """A bound as Storm reads it: an exact decimal, or (a time such as 1/60 hours) the nearest double."""
    q = Fraction(q)
    text = decimal_text(q)
    return repr(float(q)) if "/" in text else text


def _steps(s: Steps) -> str:
    if s.trivial:
        return ""
    if s.low and s.high is not None:
        return f"[{_time(s.low)},{_time(s.high)}]" if s.low != s.high else f"={_time(s.high)}"
    if s.high is not None:
        return f"<={_time(s.high)}"
    if s.time:  # continuous time: Storm's own lower bound (CSL's a U[t,inf) b)
        return f">={_time(s.low)}"
    raise ValueError("lower step bounds are rewritten with X before printing")


def _s(f: Formula, top: bool = False) -> str:
    if isinstance(f, Atom):
        return f'"{f.label}"'
    if isinstance(f, Expression):
        return f"({prism(f.expr)})"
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
        if f.steps.low and (f.steps.high is None or f.left != TRUE) and not f.steps.time:
            return _unrolled(f)
        if f.left == TRUE:
            return f"F{_steps(f.steps)} {_wrap(f.right)}"
        return f"{_wrap(f.left)} U{_steps(f.steps)} {_wrap(f.right)}"
    if isinstance(f, WeakUntil):
        return f"({_wrap(f.left)} U {_wrap(f.right)}) | (G {_wrap(f.left)})"
    if isinstance(f, Globally):
        if f.steps.trivial:
            return f"G {_wrap(f.arg)}"
        return f"!(F{_steps(f.steps)} {_wrap(neg(f.arg))})"
    if isinstance(f, RewardUntil):
        bound = f'{{"{f.structure}"}}{">=" if f.lower else "<="}{_num(f.limit)}'
        if f.left == TRUE:
            return f"F{bound} {_wrap(f.right)}"
        return f"{_wrap(f.left)} U{bound} {_wrap(f.right)}"
    if isinstance(f, Given):
        return f"{_s(f.path)} || {_s(f.condition)}"
    if isinstance(f, Prob):
        return f"{_op(f.direction, f.bound, 'P')} [{_s(f.path)}]"
    if isinstance(f, Reward) and f.kind == "time":
        return f"{_op(f.direction, f.bound, 'T')} [F {_wrap(f.target)}]"
    if isinstance(f, Reward):
        body = {
            "reach": lambda: f"F {_wrap(f.target)}",
            "cumulative": lambda: f"C<={_time(f.steps)}",
            "instant": lambda: f"I={_time(f.steps)}",
            "total": lambda: "C",
            "lra": lambda: "LRA",
        }[f.kind]()
        return f'{reward_operator(f.structure)}{_op(f.direction, f.bound, "")} [{body}]'
    if isinstance(f, LongRun):
        return f"{_op(f.direction, f.bound, 'LRA')} [{_s(f.arg)}]"
    if isinstance(f, Multi):
        return "multi(" + ", ".join(_s(o) for o in f.objectives) + ")"
    raise TypeError(f)


def unrolled_steps(f: Formula) -> int:
    """The largest lower step bound of f that `storm_text` writes as nested next-steps (0: none)."""
    most = 0
    todo = [f]
    while todo:
        g = todo.pop()
        if isinstance(g, Until) and g.steps.low and (g.steps.high is None or g.left != TRUE) and not g.steps.time:
            most = max(most, g.steps.low)
        for name in ("arg", "left", "right", "path", "target", "condition"):
            sub = getattr(g, name, None)
            if isinstance(sub, Formula):
                todo.append(sub)
        todo.extend(getattr(g, "args", ()) + getattr(g, "objectives", ()))
    return most


def _unrolled(f: Until) -> str:
    """A lower step bound k: k next-steps with the left side holding, then the rest (Storm has no F>=k, and its
    a U[l,u] b with a != true does not require a before step l: measured). The text of
    conj(a, X conj(a, X ... (a U<=h b))), built in a loop rather than by recursion, so that k up to
    numeric.MAX_UNROLLED_STEPS prints."""
    high = None if f.steps.high is None else f.steps.high - f.steps.low
    text = _s(Until(f.left, f.right, Steps(None, high)))
    k = f.steps.low
    if f.left == TRUE:
        return "X (" * k + text + ")" * k
    if f.left == FALSE:
        return _s(FALSE)
    left = " & ".join(_wrap(a) for a in dict.fromkeys(f.left.args if isinstance(f.left, And) else (f.left,)))
    return f"{left} & (X (" * k + text + "))" * k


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




def _state(f: Formula) -> bool:
    """A state formula: no temporal operator outside nested P, R, T and LRA operators."""
    if isinstance(f, (Atom, Expression, Const, Prob, Reward, LongRun)):
        return True
    if isinstance(f, Not):
        return _state(f.arg)
    if isinstance(f, (And, Or)):
        return all(_state(a) for a in f.args)
    if isinstance(f, Implies):
        return _state(f.left) and _state(f.right)
    return False


def _plain(path: Formula) -> bool:
    """A path formula Storm checks with its CSL algorithms (one until, eventually, next or untimed globally over
    state formulas), not with its LTL automata."""
    if isinstance(path, Until):
        return _state(path.left) and _state(path.right)
    if isinstance(path, (Next, Globally)):
        return _state(path.arg) and (not isinstance(path, Globally) or path.steps.trivial)
    if isinstance(path, Not) and isinstance(path.arg, Until) and path.arg.left == TRUE and path.arg.steps.trivial:
        return _state(path.arg.right)  # printed as G !x
    if isinstance(path, RewardUntil):
        return _state(path.left) and _state(path.right)
    if isinstance(path, Given):
        return _plain(path.path) and _plain(path.condition)
    return False


def _timed(f: Formula) -> bool:
    """A time bound in f outside nested operators."""
    if isinstance(f, (Until, Globally)) and not f.steps.trivial:
        return True
    if isinstance(f, (Prob, Reward, LongRun)):
        return False
    return any(_timed(getattr(f, n)) for n in ("arg", "left", "right", "path", "condition")
               if isinstance(getattr(f, n, None), Formula)) or any(_timed(a) for a in getattr(f, "args", ()))


def timed_ltl(f: Formula) -> bool:
    """Whether some P operator of f has a path formula with a time bound that is not plain CSL: Storm checks such
    a formula with its LTL automata on the jumps of the model, so on a CTMC or a Markov automaton its bounds
    would count jumps, not time (measured: `P=? [F<=1 ("busy" & (F<=1 "full"))]` gives the embedded chain's
    two-jump value)."""
    todo = [f]
    while todo:
        g = todo.pop()
        if isinstance(g, Prob) and not _plain(g.path) and _timed(g.path):
            return True
        for name in ("arg", "left", "right", "path", "target", "condition"):
            sub = getattr(g, name, None)
            if isinstance(sub, Formula):
                todo.append(sub)
        todo.extend(getattr(g, "args", ()) + getattr(g, "objectives", ()))
    return False


def left_before_lower(f: Formula) -> bool:
    """Whether f has an until with a lower time bound whose left side is not true (a U[t1,t2] b, t1 > 0): Storm's
    Markov automaton engine computes it by IMCA's method, which ignores the left side (bench/settings.py)."""
    todo = [f]
    while todo:
        g = todo.pop()
        if isinstance(g, Until) and g.steps.time and g.steps.low and g.left != TRUE:
            return True
        for name in ("arg", "left", "right", "path", "target", "condition"):
            sub = getattr(g, name, None)
            if isinstance(sub, Formula):
                todo.append(sub)
        todo.extend(getattr(g, "args", ()) + getattr(g, "objectives", ()))
    return False


_FLIP = {">=": "<=", ">": "<", "<=": ">=", "<": ">"}


def complement_bound(b: Bound) -> Bound:
    """P ~ p [not phi] is P ~' 1-p [phi], with ~' the opposite comparison."""
    return Bound(_FLIP[b.op], 1 - Fraction(b.value))


def timed_complement(path: Formula) -> Formula | None:
    """phi when `path` is not(F^I phi) with a time bound (bounded absence and invariance, 'always P during the
    first t' = not F<=t not P), else None: its probability is 1 minus that of F^I phi, a plain CSL formula."""
    if isinstance(path, Not) and isinstance(path.arg, Until) and path.arg.left == TRUE \
            and not path.arg.steps.trivial and path.arg.steps.time and _state(path.arg.right):
        return path.arg
    return None


def complement_nested(f: Formula) -> Formula:
    """f with every bounded P operator over not(F^I phi) written as the complement's bound over F^I phi (on a
    continuous-time model: `P>=0.9 [!(F<=1 !"a")]` becomes `P<=0.1 [F<=1 !"a"]`, which Storm checks with CSL)."""
    if isinstance(f, Prob) and f.bound is not None:
        inner = timed_complement(f.path)
        if inner is not None:
            flip = {"min": "max", "max": "min"}.get(f.direction or "", None)
            return Prob(complement_nested(inner), flip, complement_bound(f.bound))
    if not dataclasses.is_dataclass(f):
        return f
    changes = {}
    for fld in dataclasses.fields(f):
        value = getattr(f, fld.name)
        if isinstance(value, Formula):
            new = complement_nested(value)
        elif isinstance(value, tuple) and value and all(isinstance(v, Formula) for v in value):
            new = tuple(complement_nested(v) for v in value)
        else:
            continue
        if new != value:
            changes[fld.name] = new
    return dataclasses.replace(f, **changes) if changes else f
