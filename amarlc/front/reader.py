"""The front end's reader: missions and domains from text, through a provider of files (`Sources`).

A `Sources` gives the text of a file (on disk, an editor's buffer, an in-memory revision) and, for a domain, a
`Domain` value already built for its path (an adaptation's revised domain, verified with no file written).
A `Reader` reads through one: the command line's reads each file afresh (`read_mission` is that reading of one
file on disk); the language server's keeps what it read (`keep=True`), so that a mission read again after an
edit re-parses and re-resolves only the requirements whose text changed. Both run the same steps:

1. the mission's text is cut at requirement IDs (`syntax.cut`) and each part parsed and typed on its own, with
   positions relative to its first line; the first error is what parsing the whole file reports
   (`syntax.first_error`), and every later part that does not parse adds its own, as `syntax.parse_recovering`
   reports them (when a statement runs over a boundary, the file is read as one part);
2. the header is resolved (`mission_builder.resolve_header`: the domain, read once per text, or the user's model,
   described once per file version);
3. each part's requirements are resolved against it (`resolve_requirements`, kept by the part's text while the
   domain or model stays the same) and moved to where the part is in the file;
4. the Mission is built from the header and the parts (`build_mission`), and every diagnostic gets the source
   line the reading saw (`SourceLines`: no process-wide state).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Callable, Mapping, Protocol

from lark import Tree

from amarlc.diagnostics import Diagnostic, Severity, SourceLines, Span, read_input, without_bom
from amarlc.front.domain import Domain
from amarlc.front.domain_builder import DomainResult, resolve_domain
from amarlc.front.mission import MissionResult, ModelDescriber, ModelInfo
from amarlc.front.mission_builder import (
    Against,
    Resolved,
    build_mission,
    resolve_header,
    resolve_requirements,
    shift_span,
    states_goal,
)
from amarlc.front.mission_syntax import Header, RequirementDecl, mission_file
from amarlc.front.syntax import Part, cut, first_error, holds_error, parse_part, too_long

# --- where texts come from ---------------------------------------------------------------------------------------


class Sources(Protocol):
    """Where the reader gets a file's text, and a domain already built for a path."""

    def text(self, path: Path, what: str, span: Span | None) -> str | Diagnostic:
        """The file's text, or the diagnostic saying why it cannot be read (`what`: "domain file", ...)."""

    def domain(self, path: Path) -> Domain | None:
        """A Domain value to use for the domain file `path` instead of reading it (None: read it)."""


class Disk:
    """The files on disk, read as amarlc reads a user's file (`diagnostics.read_input`: bounded, no FIFO)."""

    def text(self, path: Path, what: str, span: Span | None) -> str | Diagnostic:
        return read_input(path, what, span)

    def domain(self, path: Path) -> Domain | None:
        return None


DISK = Disk()


def _spelling(path: str | Path) -> str:
    """One spelling of a path (`folder/./x.domain` is `folder/x.domain`), as given keys and looked-up paths meet."""
    return os.path.normpath(str(path))


@dataclass(frozen=True)
class Texts:
    """Texts held in memory for some paths (an editor's buffers, a revision), the files of `under` for the rest.
    `texts`: by path, or a function of the path (None: not held)."""

    texts: Mapping[str, str] | Callable[[Path], str | None]
    under: Sources = DISK

    def text(self, path: Path, what: str, span: Span | None) -> str | Diagnostic:
        if callable(self.texts):
            held = self.texts(path)
        else:
            held = {_spelling(p): t for p, t in self.texts.items()}.get(_spelling(path))
        return without_bom(held) if held is not None else self.under.text(path, what, span)

    def domain(self, path: Path) -> Domain | None:
        return self.under.domain(path)


@dataclass(frozen=True)
class Domains:
    """Domain values given for some domain files (by path, as a mission's `uses` reaches them from the mission's
    folder: `MissionRead.domain_file`), `under` for the rest: a mission is then read against the value, with no
    file read or written for it."""

    domains: Mapping[str, Domain]
    under: Sources = DISK

    def text(self, path: Path, what: str, span: Span | None) -> str | Diagnostic:
        return self.under.text(path, what, span)

    def domain(self, path: Path) -> Domain | None:
        found = {_spelling(p): d for p, d in self.domains.items()}.get(_spelling(path))
        return found if found is not None else self.under.domain(path)


