"""One diagnostic type, one error hierarchy and one renderer, shared by every stage, the CLI and the
language server.

Every mistake a user can make is an `AmarlcError` carrying one or more `Diagnostic`s, each with a code
from `amarlc.codes` (exit code 2). Anything else that escapes is amarlc's own fault: `InternalError`
(Storm failed on a generated model, an invariant broke) or any other exception, reported as an
internal error with exit code 3.
"""

from __future__ import annotations

import difflib
import errno
import os
import re
import stat
import unicodedata
from dataclasses import dataclass, field, replace
from enum import StrEnum
from pathlib import Path
from typing import Iterable, Sequence

from amarlc.codes import CODES


@dataclass(frozen=True)
class Span:
    """A region of a source file; lines and columns are 1-based, end column exclusive."""

    file: str
    line: int
    column: int
    end_line: int | None = None
    end_column: int | None = None

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"



class Severity(StrEnum):
    """An error stops the reading (exit 2, nothing written); a warning is said and the work goes on. A StrEnum:
    it compares equal to, and prints as, its name in the documents ("error", "warning")."""

    ERROR = "error"
    WARNING = "warning"


@dataclass(frozen=True)
class Diagnostic:
    """What went wrong, where, and what the user can do about it."""

    message: str
    span: Span | None = None
    severity: Severity = Severity.ERROR
    hint: str | None = None
    code: str = ""  # one of amarlc.codes.CODES; required
    notes: tuple[str, ...] = ()
    # the source line at `span` as the reading that read the file saw it (SourceLines.quote); None: not quoted
    quote: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "severity", Severity(self.severity))  # from a document: the member of its name
        if self.code not in CODES:
            raise ValueError(f"diagnostic without a registered code: {self.code!r} ({self.message})")
        if (self.severity == Severity.WARNING) != self.code.startswith("W"):
            raise ValueError(f"{self.severity} with code {self.code}")


class AmarlcError(Exception):
    """The user's input or request is wrong (exit code 2). Carries one or more diagnostics."""

    exit_code = 2

    def __init__(self, diagnostics: Diagnostic | Sequence[Diagnostic]):
        if isinstance(diagnostics, Diagnostic):
            diagnostics = [diagnostics]
        self.diagnostics: list[Diagnostic] = list(diagnostics)
        super().__init__("; ".join(d.message for d in self.diagnostics))

    def rendered(self) -> str:
        """The diagnostics as the command line prints them: `file:line:column: error[E0201]: ...`, the line, a
        caret, the hint."""
        return render_all(self.diagnostics)

    @classmethod
    def of(cls, message: str, code: str, span: Span | None = None, hint: str | None = None):
        """One error diagnostic as an exception of this class."""
        return cls(Diagnostic(message, span, Severity.ERROR, hint, code))


class UserError(AmarlcError):
    """An AmarlcError said in one sentence with no location (a run folder, a mask file, an option); each
    subclass has its code."""

    code = "E0004"

    def __init__(self, message: str, hint: str | None = None):
        super().__init__(Diagnostic(message, None, Severity.ERROR, hint, self.code))


class InternalError(Exception):
    """Storm failed on a model amarlc generated, or an internal invariant broke (exit code 3, E0901)."""

    exit_code = 3
    code = "E0901"


class UnsupportedError(Exception):
    """A construct a translation or an engine does not take; the message says why. Caught where there is
    another way: the front end reports it as a located error, the verification stage leaves the requirement to
    Storm (the search engine cannot answer it)."""


def error(message: str, span: Span | None = None, hint: str | None = None, *, code: str) -> AmarlcError:
    return AmarlcError(Diagnostic(message, span, Severity.ERROR, hint, code))


