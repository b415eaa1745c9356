"""Lark front end: loads the shipped grammars and turns parse failures into plain-English diagnostics."""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from .diagnostics import AmarlcError, Diagnostic, Span, did_you_mean, remember_source

# What a terminal means to someone writing the file. Anonymous keyword terminals are shown
# as the keyword itself; everything else should be listed here.
FRIENDLY = {
    "NAME": "a name",
    "WORD": "a word or name",
    "INT": "a whole number",
    "NUMBER": "a number",
    "PERCENT": "a number",
    "STRING": "a quoted string",
    "REQ_ID": "a requirement ID such as R1",
    "ARROW": "'->' or '<->'",
    "PCTL_TEXT": "a Storm property",
    "COMMA": "','",
    "COLON": "':'",
    "DOT": "'.'",
    "LSQB": "'['",
    "RSQB": "']'",
    "LPAR": "'('",
    "RPAR": "')'",
    "STAR": "'*'",
    "SLASH": "'/'",
    "_NL": "the end of the line",
    "MODAL": "'shall' (or must, will, should)",
    "STATE": "a state (damaged, collected, complete, over)",
    "STATE_NC": "a state (damaged, complete, over)",
    "EXTREMUM": "'maximum', 'minimum', 'most' or 'least'",
    "DIRECTION": "'minimise' or 'maximise'",
    "EXPR": "an expression over the model's variables",
    "SYMBOL": "a map symbol in quotes, like \"#\"",
    "QMARK": "'?'",
    "LBRACE": "'{'",
    "RBRACE": "'}'",
    "EQUAL": "'='",
    "MORETHAN": "'>'",
    "LESSTHAN": "'<'",
    "$END": "the end of the file",
}


def data_file(package: str, name: str) -> str:
    """A grammar or template: shipped inside the installed package, or read from the source tree
    (grammars/ and templates/ sit beside amarlc/ in a checkout)."""
    try:
        return resources.files(f"amarlc.{package}").joinpath(name).read_text(encoding="utf-8")
    except ModuleNotFoundError:
        from pathlib import Path

        return (Path(__file__).resolve().parent.parent / package / name).read_text(encoding="utf-8")


@lru_cache(maxsize=None)
def grammar(name: str) -> Lark:
    """The LALR parser for grammars/<name>.lark."""
    text = data_file("grammars", f"{name}.lark")
    # cache=True: Lark keeps the built tables in the temp folder, keyed by the grammar text (saves
    # about 2 s per grammar on every start)
    return Lark(text, parser="lalr", lexer="contextual", propagate_positions=True, maybe_placeholders=False,
                cache=True)


@lru_cache(maxsize=None)
def keywords(name: str) -> frozenset[str]:
    """Every keyword of a grammar, lower-cased (they cannot be used as names), including the words
    of keyword classes such as MODAL (shall, must, ...)."""
    out = set()
    for term in grammar(name).terminals:
        pattern = term.pattern
        if pattern.type == "str" and pattern.value.isalpha():
            out.add(pattern.value.lower())
    return frozenset(out | KEYWORD_CLASSES.get(name, set()))


# words of the keyword classes (regex terminals) of each grammar
KEYWORD_CLASSES = {
    "mission": {"shall", "must", "will", "should", "maximum", "minimum", "highest", "lowest", "least", "most",
                "largest", "smallest", "minimise", "minimize", "maximise", "maximize", "damaged", "collected",
                "complete", "completed", "over"},
}


def parse(grammar_name: str, text: str, file: str, what: str = "file") -> Tree:
    """Parse text; on failure raise AmarlcError saying, in words, what could have come next."""
    remember_source(file, text)
    parser = grammar(grammar_name)
    try:
        return parser.parse(text)
    except UnexpectedInput as exc:
        raise AmarlcError(_syntax_diagnostic(parser, grammar_name, exc, text, file, what)) from None


def describe_terminal(parser: Lark, name: str) -> str:
    if name in FRIENDLY:
        return FRIENDLY[name]
    try:
        term = parser.get_terminal(name)
    except KeyError:
        return name.lower()
    if term.pattern.type == "str":
        return f"'{term.pattern.value}'"
    return name.lower().replace("_", " ")


def expected_words(parser: Lark, names) -> list[str]:
    words = sorted({describe_terminal(parser, n) for n in names if not n.startswith("__IGNORE")})
    # keywords first (quoted), then descriptions
    return sorted(words, key=lambda w: (not w.startswith("'"), w))


def join_alternatives(words: list[str], limit: int = 16) -> str:
    if len(words) > limit:
        words = words[:limit] + ["..."]
    if len(words) <= 1:
        return "".join(words)
    return ", ".join(words[:-1]) + " or " + words[-1]