# --- what a reading gives --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MissionRead:
    """One reading of a mission: the result, the header that parsed, the requirements that parsed (positions as in
    the file, made when first asked for), the domain's reading when the mission uses a domain, and the domain file
    its header names (also when it could not be read)."""

    result: MissionResult
    header: Header | None
    _requirements: Callable[[], tuple[RequirementDecl, ...]] = field(repr=False, compare=False)
    domain: DomainResult | None = None
    domain_file: str | None = None

    @cached_property
    def requirements(self) -> tuple[RequirementDecl, ...]:
        return self._requirements()


@dataclass(frozen=True)
class _ParsedPart:
    """A part parsed on its own, positions relative to its first line: its typed syntax, or its syntax error."""

    error: Diagnostic | None
    header: Header | None = None
    decls: tuple[RequirementDecl, ...] = ()
    states_a_goal: bool = False


@dataclass
class _KeptDomain:
    """A domain file's text and its reading as a mission names it; as the user names it, once asked for."""

    text: str
    named: DomainResult
    explicit: DomainResult | None = None


class _Kept:
    """What a reader keeps of one mission file between readings: parts by text (parsed, resolved, and moved to
    the lines they were last at), the user's model's description, and what the resolutions were resolved
    against."""

    def __init__(self) -> None:
        self.parsed: dict[tuple[str, str], _ParsedPart] = {}
        self.resolved: dict[tuple[str, str], Resolved] = {}
        self.moved: dict[tuple[str, str, int], tuple[Resolved, Resolved]] = {}
        self.shifted: dict[tuple[str, str, int], tuple[RequirementDecl, ...]] = {}
        self.models: dict = {}
        self.against: tuple | None = None

    def resolving_against(self, against: Against) -> None:
        """Drop the resolutions when the domain or model they were resolved against changed."""
        s = against.setting
        domain = against.domain if against.domain is not None else against.domain_result  # compared by identity
        key = (domain, against.model, against.uses_model, s.model_type, s.model_labels, s.model_rewards)
        old = self.against
        if old is None or old[0] is not key[0] or old[1:] != key[1:]:
            self.resolved = {}
        self.against = key

    def prune(self, parts: list[Part]) -> None:
        """Keep only what this reading used, so that memory does not grow with the edits (once the caches hold
        four times what one reading needs)."""
        if len(self.parsed) + len(self.moved) <= 4 * len(parts) + 64:
            return
        used = {(p.rule, p.text) for p in parts}
        self.parsed = {k: v for k, v in self.parsed.items() if k in used}
        self.resolved = {k: v for k, v in self.resolved.items() if k in used}
        at = {(p.rule, p.text, p.line) for p in parts}
        self.shifted = {k: v for k, v in self.shifted.items() if k in at}
        self.moved = {k: v for k, v in self.moved.items() if k in at}


# --- the reader ------------------------------------------------------------------------------------------------


