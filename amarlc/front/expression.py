"""Expressions over a user's model, as a mission writes them in braces (`{s = 7 & d = 1}`).

The text between the braces is parsed with its own grammar (grammars/expression.lark: PRISM's expression
language and precedences, with the extensions Storm's parser takes), every name is checked against the model's
variables, constants and formulas, the expression is type-checked against their types, and it is kept as an
`amarlc.ir.expr` tree that the property text and the read-back are printed from. So what is written in braces is
one condition and nothing else (`{s = 7) & (X false}` is a syntax error, not a formula), and a property Storm
rejects after this check is amarlc's mistake, not the user's.

Storm-only spellings are read into the tree PRISM would hold: `a ^ b` is pow(a, b), `a % b` and
`func(mod, a, b)` are mod(a, b), `a <=> b` is `a = b` on conditions (Storm's parser has no `<=>`), and
atLeastOneOf / atMostOneOf / exactlyOneOf are written out with `|`, `+` and `? :`.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Collection, Iterable, Mapping

from lark import Token, Tree
from lark.exceptions import UnexpectedInput

from amarlc.diagnostics import Diagnostic, Severity, Span, did_you_mean
from amarlc.front.syntax import MAX_NESTING, grammar, span_of, syntax_diagnostic
from amarlc.ir.expr import FALSE, TRUE, Expr, Op, Var, lit
from amarlc.numeric import MAX_DIGITS, decimal_text, is_terminating, read_value, shown

# the grammar's rules -> amarlc.ir.expr operators
_OPERATORS = {"ite": "ite", "implies": "=>", "iff": "=", "or": "or", "and": "and", "not": "not", "eq": "=",
              "ne": "!=", "lt": "<", "le": "<=", "gt": ">", "ge": ">=", "add": "+", "subtract": "-",
              "multiply": "*", "divide": "/", "minus": "neg", "infix_pow": "pow", "infix_mod": "mod"}
_SYMBOLS = {"implies": "=>", "iff": "<=>", "or": "|", "and": "&", "not": "!", "eq": "=", "ne": "!=", "lt": "<",
            "le": "<=", "gt": ">", "ge": ">=", "add": "+", "subtract": "-", "multiply": "*", "divide": "/",
            "minus": "-", "infix_pow": "^", "infix_mod": "%"}
_RELATIONS = ("lt", "le", "gt", "ge")
_CHAINS = ("and", "or", "add", "multiply")  # associative: a chain of them is one n-ary node
# how many arguments each function takes: (at least, at most)
_ARITY = {"min": (2, None), "max": (2, None), "floor": (1, 1), "ceil": (1, 1), "round": (1, 1), "pow": (2, 2),
          "mod": (2, 2), "log": (2, 2), "atLeastOneOf": (1, None), "atMostOneOf": (1, None),
          "exactlyOneOf": (1, None)}
FUNCTIONS = tuple(_ARITY)

# types: "bool", "int", "real"; "" when it is not known (the model could not be read, or Storm gave none)
_TYPE_WORDS = {"bool": "a condition (true or false)", "int": "an integer", "real": "a real number"}


class ModelNames(frozenset):
    """The names braces may use, each with its type ("bool", "int", "real"; "" when unknown): a model's
    variables, constants and formulas. It is the frozenset of the names, so it stands wherever a set of names is
    expected (Setting.model_names), and carries the types the expression is checked against."""

    types: Mapping[str, str]

    def __new__(cls, types: Mapping[str, str] | Iterable[tuple[str, str]] = ()):
        table = dict(types)
        self = super().__new__(cls, table)
        self.types = table
        return self

    def __eq__(self, other) -> bool:
        if isinstance(other, ModelNames):
            return self.types == other.types
        return frozenset.__eq__(self, other)

    def __ne__(self, other) -> bool:
        return not self == other

    def __hash__(self) -> int:
        return hash(tuple(sorted(self.types.items())))

    def __reduce__(self):
        return (ModelNames, (tuple(sorted(self.types.items())),))

    def __repr__(self) -> str:
        return f"ModelNames({dict(sorted(self.types.items()))!r})"


@dataclass(frozen=True)
class _Read:
    """A converted node: its expression, type, depth, and the grammar rule it came from (`paren` when it was
    written in parentheses: then `a < b` inside does not chain with what is around it)."""

    expr: Expr
    type: str
    depth: int
    rule: str


def read_expression(text: str, at: Span, names: Collection[str] | None) -> Expr | Diagnostic:
    """The condition `text` (one line, starting at `at`), or the diagnostic of its first mistake: a syntax error,
    a name that is not among `names` (None: not checked, the model could not be read), a construct that is not
    supported, a type error (when `names` is a ModelNames, whose types are checked), a number too large, a
    function with the wrong number of arguments, nesting deeper than MAX_NESTING."""
    parser = grammar("expression")
    try:
        tree = parser.parse(text, start="start")
    except UnexpectedInput as exc:
        return _moved(syntax_diagnostic(parser, "expression", exc, text, at.file, "expression"), at)
    read = _convert(tree, text, at, names)
    if isinstance(read, Diagnostic):
        return read
    if read.type not in ("bool", ""):
        written = text.strip()
        example = f"{{{written} = 1}}" if read.type == "int" else f"{{{written} > 0.5}}"
        return _error(f"{{{written}}} is {_TYPE_WORDS[read.type]}, not a condition", tree, at, "E0607",
                      f"braces hold a condition: compare the value, e.g. {example}")
    return read.expr


def _moved(d: Diagnostic, at: Span) -> Diagnostic:
    """A diagnostic located in the expression's text, located in the mission file instead."""
    s = d.span
    if s is None:
        return d
    shift = at.column - 1
    span = Span(at.file, at.line, s.column + shift, at.line, None if s.end_column is None else s.end_column + shift)
    message = d.message.replace("the end of the file", "'}'")  # what ends the expression in the mission
    return Diagnostic(message, span, d.severity, d.hint, d.code, d.notes)