def _syntax_diagnostic(parser: Lark, grammar_name: str, exc: UnexpectedInput, text: str, file: str, what: str) -> Diagnostic:
    line = getattr(exc, "line", 1) or 1
    column = getattr(exc, "column", 1) or 1
    if isinstance(exc, UnexpectedToken) and exc.token.type == "$END":
        line, column = _end_position(text)
    expected: set[str] = set()
    if isinstance(exc, UnexpectedToken):
        expected = set(exc.accepts or exc.expected)
    elif isinstance(exc, UnexpectedCharacters):
        expected = set(exc.allowed or ())
    elif isinstance(exc, UnexpectedEOF):
        expected = set(exc.expected)
        line, column = _end_position(text)
    words = expected_words(parser, expected)
    hint = None
    if isinstance(exc, UnexpectedToken) and exc.token.type != "$END":
        token: Token = exc.token
        found = f"'{token.value}'" if token.value.strip() else "a line break"
        end_col = column + len(token.value) if token.value and "\n" not in token.value else None
        span = Span(file, line, column, line, end_col)
        kw = [w.strip("'") for w in words if w.startswith("'")]
        message = f"unexpected {found}; expected {join_alternatives(words)}" if words else f"unexpected {found}"
        misspelt = _misspelt_word_before(text, exc.pos_in_stream, keywords(grammar_name))
        if misspelt is not None:
            word, pos, suggestion = misspelt
            wline = text.count("\n", 0, pos) + 1
            wcol = pos - (text.rfind("\n", 0, pos) + 1) + 1
            return Diagnostic(f"'{word}' is not a word amarlc knows here (the sentence cannot go on at {found})",
                              Span(file, wline, wcol, wline, wcol + len(word)), "error", suggestion, "E-syntax")
        wants_name = any(n in expected for n in ("NAME", "WORD"))
        if token.type not in ("NAME", "WORD") and token.value.lower() in keywords(grammar_name) and (
                wants_name or grammar_name == "domain"):
            hint = f"'{token.value}' is a keyword and cannot be used as a name"
        elif kw:
            hint = did_you_mean(token.value, kw)
    elif isinstance(exc, UnexpectedCharacters):
        ch = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else ""
        span = Span(file, line, column, line, column + 1)
        shown = repr(ch) if ch.strip() else "a blank"
        message = f"unexpected character {shown}"
        if words:
            message += f"; expected {join_alternatives(words)}"
        # a misspelt keyword lexes as a sequence of odd characters; suggest from the word at point
        word = _word_at(text, exc.pos_in_stream)
        if word:
            hint = did_you_mean(word, [w.strip("'") for w in words if w.startswith("'")])
    else:
        span = Span(file, line, column)
        message = f"the {what} ends too early" + (f"; expected {join_alternatives(words)}" if words else "")
    if isinstance(exc, UnexpectedToken) and exc.token.type == "$END":
        span = Span(file, line, column)
        message = f"the {what} ends too early" + (f"; expected {join_alternatives(words)}" if words else "")
    return Diagnostic(message, span, "error", hint, "E-syntax")


def _misspelt_word_before(text: str, pos: int, vocabulary: frozenset[str]):
    """A word earlier on the error's line that is a near miss of a keyword ('Minimse', 'shal')."""
    import difflib
    import re

    start = text.rfind("\n", 0, pos) + 1
    for m in reversed(list(re.finditer(r"[A-Za-z_][A-Za-z0-9_]*", text[start:pos]))):
        word = m.group(0)
        low = word.lower()
        if low in vocabulary or len(low) < 4:
            continue
        close = difflib.get_close_matches(low, sorted(vocabulary), n=1, cutoff=0.8)
        if close:
            return word, start + m.start(), f"did you mean '{close[0]}'?"
    return None


def _word_at(text: str, pos: int) -> str:
    start = pos
    while start > 0 and (text[start - 1].isalnum() or text[start - 1] == "_"):
        start -= 1
    end = pos
    while end < len(text) and (text[end].isalnum() or text[end] == "_"):
        end += 1
    return text[start:end]


def _end_position(text: str) -> tuple[int, int]:
    stripped = text.rstrip()
    lines = stripped.splitlines() or [""]
    return len(lines), len(lines[-1]) + 1


def span_of(node: Tree | Token, file: str) -> Span:
    """The source span of a parse-tree node or token."""
    if isinstance(node, Token):
        end_col = node.end_column if node.end_line == node.line else None
        return Span(file, node.line or 1, node.column or 1, node.end_line, end_col)
    meta = node.meta
    if getattr(meta, "empty", True):
        return Span(file, 1, 1)
    end_col = meta.end_column if meta.end_line == meta.line else None
    return Span(file, meta.line, meta.column, meta.end_line, end_col)