@dataclass
class Collector:
    """Collects diagnostics so a run reports every mistake, not only the first."""

    diagnostics: list[Diagnostic] = field(default_factory=list)
    limit: int = 50

    def error(self, message: str, span: Span | None = None, hint: str | None = None, *, code: str) -> None:
        self.diagnostics.append(Diagnostic(message, span, Severity.ERROR, hint, code))

    def warning(self, message: str, span: Span | None = None, hint: str | None = None, *, code: str) -> None:
        self.diagnostics.append(Diagnostic(message, span, Severity.WARNING, hint, code))

    def extend(self, diags: Iterable[Diagnostic]) -> None:
        self.diagnostics.extend(diags)

    @property
    def errors(self) -> list[Diagnostic]:
        return [d for d in self.diagnostics if d.severity == Severity.ERROR]

    @property
    def warnings(self) -> list[Diagnostic]:
        return [d for d in self.diagnostics if d.severity == Severity.WARNING]

    def raise_if_errors(self) -> None:
        if self.errors:
            raise AmarlcError(self.diagnostics)


def did_you_mean(name: str, candidates: Iterable[str]) -> str | None:
    """A hint naming the closest known name, or None when nothing is close."""
    pool = sorted(set(candidates))
    matches = difflib.get_close_matches(name, pool, n=1, cutoff=0.6)
    if not matches:
        lowered = {c.lower(): c for c in pool}
        matches = [lowered[m] for m in difflib.get_close_matches(name.lower(), list(lowered), n=1, cutoff=0.6)]
    if not matches:  # short names (r9 for r0): one substitution, insertion or deletion away
        matches = [c for c in pool if _one_edit(name.lower(), c.lower())][:1]
    return f"did you mean '{matches[0]}'?" if matches else None


def _one_edit(a: str, b: str) -> bool:
    if a == b or abs(len(a) - len(b)) > 1 or min(len(a), len(b)) < 2:  # 'x' is one edit from any letter
        return False
    if len(a) == len(b):
        return sum(x != y for x, y in zip(a, b)) == 1
    if len(a) > len(b):
        a, b = b, a
    return any(b[:i] + b[i + 1:] == a for i in range(len(b)))


def unknown(kind: str, name: str, span: Span | None, candidates: Iterable[str], code: str) -> Diagnostic:
    pool = sorted(set(candidates))
    hint = did_you_mean(name, pool)
    if hint is None and pool:
        shown = ", ".join(pool[:8]) + (", ..." if len(pool) > 8 else "")
        hint = f"known {kind}s: {shown}"
    elif hint is None:
        hint = f"no {kind} is declared"
    return Diagnostic(f"unknown {kind} '{name}'", span, Severity.ERROR, hint, code)


# --- reading the user's files ------------------------------------------------------------------------------

# the largest mission, domain, map or matrix file amarlc reads (a 100,000-line domain is about 4 MiB)
MAX_SOURCE_BYTES = 8 << 20
# the largest model file (`uses model`) amarlc hands to Storm
MAX_MODEL_BYTES = 256 << 20


# Unicode categories that must not reach a generated file or a terminal: control characters, format characters
# (a bidirectional override), line and paragraph separators, surrogates and private-use characters
_HIDDEN = frozenset(("Cc", "Cf", "Zl", "Zp", "Cs", "Co"))


def unprintable(text: str) -> str | None:
    """The first character of text in one of the _HIDDEN categories, or None."""
    for ch in text:
        if unicodedata.category(ch) in _HIDDEN:
            return ch
    return None


def printable(text: str, width: int = 120) -> str:
    """Text for a message: hidden characters escaped (\\n, \\x1b, \\u202e), cut to `width`."""
    if unprintable(text) is not None:
        text = "".join(ascii(ch)[1:-1] if unicodedata.category(ch) in _HIDDEN else ch for ch in text)
    return text if len(text) <= width else text[:width - 20] + f"... ({len(text)} characters)"


def char_name(ch: str) -> str:
    return f"U+{ord(ch):04X}" + (f" {unicodedata.name(ch)}" if unicodedata.name(ch, "") else "")


def path_problem(path: str) -> str | None:
    """Why a path cannot name an input file (NUL, control characters), or None."""
    if "\0" in path:
        return "its path contains a NUL character"
    bad = unprintable(path)
    if bad is not None:
        return f"its path contains the control character {char_name(bad)}"
    return None