def _convert(tree: Tree | Token, text: str, at: Span, names: Collection[str] | None) -> _Read | Diagnostic:
    """The ir.expr tree of a parse tree, built bottom up with an explicit stack (no recursion: the parser
    accepts any depth, and deeper than MAX_NESTING is refused here, located)."""
    done: dict[int, _Read] = {}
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
        depth = 1 + max((a.depth for a in args), default=0)
        if node.data in _CHAINS and args[0].rule == node.data:  # `a | b | c` is one node: a chain, not nesting
            depth = max(args[0].depth, 1 + max(a.depth for a in args[1:]))
        elif node.data == "paren":  # parentheses add no node
            depth = args[0].depth
        if depth > MAX_NESTING:
            return _error(f"the expression nests more than {MAX_NESTING} levels deep", node, at, "E0105",
                          "split it into simpler conditions joined with 'and' and 'or'")
        made = _node(node, subtrees, args, text, at, names)
        if isinstance(made, Diagnostic):
            return made
        expr, kind = made
        done[id(node)] = _Read(expr, kind, depth, node.data)
    return done[id(tree)]


def _node(node: Tree, subtrees: list[Tree], args: list[_Read], text: str, at: Span,
          names: Collection[str] | None) -> tuple[Expr, str] | Diagnostic:
    rule = node.data
    if rule == "name":
        return _name(node, at, names)
    if rule == "integer":
        value = read_value(str(node.children[0]))
        if isinstance(value, str):
            return _error(value, node, at, "E0104")
        return lit(value), "int"
    if rule == "decimal":
        return _decimal(node, at)
    if rule == "true":
        return TRUE, "bool"
    if rule == "false":
        return FALSE, "bool"
    if rule == "paren":
        return args[0].expr, args[0].type
    if rule in ("call", "old_call"):
        return _call(node, subtrees, args, text, at)
    refused = _refused(rule, subtrees, args, text, node, at)
    if refused is not None:
        return refused
    wrong = _operand_types(rule, node, subtrees, args, text, at)
    if wrong is not None:
        return wrong
    op = _OPERATORS[rule]
    exprs = tuple(a.expr for a in args)
    if rule in _CHAINS and args[0].rule == rule:  # a chain written left to right: one n-ary node
        exprs = args[0].expr.args + exprs[1:]
    return Op(op, exprs), _result_type(rule, args)


