"""Lark front end: loads the shipped grammars, parses with recovery at statement boundaries, and turns
parse failures into plain-English diagnostics.

`parse` stops at the first error (small files: matrices, map legends). `parse_recovering` reports a
syntax error in one statement and goes on with the next, so that an editor sees every independent
mistake of a mission or domain; the statements that parsed come back as one tree whose positions are
those of the whole file. Its steps are public (`cut` a file into parts at statement boundaries, `parse_part`,
`first_error`), so that the mission reader (`amarlc.front.reader`) runs the same recovery part by part and keeps
the parts that did not change.

Which files a diagnostic may quote is recorded in the reading's `SourceLines` (`lines`), never process-wide.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from functools import lru_cache
from typing import Iterator

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from amarlc.diagnostics import AmarlcError, Diagnostic, Severity, SourceLines, Span, did_you_mean
from amarlc.front import tables
from amarlc.resources import data_file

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
    "_IS_TRUE": "'is true'",
    "_IS_REACHED": "'is reached'",
    "STATE": "a state (damaged, collected, complete, over)",
    "STATE_NC": "a state (damaged, complete, over)",
    "EXTREMUM": "'maximum', 'minimum', 'most' or 'least'",
    "DIRECTION": "'minimise' or 'maximise'",
    "EXPR": "an expression over the model's variables",
    "DECIMAL": "a number",
    "FUNCTION": "a function such as min(a, b)",
    "SYMBOL": "a map symbol in quotes, like \"#\"",
    "QMARK": "'?'",
    "LBRACE": "'{'",
    "RBRACE": "'}'",
    "EQUAL": "'='",
    "MORETHAN": "'>'",
    "LESSTHAN": "'<'",
    "$END": "the end of the file",
}


# the start rules of each grammar: the whole file, then (for recovery) what may follow its first part
START_RULES = {"mission": ["start", "statements"], "domain": ["start"], "matrix": ["start"],
               "maplegend": ["start"], "expression": ["start"]}

# How deep conditions may nest in one requirement (not, and, or, parentheses around them), and expressions in
# braces: the stages after the parser walk these trees recursively, and Storm's parser overflows its stack
# on a few thousand levels.
MAX_NESTING = 100
# The most lines a mission, domain, matrix or map legend may have: Lark parses about 3,000 lines a second, so a
# file of this size takes seconds and a longer one is refused before it is parsed (a large world is a map).
MAX_LINES = 20_000
# ... and the most characters (Lark's time is in its tokens: a 2.3 MB mission of 193 long lines took over 10 s)
MAX_CHARACTERS = 1 << 20


@lru_cache(maxsize=None)
def grammar(name: str) -> Lark:
    """The LALR parser for grammars/<name>.lark."""
    text = data_file("grammars", f"{name}.lark")
    # tables.py keeps the built parser between runs (built once, about 2 s for the mission grammar)
    return tables.parser(text, parser="lalr", lexer="contextual", propagate_positions=True,
                         maybe_placeholders=False, start=START_RULES.get(name, ["start"]))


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


def parse(grammar_name: str, text: str, file: str, what: str = "file", lines: SourceLines | None = None) -> Tree:
    """Parse text; on failure raise AmarlcError saying, in words, what could have come next. The file's lines
    are quoted by diagnostics only when it parsed (it is then one of amarlc's inputs, not some other file a
    domain named): recorded in `lines`, the reading's."""
    parser = grammar(grammar_name)
    refused = too_long(text, file, what)
    if refused is not None:
        _record(lines, file, None)
        raise AmarlcError(refused)
    try:
        tree = parser.parse(text, start="start")
    except UnexpectedInput as exc:
        _record(lines, file, None)
        d = syntax_diagnostic(parser, grammar_name, exc, text, file, what)
        raise AmarlcError(_opaque(d, what) if _at_first_token(exc, text) else d) from None
    _record(lines, file, text)
    return tree