def file_problem(path: str | Path, limit: int) -> tuple[str, str] | None:
    """(code, why) when `path` is not a regular file of at most `limit` bytes that can be opened, else None.
    Nothing is read and nothing blocks (a FIFO is seen for what it is)."""
    problem = path_problem(str(path))
    if problem is not None:
        return "E0002", problem
    try:
        info = os.stat(path)
    except FileNotFoundError:
        return "E0001", "not found"
    except OSError as exc:
        return "E0002", _os_reason(exc)
    return _kind_problem(info, limit)


def read_input(path: str | Path, what: str, span: Span | None, limit: int = MAX_SOURCE_BYTES) -> str | Diagnostic:
    """The text of one of the user's files, or the diagnostic saying why it cannot be read: not found, not a
    regular file (a folder, a device such as /dev/zero, a FIFO, which would block), larger than `limit` bytes,
    not UTF-8. Never reads more than `limit` bytes; a UTF-8 byte-order mark is dropped."""
    name = printable(str(path))
    problem = path_problem(str(path))
    if problem is not None:
        return Diagnostic(f"cannot read {what} '{name}': {problem}", span, Severity.ERROR, None, "E0002")
    try:  # O_NONBLOCK: opening a FIFO must not wait for a writer (it is refused below)
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        return Diagnostic(f"{what} '{name}' not found", span, Severity.ERROR, None, "E0001")
    except OSError as exc:
        return Diagnostic(f"cannot read {what} '{name}': {_os_reason(exc)}", span, Severity.ERROR, None, "E0002")
    data = b""
    try:
        found = _kind_problem(os.fstat(fd), limit)
        while found is None and len(data) <= limit:  # bounded even when the size said is wrong (/proc)
            chunk = os.read(fd, limit + 1 - len(data))
            if not chunk:
                break
            data += chunk
    except OSError as exc:
        found = ("E0002", _os_reason(exc))
    finally:
        os.close(fd)
    if found is None and len(data) > limit:
        found = ("E0002", f"it is larger than the {_size_words(limit)} amarlc reads")
    if found is not None:
        return Diagnostic(f"cannot read {what} '{name}': {found[1]}", span, Severity.ERROR, None, found[0])
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        return Diagnostic(f"cannot read {what} '{name}': it is not UTF-8 text (byte {exc.start + 1} is "
                          f"0x{data[exc.start]:02x})", span, Severity.ERROR, "save it as UTF-8", "E0002")
    return without_bom(text)


def without_bom(text: str) -> str:
    """A text without its UTF-8 byte-order mark (editors on Windows write one; it is not part of the text)."""
    return text[1:] if text.startswith("\ufeff") else text


def _kind_problem(info: os.stat_result, limit: int) -> tuple[str, str] | None:
    if stat.S_ISDIR(info.st_mode):
        return "E0002", "it is a folder, not a file"
    if not stat.S_ISREG(info.st_mode):
        kind = "a FIFO" if stat.S_ISFIFO(info.st_mode) else (
            "a device" if stat.S_ISCHR(info.st_mode) or stat.S_ISBLK(info.st_mode) else "not a regular file")
        return "E0002", f"it is {kind}, not a regular file"
    if info.st_size > limit:
        return "E0002", f"it is larger than the {_size_words(limit)} amarlc reads"
    return None


def _size_words(limit: int) -> str:
    return f"{limit >> 20} MiB" if limit >= 1 << 20 else f"{limit:,} bytes"


def _os_reason(exc: OSError) -> str:
    if exc.errno == errno.ENAMETOOLONG:
        return "its path is too long"
    return (exc.strerror or type(exc).__name__).lower()


def read_source(path, what: str, span: Span | None, diag: Collector, read=None) -> str | None:
    """The text of a file a domain imports, or None after reporting why it cannot be read. `read(path, what,
    span)` gives a file's text or the diagnostic why not (None: `read_input`, the file on disk)."""
    text = (read or read_input)(path, what, span)
    if isinstance(text, Diagnostic):
        diag.diagnostics.append(text)
        return None
    return text


# --- rendering ----------------------------------------------------------------