def _name(node: Tree, at: Span, names: Collection[str] | None) -> tuple[Expr, str] | Diagnostic:
    name = str(node.children[0])
    if names is not None and name not in names:
        hint = did_you_mean(name, names) or (
            f"its variables, constants and formulas: {', '.join(sorted(names)[:12])}" if names else None)
        if name in _ARITY or name == "func":
            hint = f"{name} is a function: write {name}(...)"
        return _error(f"'{name}' is not a variable, constant or formula of the model", node, at, "E0602", hint)
    kind = names.types.get(name, "") if isinstance(names, ModelNames) else ""
    return Var(name), kind


def _decimal(node: Tree, at: Span) -> tuple[Expr, str] | Diagnostic:
    written = str(node.children[0])
    exponent = written.lower().partition("e")[2]
    if exponent and len(exponent.lstrip("+-")) > 3:
        return _error(f"{shown(written)}: the exponent is too large", node, at, "E0104")
    value = read_value(written)
    if isinstance(value, str):
        return _error(value, node, at, "E0104")
    value = Fraction(value)
    if not is_terminating(value) or len(decimal_text(value)) > MAX_DIGITS + 2:
        return _error(f"{shown(written)} has more than {MAX_DIGITS} digits once written without an exponent", node,
                      at, "E0104")
    return lit(value), "real"


def _call(node: Tree, subtrees: list[Tree], args: list[_Read], text: str, at: Span
          ) -> tuple[Expr, str] | Diagnostic:
    """A function: `f(a, b)`, or PRISM's older `func(f, a, b)`, which Storm takes for pow, mod and log."""
    name_token = node.children[0]
    function = str(name_token)
    if function not in _ARITY:
        return _error(f"'{function}' is not a function of PRISM's expressions", name_token, at, "E0608",
                      did_you_mean(function, FUNCTIONS) or f"the functions: {', '.join(FUNCTIONS)}")
    least, most = _ARITY[function]
    if len(args) < least or (most is not None and len(args) > most):
        wanted = f"at least {least}" if most is None else str(least)
        plural = "s" if least > 1 or most is None else ""
        return _error(f"{function} takes {wanted} argument{plural}, not {len(args)}", node, at, "E0101")
    exprs = tuple(a.expr for a in args)
    wanted_type = "bool" if function.endswith("OneOf") else "int" if function == "mod" else "number"
    for sub, a in zip(subtrees, args):
        if not _fits(a.type, wanted_type):
            return _type_error(f"{function} takes {_wanted_words(wanted_type)}", sub, a, text, at)
    if function == "atLeastOneOf":
        return (exprs[0] if len(exprs) == 1 else Op("or", exprs)), "bool"
    if function in ("atMostOneOf", "exactlyOneOf"):
        ones = tuple(Op("ite", (e, lit(1), lit(0))) for e in exprs)
        count = ones[0] if len(ones) == 1 else Op("+", ones)
        return Op("<=" if function == "atMostOneOf" else "=", (count, lit(1))), "bool"
    kinds = [a.type for a in args]
    if function in ("floor", "ceil", "round"):
        kind = "int"
    elif function == "log":
        kind = "real"
    elif function == "mod":
        kind = "int"
    else:  # min, max, pow: an integer when every argument is one
        kind = "" if "" in kinds else "real" if "real" in kinds else "int"
    return Op(function, exprs), kind


def _refused(rule: str, subtrees: list[Tree], args: list[_Read], text: str, node: Tree, at: Span
             ) -> Diagnostic | None:
    """The constructs of PRISM's or Storm's grammar that amarlc refuses, each with what to write instead."""
    if rule in _RELATIONS and args[0].rule in _RELATIONS:
        left = subtrees[0]
        return _error(f"comparisons do not chain ({_text(node, text)}): Storm's parser refuses it and PRISM reads it "
                      f"as comparing the condition {_text(left, text)} with a number", node, at, "E0608",
                      f"compare twice: {_text(left, text)} & {_text(left.children[1], text)} "
                      f"{_SYMBOLS[rule]} {_text(subtrees[1], text)}")
    if rule in ("infix_pow", "infix_mod") and args[0].rule in ("infix_pow", "infix_mod"):
        inner, outer = _SYMBOLS[args[0].rule], _SYMBOLS[rule]
        what = f"'{outer}' does not chain" if inner == outer else f"'{inner}' and '{outer}' do not chain"
        return _error(f"{what} in Storm's expressions ({_text(node, text)})", node, at, "E0608",
                      f"add parentheses: ({_text(subtrees[0], text)}) {_SYMBOLS[rule]} {_text(subtrees[1], text)}")
    return None