def _record(lines: SourceLines | None, file: str, text: str | None) -> None:
    """Record in the reading's lines that `file` may be quoted (its text) or may not (None)."""
    if lines is None:
        return
    if text is None:
        lines.forget(file)
    else:
        lines.remember(file, text)


def too_long(text: str, file: str, what: str) -> Diagnostic | None:
    """The error for a file of more than MAX_LINES lines or MAX_CHARACTERS characters (located where it passes
    the limit), or None."""
    hint = "give a large world as a map (docs/limits.md), or split the mission"
    if len(text) > MAX_CHARACTERS:
        line = text.count("\n", 0, MAX_CHARACTERS) + 1
        column = MAX_CHARACTERS - (text.rfind("\n", 0, MAX_CHARACTERS) + 1) + 1
        if line <= MAX_LINES:
            return Diagnostic(f"the {what} has more than {MAX_CHARACTERS:,} characters, the most amarlc reads in "
                              "one", Span(file, line, column), Severity.ERROR, hint, "E0002")
    if text.count("\n", 0, len(text) - 1) < MAX_LINES:
        return None
    return Diagnostic(f"the {what} has more than {MAX_LINES:,} lines, the most amarlc reads in one", Span(
        file, MAX_LINES + 1, 1), Severity.ERROR, hint, "E0002")


def _at_first_token(exc: UnexpectedInput, text: str) -> bool:
    """Whether parsing failed on the file's first token (after blanks and comments): then nothing shows that
    the file is one of amarlc's inputs, and the error must not quote it."""
    first = _LEADING.match(text).end()
    return error_offset(exc, text) <= first


_LEADING = re.compile(r"(?:\s+|(?:#|//)[^\n]*)*")


def _opaque(d: Diagnostic, what: str) -> Diagnostic:
    """A syntax error in a file that is perhaps not an amarlc input at all (`uses "/etc/shadow"`): located, but
    without the text found there, which could be anything."""
    expected = d.message.split("; expected ", 1)
    hint = f"it should start with {expected[1]}" if len(expected) == 2 else None
    return Diagnostic(f"this is not a {what} amarlc reads: it does not start with a statement of one", d.span,
                      Severity.ERROR, hint, d.code)


@dataclass(frozen=True)
class Parsed:
    """The statements of a file that parsed (one tree, positions as in the whole file) and the syntax
    errors of the others."""

    tree: Tree
    diagnostics: tuple[Diagnostic, ...]


# where a statement may start: a requirement ID ("R1:") at the start of a line, or a domain keyword
BOUNDARIES = {
    "mission": re.compile(r"^[ \t]*[A-Za-z][A-Za-z0-9_]*[ \t]*:", re.M),
    "domain": re.compile(r"^[ \t]*(?:domain|locations?|kind|zone|costs?|agents?|route|flags?|routes)\b",
                         re.M | re.I),
}


@dataclass(frozen=True)
class Part:
    """One part of a file as cut for recovery: its text, where it starts, and the rule it is parsed with."""

    text: str
    start: int  # character offset in the file
    line: int  # lines before it in the file
    rule: str  # the grammar's first start rule for the first part (a mission's header), its last for the others

    @property
    def end(self) -> int:
        return self.start + len(self.text)


def cut(grammar_name: str, text: str) -> list[Part]:
    """The file cut at statement boundaries (a line starting with a requirement ID, or with a domain keyword);
    lines are counted as the parts go, so that cutting stays linear in the file."""
    cuts = [m.start() for m in BOUNDARIES[grammar_name].finditer(text)]
    cuts = [0] + [c for c in cuts if c > 0] + [len(text)]
    starts = START_RULES[grammar_name]
    out = []
    line = 0
    for k, (a, b) in enumerate(zip(cuts, cuts[1:])):
        out.append(Part(text[a:b], a, line, starts[0] if k == 0 else starts[-1]))
        line += text.count("\n", a, b)
    return out