class SourceLines:
    """The lines of the files one reading read as amarlc's inputs, by path: the only lines its diagnostics quote.

    Each reading keeps its own (a mission's, with its domain's, maps' and matrices'), so nothing is kept
    process-wide: a long-lived language server holds only what its current readings read. A file read again that
    is not (or no longer) one of amarlc's inputs is forgotten, and a reading that reads another one takes its
    record over in order (`update`), as if it had read that file itself. Lines are counted at "\\n" only, as Lark
    counts them."""

    def __init__(self) -> None:
        self._lines: dict[str, list[str] | None] = {}  # None: read and forgotten (not an amarlc input)

    def remember(self, file: str, text: str) -> None:
        """A file that parsed as an amarlc input (or that the user named): diagnostics may quote its lines."""
        self._lines[file] = text.split("\n")

    def forget(self, file: str) -> None:
        """A file read again that is not (or no longer) one of amarlc's inputs: its lines are not quoted."""
        self._lines[file] = None

    def quotes(self, file: str) -> bool:
        """Whether diagnostics in `file` are quoted (it was read, as one of amarlc's inputs)."""
        return self._lines.get(file) is not None

    def words(self) -> frozenset[str]:
        """Every name-like word of the files recorded (what a domain in error declares, even in its broken
        statements)."""
        return frozenset(w for lines in self._lines.values() if lines is not None for line in lines
                         for w in re.findall(r"[A-Za-z_][A-Za-z0-9_-]*", line))

    def update(self, other: SourceLines) -> None:
        """What another reading recorded, after what this one did."""
        self._lines.update(other._lines)

    def line(self, span: Span) -> str | None:
        lines = self._lines.get(span.file)
        if lines is not None and 1 <= span.line <= len(lines):
            return lines[span.line - 1].rstrip("\r")
        return None

    def quote(self, diagnostics: Iterable[Diagnostic]) -> tuple[Diagnostic, ...]:
        """The diagnostics with the source line at their span (one already quoted, or outside these files, as it
        is)."""
        out = []
        for d in diagnostics:
            if d.quote is None and d.span is not None:
                line = self.line(d.span)
                if line is not None:
                    d = replace(d, quote=line)
            out.append(d)
        return tuple(out)


NO_LINES = SourceLines()  # nothing is quoted (a value made without reading a file)


_LINE_WIDTH = 160  # the most of a source line a diagnostic quotes


def render(diag: Diagnostic) -> str:
    """file:line:col: severity[code]: message, the source line with a caret (the line the reading quoted:
    `Diagnostic.quote`), then the hint. Control characters from the user's files (in a path, a name, a quoted line)
    are shown escaped, never sent to the terminal."""
    head = f"{printable(str(diag.span), 10**6)}: " if diag.span else ""
    out = [f"{head}{diag.severity}[{diag.code}]: {printable(diag.message, 10**6)}"]
    if diag.span is not None:
        line = diag.quote
        if line is not None:
            gutter = f"{diag.span.line:>4} | "
            column = diag.span.column
            width = 1
            if diag.span.end_line == diag.span.line and diag.span.end_column:
                width = max(1, diag.span.end_column - column)
            width = min(width, max(1, len(line) - column + 1))
            if len(line) > _LINE_WIDTH:  # a long line: the part around the caret
                start = max(0, min(column - 1 - _LINE_WIDTH // 4, len(line) - _LINE_WIDTH))
                cut = line[start:start + _LINE_WIDTH]
                line = ("..." if start else "") + cut + ("..." if start + _LINE_WIDTH < len(line) else "")
                column += (3 if start else 0) - start
                width = min(width, len(line) - column + 1)
            shown = "".join("\ufffd" if ch != "\t" and unicodedata.category(ch) in _HIDDEN else ch for ch in line)
            out.append(gutter + shown.expandtabs(1))
            out.append(" " * (len(gutter) - 2) + "| " + " " * (column - 1) + "^" * width)
    for note in diag.notes:
        out.append(f"  note: {printable(note, 10**6)}")
    if diag.hint:
        out.append(f"  hint: {printable(diag.hint, 10**6)}")
    return "\n".join(out)


def render_all(diags: Sequence[Diagnostic], limit: int = 20) -> str:
    shown = list(diags)[:limit]
    text = "\n".join(render(d) for d in shown)
    if len(diags) > limit:
        text += f"\n... and {len(diags) - limit} more"
    return text