def _operand_types(rule: str, node: Tree, subtrees: list[Tree], args: list[_Read], text: str, at: Span
                   ) -> Diagnostic | None:
    """A type error among an operator's operands, located at the operand."""
    symbol = _SYMBOLS.get(rule, "")
    if rule in ("implies", "iff", "or", "and", "not"):
        for sub, a in zip(subtrees, args):
            if not _fits(a.type, "bool"):
                return _type_error(f"'{symbol}' joins conditions", sub, a, text, at)
        return None
    if rule in ("eq", "ne"):
        left, right = args
        if left.type and right.type and (left.type == "bool") != (right.type == "bool"):
            return _error(f"'{symbol}' compares two numbers or two conditions, but {_text(subtrees[0], text)} is "
                          f"{_TYPE_WORDS[left.type]} and {_text(subtrees[1], text)} {_TYPE_WORDS[right.type]}", node,
                          at, "E0607", "a condition counts as a number with '? :': (c ? 1 : 0)")
        return None
    if rule == "ite":
        cond, then, other = args
        if not _fits(cond.type, "bool"):
            return _type_error("the condition of '? :' must be a condition", subtrees[0], cond, text, at)
        if then.type and other.type and (then.type == "bool") != (other.type == "bool"):
            return _error(f"the two values of '? :' must both be numbers or both be conditions, but "
                          f"{_text(subtrees[1], text)} is {_TYPE_WORDS[then.type]} and {_text(subtrees[2], text)} "
                          f"{_TYPE_WORDS[other.type]}", node, at, "E0607",
                          "a condition counts as a number with '? :': (c ? 1 : 0)")
        return None
    wanted = "int" if rule == "infix_mod" else "number"
    for sub, a in zip(subtrees, args):
        if not _fits(a.type, wanted):
            what = "takes integers" if wanted == "int" else "takes numbers"
            return _type_error(f"'{symbol}' {what}", sub, a, text, at)
    return None


def _result_type(rule: str, args: list[_Read]) -> str:
    kinds = [a.type for a in args]
    if rule in ("implies", "iff", "or", "and", "not", "eq", "ne") + _RELATIONS:
        return "bool"
    if rule == "ite":
        kinds = kinds[1:]
        if kinds[0] == kinds[1]:
            return kinds[0]
    if "" in kinds:
        return ""
    if rule == "divide":
        return "real"
    if rule == "infix_mod":
        return "int"
    return "real" if "real" in kinds else "int"


def _fits(kind: str, wanted: str) -> bool:
    if not kind:
        return True
    if wanted == "number":
        return kind in ("int", "real")
    return kind == wanted


def _wanted_words(wanted: str) -> str:
    return {"bool": "conditions", "int": "integers", "number": "numbers"}[wanted]


def _type_error(what: str, sub: Tree, read: _Read, text: str, at: Span) -> Diagnostic:
    """E0607: `what` the operator wants, and what this operand is."""
    hint = None
    if read.type == "real" and "integers" in what:
        hint = "PRISM's '/' divides exactly, so its value is a real number: use floor(...) or ceil(...) for an integer"
    elif read.type == "bool" and ("numbers" in what or "integers" in what):
        hint = "a condition counts as a number with '? :': (c ? 1 : 0)"
    elif read.type in ("int", "real") and "condition" in what:
        hint = f"compare the value, e.g. {_text(sub, text)} = 1" if read.type == "int" else \
            f"compare the value, e.g. {_text(sub, text)} > 0.5"
    return _error(f"{what}, but {_text(sub, text)} is {_TYPE_WORDS[read.type]}", sub, at, "E0607", hint)


def _text(node: Tree | Token, text: str) -> str:
    """The source text of a node, as written."""
    if isinstance(node, Token):
        return str(node)
    meta = node.meta
    if getattr(meta, "empty", True):
        return text.strip()
    return text[meta.start_pos:meta.end_pos]


def _error(message: str, node: Tree | Token, at: Span, code: str, hint: str | None = None) -> Diagnostic:
    return _moved(Diagnostic(message, span_of(node, at.file), Severity.ERROR, hint, code), at)


__all__ = ["FUNCTIONS", "ModelNames", "read_expression"]