def parse_part(grammar_name: str, part: Part, file: str) -> Tree | Diagnostic:
    """A part parsed on its own, positions relative to its first line; or its syntax error, positions relative
    too (reported when it comes after the file's first error)."""
    parser = grammar(grammar_name)
    try:
        return parser.parse(part.text, start=part.rule)
    except UnexpectedInput as exc:
        what = "requirement" if grammar_name == "mission" else "statement"
        return syntax_diagnostic(parser, grammar_name, exc, part.text, file, what)


def first_error(grammar_name: str, text: str, parts: list[Part], k: int, file: str,
                what: str) -> tuple[Diagnostic, int] | None:
    """What parsing the whole file reports, and where (an offset in the file), when every part before part k
    parses on its own and part k does not: the parser run from part k, over as many parts as it reads before it
    stops. None when the rest of the file parses after all (a statement runs over a boundary)."""
    parser = grammar(grammar_name)
    start = parts[k].start
    pad = "\n" * parts[k].line
    j = k + 1
    while True:
        end = parts[j].start if j < len(parts) else len(text)
        chunk = pad + text[start:end]
        try:
            parser.parse(chunk, start=parts[k].rule)
        except UnexpectedInput as exc:
            at = error_offset(exc, chunk)
            if at >= len(chunk) and end < len(text):
                j += 1  # stopped at the end of what it was given: the next part may go on
                continue
            diag = syntax_diagnostic(parser, grammar_name, exc, chunk, file, what)
            return diag, (len(text) if at >= len(chunk) else at - len(pad) + start)
        if end >= len(text):
            return None
        j += 1


def holds_error(part: Part, at: int, text: str) -> bool:
    """Whether the file's first error (at offset `at`; the file's length: at its end) lies in this part."""
    return part.start <= at < part.end or (at >= len(text) and part.end == len(text))


def parse_recovering(grammar_name: str, text: str, file: str, what: str = "file", explicit: bool = True,
                     lines: SourceLines | None = None) -> Parsed:
    """Parse text, reporting a syntax error per statement instead of stopping at the first.

    The first error is exactly what `parse` reports. The file is then cut at statement boundaries (a
    line starting with a requirement ID, or with a domain keyword) and every part after the one holding
    that error is parsed on its own, so later mistakes are reported too and later statements still
    reach the builders. Parts before the error are kept when they parse on their own.

    `explicit`: the user named this file (a mission on the command line, a buffer in an editor), so
    diagnostics quote its lines; a file another file names is quoted only when some statement of it parsed
    (a `uses "/etc/shadow"` must not print the first line of that file). Recorded in `lines`, the reading's."""
    parser = grammar(grammar_name)
    refused = too_long(text, file, what)
    if refused is not None:
        _record(lines, file, None)
        return Parsed(Tree("start", []), (refused,))
    try:
        tree = parser.parse(text, start="start")
    except UnexpectedInput as exc:
        first = syntax_diagnostic(parser, grammar_name, exc, text, file, what)
        at = error_offset(exc, text)
        exc_first = exc
    else:
        _record(lines, file, text)
        return Parsed(tree, ())
    children: list = []
    diagnostics = [first]
    for part in cut(grammar_name, text):
        if holds_error(part, at, text):
            continue  # the part holding the first error: already reported
        parsed = parse_part(grammar_name, part, file)
        if isinstance(parsed, Diagnostic):
            if part.start > at:
                diagnostics.append(_shifted(parsed, part.line))
            continue
        _shift_positions(parsed, part.line, part.start)
        children.extend(parsed.children)
    if explicit or children or not _at_first_token(exc_first, text):
        _record(lines, file, text)
        return Parsed(Tree("start", children), tuple(diagnostics))
    _record(lines, file, None)
    return Parsed(Tree("start", children), (_opaque(first, what),))


def error_offset(exc: UnexpectedInput, text: str) -> int:
    """Where a parse failed, as an offset in the text parsed (its length: at its end)."""
    if isinstance(exc, UnexpectedEOF) or (isinstance(exc, UnexpectedToken) and exc.token.type == "$END"):
        return len(text)
    pos = getattr(exc, "pos_in_stream", None)
    return len(text) if pos is None else pos


