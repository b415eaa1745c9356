"""amarlc's spans and diagnostics as the protocol's ranges and diagnostics.

amarlc counts lines and columns from 1, in characters, the end column exclusive; the protocol counts from 0,
in UTF-16 code units unless the client chose another encoding.
"""

from __future__ import annotations

import re
from pathlib import Path

from lsprotocol import types

from amarlc.diagnostics import Diagnostic, Severity, Span

SOURCE = "amarlc"
_WORD = re.compile(r"[A-Za-z0-9_'.%-]+")


class Lines:
    """A document's lines, to convert between amarlc's columns and the protocol's."""

    def __init__(self, text: str, encoding: str = types.PositionEncodingKind.Utf16):
        self.text = text
        self.lines = text.split("\n")
        self.encoding = encoding

    def line(self, index: int) -> str:
        """Line `index` (0-based) without its line break; '' past the end."""
        if 0 <= index < len(self.lines):
            return self.lines[index].rstrip("\r")
        return ""

    def _units(self, s: str) -> int:
        if self.encoding == types.PositionEncodingKind.Utf8:
            return len(s.encode("utf-8", "surrogatepass"))
        if self.encoding == types.PositionEncodingKind.Utf32:
            return len(s)
        return len(s.encode("utf-16-le", "surrogatepass")) // 2

    def position(self, line: int, column: int) -> types.Position:
        """amarlc's (line, column), 1-based, as a protocol position (clamped to the document)."""
        index = max(0, min(line - 1, len(self.lines) - 1))
        text = self.line(index)
        column = max(1, min(column, len(text) + 1))
        return types.Position(line=index, character=self._units(text[:column - 1]))

    def column(self, position: types.Position) -> tuple[int, int]:
        """A protocol position as amarlc's (line, column), 1-based (clamped to the document)."""
        index = max(0, min(position.line, len(self.lines) - 1))
        text = self.line(index)
        units = 0
        for i, ch in enumerate(text):
            if units >= position.character:
                return index + 1, i + 1
            units += self._units(ch)
        return index + 1, len(text) + 1

    def offset(self, position: types.Position) -> int:
        """A protocol position as an offset into the text."""
        line, column = self.column(position)
        return sum(len(s) + 1 for s in self.lines[:line - 1]) + column - 1

    def range(self, span: Span) -> types.Range:
        """A span's range; a span without an end covers the word at its start (or one character)."""
        start = self.position(span.line, span.column)
        if span.end_line is not None and span.end_column is not None:
            end = self.position(span.end_line, span.end_column)
            if (end.line, end.character) > (start.line, start.character):
                return types.Range(start=start, end=end)
        text = self.line(start.line)
        m = _WORD.match(text, max(0, span.column - 1))
        length = len(m.group(0)) if m else 1
        return types.Range(start=start, end=self.position(span.line, span.column + length))


def severity(d: Diagnostic) -> types.DiagnosticSeverity:
    return types.DiagnosticSeverity.Warning if d.severity == Severity.WARNING else types.DiagnosticSeverity.Error


def message(d: Diagnostic) -> str:
    """The message as the CLI prints it, with its notes and hint on the lines after."""
    parts = [d.message] + [f"note: {n}" for n in d.notes] + ([f"hint: {d.hint}"] if d.hint else [])
    return "\n".join(parts)


def diagnostic(d: Diagnostic, lines: Lines, data: dict | None = None) -> types.Diagnostic:
    span = d.span or Span("", 1, 1)
    return types.Diagnostic(range=lines.range(span), message=message(d), severity=severity(d), code=d.code,
                            source=SOURCE, data=data)


def uri_of(path: str | Path) -> str:
    return Path(path).absolute().as_uri()


def location(span: Span, lines: Lines) -> types.Location:
    return types.Location(uri=uri_of(span.file), range=lines.range(span))
