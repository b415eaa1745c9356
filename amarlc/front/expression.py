"""Expressions over a user's model, as a mission writes them in braces (`{s = 7 & d = 1}`).

The text between the braces is parsed with its own grammar (grammars/expression.lark: PRISM's expression
language), every name is checked against the model's variables and constants, and the expression is kept as
an `amarlc.ir.expr` tree that the property text and the read-back are printed from. So what is written in
braces is one condition and nothing else: `{s = 7) & (X false}` is a syntax error, not a formula.
"""

from __future__ import annotations

from typing import Collection

from lark import Token, Tree
from lark.exceptions import UnexpectedInput

from amarlc.diagnostics import Diagnostic, Span, did_you_mean
from amarlc.front.syntax import MAX_NESTING, _syntax_diagnostic, grammar, span_of
from amarlc.ir.expr import FALSE, TRUE, Expr, Op, Var, lit
from amarlc.numeric import read_value

# the grammar's rules -> amarlc.ir.expr operators
_OPERATORS = {"ite": "ite", "implies": "=>", "iff": "<=>", "or": "or", "and": "and", "not": "not", "eq": "=",
              "ne": "!=", "lt": "<", "le": "<=", "gt": ">", "ge": ">=", "add": "+", "subtract": "-",
              "multiply": "*", "divide": "/", "minus": "neg"}
# how many arguments each function takes: (at least, at most)
_ARITY = {"min": (2, None), "max": (2, None), "floor": (1, 1), "ceil": (1, 1), "round": (1, 1), "pow": (2, 2),
          "mod": (2, 2), "log": (2, 2)}


def read_expression(text: str, at: Span, names: Collection[str] | None) -> Expr | Diagnostic:
    """The expression `text` (one line, starting at `at`), or the diagnostic of its first mistake: a syntax
    error, a name that is not among `names` (None: not checked, the model could not be read), a number too
    large, a function with the wrong number of arguments, nesting deeper than MAX_NESTING."""
    parser = grammar("expression")
    try:
        tree = parser.parse(text, start="start")
    except UnexpectedInput as exc:
        return _moved(_syntax_diagnostic(parser, "expression", exc, text, at.file, "expression"), at)
    return _convert(tree, at, names)


def _moved(d: Diagnostic, at: Span) -> Diagnostic:
    """A diagnostic located in the expression's text, located in the mission file instead."""
    s = d.span
    if s is None:
        return d
    shift = at.column - 1
    span = Span(at.file, at.line, s.column + shift, at.line, None if s.end_column is None else s.end_column + shift)
    message = d.message.replace("the end of the file", "'}'")  # what ends the expression in the mission
    return Diagnostic(message, span, d.severity, d.hint, d.code, d.notes)


def _convert(tree: Tree | Token, at: Span, names: Collection[str] | None) -> Expr | Diagnostic:
    """The ir.expr tree of a parse tree, built bottom up with an explicit stack (no recursion: the parser
    accepts any depth, and deeper than MAX_NESTING is refused here, located)."""
    done: dict[int, tuple[Expr, int]] = {}  # id(node) -> (expression, depth)
    todo: list[tuple[Tree | Token, bool]] = [(tree, False)]
    while todo:
        node, expanded = todo.pop()
        if isinstance(node, Token):
            continue  # a function's name: read with its call
        subtrees = [c for c in node.children if isinstance(c, Tree)]
        if not expanded:
            todo.append((node, True))
            todo.extend((c, False) for c in reversed(subtrees))  # the leftmost first: its error is reported
            continue
        args = [done.pop(id(c)) for c in subtrees]
        depth = 1 + max((d for _, d in args), default=0)
        if depth > MAX_NESTING:
            return _error(f"the expression nests more than {MAX_NESTING} levels deep", node, at, "E0105",
                          "split it into simpler conditions joined with 'and' and 'or'")
        made = _node(node, [e for e, _ in args], at, names)
        if isinstance(made, Diagnostic):
            return made
        done[id(node)] = (made, depth)
    return done[id(tree)][0]


def _node(node: Tree, args: list[Expr], at: Span, names: Collection[str] | None) -> Expr | Diagnostic:
    rule = node.data
    if rule == "name":
        name = str(node.children[0])
        if names is not None and name not in names:
            hint = did_you_mean(name, names) or (
                f"its variables and constants: {', '.join(sorted(names)[:12])}" if names else None)
            return _error(f"'{name}' is not a variable or constant of the model", node, at, "E0602", hint)
        return Var(name)
    if rule in ("integer", "decimal"):
        value = read_value(str(node.children[0]))
        if isinstance(value, str):
            return _error(value, node, at, "E0104")
        return lit(value)
    if rule == "true":
        return TRUE
    if rule == "false":
        return FALSE
    if rule == "call":
        function = str(node.children[0])
        least, most = _ARITY[function]
        if len(args) < least or (most is not None and len(args) > most):
            wanted = f"at least {least}" if most is None else str(least)
            return _error(f"{function} takes {wanted} argument{'s' if least > 1 or most is None else ''}, not "
                          f"{len(args)}", node, at, "E0101")
        return Op(function, tuple(args))
    return Op(_OPERATORS[rule], tuple(args))


def _error(message: str, node: Tree, at: Span, code: str, hint: str | None = None) -> Diagnostic:
    return _moved(Diagnostic(message, span_of(node, at.file), "error", hint, code), at)