def _shifted(d: Diagnostic, lines: int) -> Diagnostic:
    if d.span is None or lines == 0:
        return d
    s = d.span
    span = Span(s.file, s.line + lines, s.column, None if s.end_line is None else s.end_line + lines, s.end_column)
    return dataclasses.replace(d, span=span)


def _shift_positions(tree: Tree, lines: int, chars: int) -> None:
    """Make a part's positions those of the whole file (the part starts at a line start, so columns hold)."""
    seen: set[int] = set()
    for node in tree.iter_subtrees():
        meta = node.meta
        if id(meta) not in seen and not getattr(meta, "empty", True):
            seen.add(id(meta))
            meta.line += lines
            meta.end_line += lines
            meta.start_pos += chars
            meta.end_pos += chars
        for tok in node.children:
            if isinstance(tok, Token) and id(tok) not in seen:
                seen.add(id(tok))
                if tok.line is not None:
                    tok.line += lines
                    tok.end_line += lines
                    tok.start_pos += chars
                    tok.end_pos += chars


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


def syntax_diagnostic(parser: Lark, grammar_name: str, exc: UnexpectedInput, text: str, file: str,
                      what: str) -> Diagnostic:
    """A parse failure in words: where, what was found, what could have come next, and a hint."""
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
    code = "E0101"
    if isinstance(exc, UnexpectedToken) and exc.token.type != "$END":
        token: Token = exc.token
        found = f"'{token.value}'" if token.value.strip() else "end of line"
        end_col = column + len(token.value) if token.value and "\n" not in token.value else None
        span = Span(file, line, column, line, end_col)
        kw = [w.strip("'") for w in words if w.startswith("'")]
        message = f"unexpected {found}; expected {join_alternatives(words)}" if words else f"unexpected {found}"
        special = _missing_value_or_colon(text, exc.pos_in_stream, token, words, expected, file)
        if special is not None:
            return special
        misspelt = _misspelt_word_before(text, exc.pos_in_stream, keywords(grammar_name))
        if misspelt is not None:
            word, pos, suggestion = misspelt
            wline = text.count("\n", 0, pos) + 1
            wcol = pos - (text.rfind("\n", 0, pos) + 1) + 1
            return Diagnostic(f"'{word}' is not a word amarlc knows here (the sentence cannot go on at {found})",
                              Span(file, wline, wcol, wline, wcol + len(word)), Severity.ERROR, suggestion, "E0103")
        wants_name = any(n in expected for n in ("NAME", "WORD"))
        if token.type not in ("NAME", "WORD") and token.value.lower() in keywords(grammar_name) and (
                wants_name or grammar_name == "domain"):
            hint = f"'{token.value}' is a keyword and cannot be used as a name"
        elif grammar_name == "mission" and token.value.lower() in ("never", "always") and set(kw) == {"be",
                                                                                             "eventually"}:
            hint = (f"after 'Whenever ...,' the reply says what eventually happens ('r1 shall eventually be at S "
                    f"within 3 steps'); for '{token.value.lower()}' from a point on, use a scope: 'After r1 is at "
                    f"A, r1 shall {token.value.lower()} be at S.'")
        elif kw:
            hint = did_you_mean(token.value, kw)
        if hint is None and grammar_name == "mission" and "a number" not in words \
                and _inside_requirement(text, exc.pos_in_stream):
            hint = REQUIREMENT_TEMPLATES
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
        code = "E0102"
    if isinstance(exc, UnexpectedToken) and exc.token.type == "$END":
        span = Span(file, line, column)
        message = f"the {what} ends too early" + (f"; expected {join_alternatives(words)}" if words else "")
        code = "E0102"
    return Diagnostic(message, span, Severity.ERROR, hint, code)


# the hint for a sentence the grammar does not take: what requirements read like, not a list of tokens
REQUIREMENT_TEMPLATES = ("requirements read like 'r1 shall never be at b.', 'r1 shall avoid the hot zone.', "
                         "'No robot shall ever be in a hot zone.', 'The probability that the mission is complete "
                         "within 40 steps shall be at least 0.9.' or 'Minimise the expected battery until the "
                         "mission is complete.' (docs/requirements.md lists every form)")