class Reader:
    """Reads missions and domains through `sources`. With `keep`, it keeps what it read for the next readings
    (domains by text, a mission's parts by text, a model's description per file version): the language server's
    reader, one per project; without, every reading starts afresh. Not thread-safe."""

    def __init__(self, sources: Sources = DISK, describe_model: ModelDescriber | None = None, keep: bool = False):
        self.sources = sources
        self.describe_model = describe_model
        self.keep = keep
        self._domains: dict[str, _KeptDomain] = {}
        self._missions: dict[str, _Kept] = {}

    def forget(self, path: str | Path) -> None:
        """A file changed (or closed): what was kept of it is dropped."""
        self._domains.pop(str(path), None)
        self._missions.pop(str(path), None)

    # --- domains ---------------------------------------------------------------------------------------------
    def domain(self, path: str | Path, text: str | None = None) -> DomainResult:
        """A domain file the user named (its lines quoted), as `read_domain` reads it, or the Domain value the
        sources give for it."""
        path = Path(path)
        given = self.sources.domain(path)
        if given is not None:
            return DomainResult(given, given.warnings, given.imports)
        if text is None:
            text = self.sources.text(path, "domain file", Span(str(path), 1, 1))
            if isinstance(text, Diagnostic):
                if text.code == "E0001":
                    text = Diagnostic("domain file not found", text.span, Severity.ERROR, None, "E0001")
                return DomainResult(None, (text,))
        return self._domain(path, without_bom(text), explicit=True)

    def _mission_domain(self, path: Path, span: Span) -> DomainResult | Diagnostic:
        """The domain a mission uses (not explicit: its lines are quoted only when some statement of it parsed),
        or why its file cannot be read."""
        given = self.sources.domain(path)
        if given is not None:
            return DomainResult(given, given.warnings, given.imports)
        text = self.sources.text(path, "domain file", span)
        if isinstance(text, Diagnostic):
            return text
        return self._domain(path, text, explicit=False)

    def _domain(self, path: Path, text: str, explicit: bool) -> DomainResult:
        """The domain of `text`, read once per text while the reader keeps readings. A file the user named and one
        a mission names are read the same unless nothing of it parsed (`syntax.parse_recovering`): then only the
        first says what it found there, and only its lines are quoted."""
        hit = self._domains.get(str(path))
        if hit is None or hit.text != text:
            lines = SourceLines()
            hit = _KeptDomain(text, resolve_domain(text, str(path), False, lines))
            if self.keep:
                self._domains[str(path)] = hit
        if not explicit:
            return hit.named
        if hit.explicit is None:
            named = hit.named
            if named.lines.quotes(str(path)):
                hit.explicit = replace(named, diagnostics=named.lines.quote(named.diagnostics))
            else:
                lines = SourceLines()
                result = resolve_domain(text, str(path), True, lines)
                hit.explicit = replace(result, diagnostics=lines.quote(result.diagnostics))
        return hit.explicit

    # --- missions --------------------------------------------------------------------------------------------
    def mission(self, path: str | Path, text: str | None = None) -> MissionRead:
        """A mission file (or `text` as that file) with its domain or model, every independent error collected."""
        file = str(path)
        if text is None:
            read = self.sources.text(Path(file), "mission file", Span(file, 1, 1))
            if isinstance(read, Diagnostic):
                if read.code == "E0001":
                    read = Diagnostic("mission file not found", read.span, code="E0001")
                return MissionRead(MissionResult(None, (read,)), None, lambda: ())
            text = read
        kept = self._missions.get(file) if self.keep else None
        if kept is None:
            kept = _Kept()
            if self.keep:
                self._missions[file] = kept
        return _MissionReading(self, kept, file, without_bom(text)).read()

    def _described(self, kept: _Kept) -> ModelDescriber | None:
        """The user's model described once per file version (and constants) while the reader keeps readings."""
        describe = self.describe_model
        if describe is None or not self.keep:
            return describe
        models = kept.models

        def cached(path: Path, span: Span, constants: dict) -> ModelInfo:
            try:
                stamp = path.stat().st_mtime_ns
            except OSError:
                stamp = None
            key = (str(path), stamp, tuple(sorted(constants.items())), span)
            if key not in models:
                models.clear()
                try:
                    models[key] = describe(path, span, constants)
                except Exception as exc:  # noqa: BLE001 - kept to be raised again while the file is unchanged
                    models[key] = exc
            found = models[key]
            if isinstance(found, Exception):
                raise found
            return found

        return cached


