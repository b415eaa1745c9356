"""The layout of missions and domains, shared by `amarlc fmt` and the language server.

Formatting only moves whitespace, and only where the grammars ignore it: one space between words, none
before `,` `.` `?` `:` and one after `,` and `:`; spaces around `->`, `<->`, `*`, `/`; statements and
requirements start at the left margin, their continuation lines are indented by four spaces; at most one
blank line in a row; no trailing spaces; one newline at the end. Strings, `{...}` expressions, PCTL formulas
and comments are kept as written (a comment after code keeps its column when it can). Formatting is
idempotent, and `format_text` refuses (returns None) when the result would not read as the original does, and
when the file does not parse: a broken line cannot be told from a continuation (`amarlc fmt` then reports the
file's syntax errors, located, and changes nothing).
ASCII maps are not formatted: their spaces are walls.
"""

from __future__ import annotations

import re

from amarlc.front.syntax import BOUNDARIES, parse_recovering

_CONTINUATION = " " * 4
_PCTL = re.compile(r"^[A-Za-z][A-Za-z0-9_]*\s*:\s*PCTL\b", re.I)


def syntax_errors(kind: str, text: str, file: str) -> tuple:
    """The file's syntax errors (Diagnostics located in `file`), as `amarlc check` reports them; () when it
    parses. A file with syntax errors is not formatted."""
    return parse_recovering("mission" if kind == "mission" else "domain", text, file).diagnostics


def format_text(kind: str, text: str) -> str | None:
    """The formatted text of a mission ("mission") or domain ("domain") file; None when it cannot be formatted
    safely (it does not parse, or the result would differ in more than whitespace, or parse differently)."""
    if syntax_errors(kind, text, "<format>"):
        return None
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    out: list[str] = []
    blank = 0
    in_statement = False
    for raw in lines:
        stripped = raw.strip()
        if not stripped:
            blank += 1
            continue
        if out and blank:
            out.append("")
        blank = 0
        if stripped.startswith(("#", "//")):
            out.append(stripped)
            continue
        starts = _starts_statement(kind, stripped)
        if kind == "mission" and _PCTL.match(stripped):
            rid, _, rest = stripped.partition(":")
            out.append(f"{rid.strip()}: {rest.strip()}")
            in_statement = False
            continue
        body = _format_line(kind, stripped)
        out.append(body if starts or not in_statement else _CONTINUATION + body)
        in_statement = True
    result = "\n".join(out) + ("\n" if out else "")
    return result if _same_reading(kind, text, result) else None


def _starts_statement(kind: str, line: str) -> bool:
    if kind == "mission":
        return bool(BOUNDARIES["mission"].match(line)) or line.lower().startswith("mission")
    return bool(BOUNDARIES["domain"].match(line))


def _format_line(kind: str, line: str) -> str:
    """One line: code between strings, expressions and a trailing comment normalised; those kept as written."""
    pieces: list[tuple[str, str]] = []  # (what, text): code | keep | comment
    i = 0
    code_start = 0
    comment_gap = None
    while i < len(line):
        ch = line[i]
        if ch == '"':
            end = line.find('"', i + 1)
            end = len(line) if end < 0 else end + 1
            pieces.append(("code", line[code_start:i]))
            pieces.append(("keep", line[i:end]))
            i = code_start = end
            continue
        if ch == "{" and kind == "mission":
            end = line.find("}", i + 1)
            end = len(line) if end < 0 else end + 1
            pieces.append(("code", line[code_start:i]))
            pieces.append(("keep", line[i:end]))
            i = code_start = end
            continue
        if ch == "#" or line.startswith("//", i):
            before = line[code_start:i]
            comment_gap = i  # the comment's column in the line as written
            pieces.append(("code", before))
            pieces.append(("comment", line[i:].rstrip()))
            code_start = i = len(line)
            break
        i += 1
    if code_start < len(line):
        pieces.append(("code", line[code_start:]))
    text = ""
    for what, piece in pieces:
        if what == "code":
            text += _format_code(kind, piece, at_start=not text)
        elif what == "keep":
            text = _join(text, piece)
        else:
            code = text.rstrip()
            if not code:
                text = piece
            else:
                column = comment_gap if comment_gap is not None else 0
                text = code + " " * max(1, column - len(code)) + piece
    return text.rstrip()


def _join(text: str, piece: str) -> str:
    """A kept piece (a string, an expression) after normalised code: one space before it unless after '(' or
    at the start."""
    if not text or text.endswith((" ", "(", "[")):
        return text + piece
    return text + " " + piece if not text.endswith(("{",)) else text + piece


_SPACES = re.compile(r"[ \t]+")


def _format_code(kind: str, code: str, at_start: bool) -> str:
    """Whitespace inside code: single spaces, punctuation attached as the grammars' examples write it."""
    lead = "" if at_start else (" " if code[:1] in " \t" else "")
    trail = " " if code[-1:] in " \t" else ""
    s = _SPACES.sub(" ", code.strip())
    if not s:
        return lead if not at_start else ""
    if s[0] in ".?,:)]":
        lead = ""
    s = re.sub(r" ?, ?", ", ", s)
    s = re.sub(r" ?: ?", ": ", s)
    if kind == "mission":
        s = re.sub(r" ([.?])(?=$| )", r"\1", s)
        s = re.sub(r"\( ", "(", s)
        s = re.sub(r" \)", ")", s)
    else:
        s = re.sub(r" ?(<->|->) ?", r" \1 ", s)
        s = re.sub(r" ?([*/]) ?", r" \1 ", s)
        s = re.sub(r"\[ ?", "[", s)
        s = re.sub(r" ?\]", "]", s)
        s = re.sub(r"(\S)\[", r"\1 [", s)
    s = s.rstrip()
    if s.endswith(":") or s.endswith(","):
        trail = " "
    return lead + s + trail


def _same_reading(kind: str, before: str, after: str) -> bool:
    """Only whitespace moved, and the result has the same syntax errors as the original (none, usually)."""
    if "".join(before.split()) != "".join(after.split()):
        return False
    grammar_name = "mission" if kind == "mission" else "domain"
    was = parse_recovering(grammar_name, before, "<format>")
    now = parse_recovering(grammar_name, after, "<format>")
    return len(was.diagnostics) == len(now.diagnostics) and _shape(was.tree) == _shape(now.tree)


def _shape(tree) -> list[str]:
    """The tokens of a parse tree, in order (what the builders read)."""
    return [t.type + ":" + "".join(t.value.split()) for t in tree.scan_values(lambda v: hasattr(v, "type"))]