def _inside_requirement(text: str, pos: int) -> bool:
    """Whether pos lies in a requirement's sentence, after its 'ID:' (not in the mission's header)."""
    line_start = text.rfind("\n", 0, pos) + 1
    return re.match(r"[ \t]*[A-Za-z][A-Za-z0-9_]*[ \t]*:", text[line_start:pos]) is not None


def _missing_value_or_colon(text: str, pos: int, token: Token, words: list[str], expected: set[str],
                            file: str) -> Diagnostic | None:
    """Two mistakes Lark notices one token late: an attribute whose number is missing at the end of its
    line (blamed on the next line's first word otherwise), and a requirement ID without its colon."""
    stripped = text[:pos].rstrip()
    at_line_end = "\n" in text[len(stripped):pos] or (token.value or "").startswith(("\n", "\r"))
    if "a number" in words and at_line_end:  # the number is missing at the end of a line
        start = len(stripped)
        while start > 0 and (stripped[start - 1].isalnum() or stripped[start - 1] in "_-"):
            start -= 1
        word = stripped[start:]
        if word and not word[0].isdigit():
            wline = text.count("\n", 0, start) + 1
            wcol = start - (text.rfind("\n", 0, start) + 1) + 1
            return Diagnostic(f"'{word}' needs a number after it", Span(file, wline, wcol, wline, wcol + len(word)),
                              Severity.ERROR,
                              f"for example '{word} {'0.1' if word.lower() in ('risk', 'damage') else '3'}'", "E0101")
    if "REQ_ID" in expected and re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", token.value or ""):
        rest = text[pos + len(token.value):]
        line_rest = rest.split("\n", 1)[0]
        if line_rest[:1] in (" ", "\t") and line_rest.strip() and not line_rest.lstrip().startswith(":"):
            line = text.count("\n", 0, pos) + 1
            col = pos - (text.rfind("\n", 0, pos) + 1) + 1
            return Diagnostic(f"missing ':' after the requirement ID '{token.value}'",
                              Span(file, line, col, line, col + len(token.value)), Severity.ERROR,
                              f"write '{token.value}: {_shortened(line_rest.strip())}'", "E0101")
    return None


def _shortened(sentence: str, most: int = 80) -> str:
    """The sentence as it is, or cut at the last word boundary before `most` characters and ended with '...'
    (never in the middle of a word)."""
    if len(sentence) <= most:
        return sentence
    cut = sentence.rfind(" ", 0, most)
    return (sentence[:cut] if cut > 0 else sentence[:most]).rstrip() + " ..."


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
    """Line and column just after the last character that is not blank, lines counted at "\\n" as Lark counts
    them (not at form feeds, vertical tabs or line separators, where str.splitlines breaks)."""
    end = len(text.rstrip(" \t\f\r\n"))
    start = text.rfind("\n", 0, end) + 1
    return text.count("\n", 0, end) + 1, end - start + 1


def too_deep(tree: Tree, rules: frozenset[str], limit: int = MAX_NESTING) -> Tree | None:
    """The first node (in file order) that nests more than `limit` nodes of `rules` below `tree`, or None;
    walked with an explicit stack, so any depth the parser accepted can be checked."""
    todo: list[tuple[Tree, int]] = [(tree, 0)]
    while todo:
        node, depth = todo.pop()
        if node.data in rules:
            depth += 1
            if depth > limit:
                return node
        todo.extend((c, depth) for c in reversed(node.children) if isinstance(c, Tree))
    return None


def tokens(tree: Tree) -> Iterator[Token]:
    """Every token of a tree, in file order, with an explicit stack (Lark's scan_values recurses)."""
    todo: list[Tree | Token] = [tree]
    while todo:
        node = todo.pop()
        if isinstance(node, Token):
            yield node
        elif isinstance(node, Tree):
            todo.extend(reversed(node.children))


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