class _MissionReading:
    """One reading of a mission's text: the four steps of the module's docstring."""

    def __init__(self, reader: Reader, kept: _Kept, file: str, text: str):
        self.reader, self.kept, self.file, self.text = reader, kept, file, text
        self.lines = SourceLines()

    def read(self) -> MissionRead:
        file, text, kept = self.file, self.text, self.kept
        refused = too_long(text, file, "mission file")
        if refused is not None:  # refused whole, before it is parsed
            self.lines.forget(file)
            parts, parsed, errors = [], [], [refused]
        else:
            self.lines.remember(file, text)  # the user named it: its lines are quoted
            parts, parsed, errors = self.parse()
        header = next((pp.header for pp in parsed if pp is not None and pp.header is not None), None)
        against = resolve_header(header, file, self.reader._mission_domain, self.reader._described(kept))
        if against.domain_result is not None:
            self.lines.update(against.domain_result.lines)
        kept.resolving_against(against)
        placed = [(part, pp) for part, pp in zip(parts, parsed) if pp is not None and pp.error is None]
        resolutions = []
        ids: dict[str, Span] = {}
        for part, pp in placed:
            res = self.resolved(part, pp, against, ids)
            ids.update(res.ids)
            resolutions.append(res)
        mission, found = build_mission(file, header, against, resolutions,
                                       any(pp.states_a_goal for _, pp in placed), complete=not errors)
        ours = sorted([*errors, *found], key=lambda d: _position(d, file))
        domain_diagnostics = against.domain_result.diagnostics if against.domain_result is not None else ()
        diagnostics = self.lines.quote((*domain_diagnostics, *ours))
        if mission is not None:
            mission = replace(mission, warnings=self.lines.quote(mission.warnings), lines=self.lines)
        if self.reader.keep:
            kept.prune(parts)
        return MissionRead(MissionResult(mission, diagnostics), header, lambda: self.placed_decls(placed),
                           against.domain_result, against.domain_file)

    # --- 1. parsing ------------------------------------------------------------------------------------------
    def parse(self) -> tuple[list[Part], list[_ParsedPart | None], list[Diagnostic]]:
        """The parts, each parsed (None: the part holding the file's first error, which is reported instead),
        and the syntax errors, the file's first one first."""
        file, text = self.file, self.text
        parts = cut("mission", text)
        parsed: list[_ParsedPart | None] = [self.parsed(p) for p in parts]
        failing = next((k for k, pp in enumerate(parsed) if pp.error is not None), None)
        if failing is None:
            return parts, parsed, []
        found = first_error("mission", text, parts, failing, file, "mission file")
        if found is None:  # a statement runs over a boundary: the file parses as one part
            parts = [Part(text, 0, 0, "start")]
            parsed = [self.parsed(parts[0])]
            if parsed[0].error is None:
                return parts, parsed, []
            found = first_error("mission", text, parts, 0, file, "mission file")
        first, at = found
        errors = [first]
        for k, (part, pp) in enumerate(zip(parts, parsed)):
            if holds_error(part, at, text):
                parsed[k] = None
            elif pp.error is not None:
                if part.start > at:
                    errors.append(_moved_diagnostic(pp.error, part.line, file))
                parsed[k] = None
        return parts, parsed, errors

    def parsed(self, part: Part) -> _ParsedPart:
        key = (part.rule, part.text)
        hit = self.kept.parsed.get(key)
        if hit is not None:
            return hit
        tree = parse_part("mission", part, self.file)
        if isinstance(tree, Diagnostic):
            pp = _ParsedPart(tree)
        else:
            typed = mission_file(Tree("start", tree.children), self.file, part.text)
            pp = _ParsedPart(None, typed.header, typed.requirements,
                             any(states_goal(d.body) for d in typed.requirements))
        self.kept.parsed[key] = pp
        return pp

    # --- 3. resolving ----------------------------------------------------------------------------------------
    def resolved(self, part: Part, pp: _ParsedPart, against: Against, ids: dict[str, Span]) -> Resolved:
        """A part's requirements resolved, positions as in the file. A part that declares an ID an earlier part
        declared is resolved again, with that part's IDs (its lines as in the file); otherwise its resolution is
        kept by its text."""
        key = (part.rule, part.text)
        clash = {d.id: ids[d.id] for d in pp.decls if d.id in ids}
        res = None if clash else self.kept.resolved.get(key)
        if res is None:
            res = resolve_requirements(pp.decls, against, self.file, clash)
            if not clash:
                self.kept.resolved[key] = res
        if part.line == 0:
            return res
        at = (part.rule, part.text, part.line)
        hit = self.kept.moved.get(at)
        if hit is not None and hit[0] is res:
            return hit[1]
        moved = res.moved(part.line, self.file)
        self.kept.moved[at] = (res, moved)
        return moved

    def placed_decls(self, placed: list[tuple[Part, _ParsedPart]]) -> tuple[RequirementDecl, ...]:
        """The requirements that parsed, positions as in the file."""
        out: list[RequirementDecl] = []
        for part, pp in placed:
            key = (part.rule, part.text, part.line)
            decls = self.kept.shifted.get(key)
            if decls is None:
                decls = self.kept.shifted[key] = moved_syntax(pp.decls, part.line, self.file)
            out.extend(decls)
        return tuple(out)


def moved_syntax(node, lines: int, file: str):
    """A typed syntax node (or tuple of them) with every span moved down by `lines`."""
    if lines == 0:
        return node
    if isinstance(node, Span):
        return shift_span(node, lines, file)
    if isinstance(node, tuple):
        return tuple(moved_syntax(n, lines, file) for n in node)
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        changes = {}
        for f in dataclasses.fields(node):
            value = getattr(node, f.name)
            if isinstance(value, (Span, tuple)) or (dataclasses.is_dataclass(value) and not isinstance(value, type)):
                changes[f.name] = moved_syntax(value, lines, file)
        return replace(node, **changes) if changes else node
    return node


def _moved_diagnostic(d: Diagnostic, lines: int, file: str) -> Diagnostic:
    return d if lines == 0 or d.span is None else replace(d, span=shift_span(d.span, lines, file))


def _position(d: Diagnostic, file: str) -> tuple[int, int]:
    if d.span is None or d.span.file != file:
        return 0, 0
    return d.span.line, d.span.column


__all__ = ["DISK", "Disk", "Domains", "MissionRead", "Reader", "Sources", "Texts", "moved_syntax"]
