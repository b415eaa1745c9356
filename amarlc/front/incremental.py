"""A mission read again after each edit, for the language server: what `read_mission` gives, re-parsing and
re-resolving only the requirements whose text changed.

The text is cut where `syntax.parse_recovering` cuts it (at requirement IDs). Each part is parsed, typed and
resolved on its own, with positions relative to its first line, and kept by its text (and, for resolution,
the domain or model it was resolved against); only the positions are shifted when lines are added above it.
The recovery itself follows `parse_recovering` step by step, so the diagnostics are the same ones, in the same
order: the first error is what parsing the whole file reports (the parser is run from the first part that
fails, over as many parts as that error needs), every later part that does not parse adds its own. The
resolution reuses `MissionBuilder`'s rules: a part's requirements are resolved by a builder set up like the
one `read_mission` uses, and the file-wide checks (duplicate IDs, a mission without goals) by `build` itself.

A domain is read once per text (`DomainCache`): the mission's domain is the editor's buffer when the domain is
open there, else the file on disk.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Callable

from lark import Tree
from lark.exceptions import UnexpectedInput

from amarlc.diagnostics import Diagnostic, Span, read_input, without_bom
from amarlc.front.domain_builder import DomainResult, read_domain
from amarlc.front.mission import Goal, MissionBuilder, MissionResult, ModelDescriber, ModelInfo, Requirement
from amarlc.front.mission_syntax import Header, MissionFile, RequirementDecl, UsesDomain, mission_file
from amarlc.front.requirements import Setting
from amarlc.front.syntax import (
    BOUNDARIES,
    START_RULES,
    _error_offset,
    _syntax_diagnostic,
    _too_long,
    grammar,
    parse_recovering,
)
from amarlc.front.vocabulary import Vocabulary

DomainSource = Callable[[Path], str | None]  # the text of a domain file open in an editor, or None


class DomainCache:
    """Domains read once per text: the editor's buffer when `source` has it, else the file's text."""

    def __init__(self, source: DomainSource | None = None):
        self.source = source or (lambda _path: None)
        self._cache: dict[str, tuple[str, DomainResult]] = {}

    def text(self, path: Path, span: Span) -> str | Diagnostic:
        """The domain's text (the buffer, else the file, read as the mission reads it), or why it cannot be read."""
        text = self.source(path)
        return text if text is not None else read_input(path, "domain file", span)

    def result(self, path: Path, text: str, explicit: bool = False) -> DomainResult:
        hit = self._cache.get(str(path))
        if hit is not None and hit[0] == text:
            return hit[1]
        result = read_domain(path, text, explicit=explicit)
        self._cache[str(path)] = (text, result)
        return result

    def read(self, path: Path) -> DomainResult:
        """A domain as `read_domain(path)` reads it, through the cache."""
        text = self.text(path, Span(str(path), 1, 1))
        if isinstance(text, Diagnostic):
            return read_domain(path)
        return self.result(path, text, explicit=True)

    def forget(self, path: Path) -> None:
        self._cache.pop(str(path), None)


@dataclass(frozen=True)
class Part:
    """One part of a mission file as cut for recovery: its text and where it starts."""

    text: str
    start: int  # character offset in the file
    line: int  # lines before it in the file
    rule: str  # "start" for the first part (the header), else "statements"


@dataclass(frozen=True)
class ParsedPart:
    """A part parsed on its own, positions relative to its first line."""

    tree: Tree | None
    error: Diagnostic | None  # its syntax error (reported when it comes after the file's first error)
    header: Header | None = None
    decls: tuple[RequirementDecl, ...] = ()


@dataclass(frozen=True)
class Resolved:
    """A part's requirements resolved, positions relative to the part's first line."""

    diagnostics: tuple[Diagnostic, ...]
    goals: tuple[Goal, ...]
    requirements: tuple[Requirement, ...]
    ids: tuple[tuple[str, Span], ...]


@dataclass(frozen=True)
class MissionRead:
    """What the language server keeps of one reading: the result, the typed syntax that parsed (positions as in
    the file) and the domain's result when the mission uses a domain."""

    result: MissionResult
    header: Header | None
    _requirements: Callable[[], tuple[RequirementDecl, ...]] = field(repr=False, compare=False)
    domain: DomainResult | None = None

    @cached_property
    def requirements(self) -> tuple[RequirementDecl, ...]:
        """The requirements that parsed, positions as in the file (shifted when first asked for)."""
        return self._requirements()


def parts(text: str) -> list[Part]:
    """The parts `parse_recovering` cuts a mission into."""
    cuts = [m.start() for m in BOUNDARIES["mission"].finditer(text)]
    cuts = [0] + [c for c in cuts if c > 0] + [len(text)]
    out = []
    line = 0
    for k, (a, b) in enumerate(zip(cuts, cuts[1:])):
        out.append(Part(text[a:b], a, line, START_RULES["mission"][0 if k == 0 else -1]))
        line += text.count("\n", a, b)
    return out


def shift_span(span: Span | None, lines: int, file: str) -> Span | None:
    if span is None or lines == 0 or span.file != file:
        return span
    return Span(span.file, span.line + lines, span.column, None if span.end_line is None else span.end_line + lines,
                span.end_column)


def _shift_diagnostic(d: Diagnostic, lines: int, file: str) -> Diagnostic:
    return d if lines == 0 or d.span is None else _with(d, span=shift_span(d.span, lines, file))


def _with(value, **fields):
    """A copy of a frozen dataclass with some fields changed (dataclasses.replace without re-running
    __init__: a requirement has twenty fields and a mission hundreds of requirements)."""
    out = copy.copy(value)
    for name, v in fields.items():
        object.__setattr__(out, name, v)
    return out


def shift_node(node, lines: int, file: str):
    """A typed syntax node (or tuple of them) with every span moved down by `lines`."""
    if lines == 0:
        return node
    if isinstance(node, Span):
        return shift_span(node, lines, file)
    if isinstance(node, tuple):
        return tuple(shift_node(n, lines, file) for n in node)
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        changes = {}
        for f in dataclasses.fields(node):
            value = getattr(node, f.name)
            if isinstance(value, (Span, tuple)) or (dataclasses.is_dataclass(value) and not isinstance(value, type)):
                changes[f.name] = shift_node(value, lines, file)
        return replace(node, **changes) if changes else node
    return node


class _Builder(MissionBuilder):
    """MissionBuilder reading the domain through a DomainCache (the editor's buffer, read once per text) and
    a user's model once per file version."""

    def __init__(self, file: str, describe_model: ModelDescriber | None, domains: DomainCache,
                 models: dict):
        super().__init__(file, describe_model)
        self.domains = domains
        self.domain_result: DomainResult | None = None
        if describe_model is not None:
            self.describe_model = self._described(describe_model, models)

    @staticmethod
    def _described(describe: ModelDescriber, models: dict) -> ModelDescriber:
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

    def source(self, header: Header) -> Setting:
        """MissionBuilder.source, the domain read through the cache (a file that cannot be read is left to it)."""
        src = header.source
        if not isinstance(src, UsesDomain):
            return super().source(header)
        path = Path(src.path)
        if not path.is_absolute():
            path = Path(self.file).parent / path
        text = self.domains.text(path, src.path_span)
        if isinstance(text, Diagnostic):
            return super().source(header)
        result = self.domains.result(path, text)
        self.domain_result = result
        self.domain_diagnostics = result.diagnostics
        if result.domain is None or result.errors:
            return Setting()
        self.domain = result.domain
        self.vocab = Vocabulary(self.domain)
        return Setting(self.vocab, "mdp")


class _Assembler(_Builder):
    """`build` over requirements already resolved part by part."""

    def requirement(self, decl: RequirementDecl) -> None:
        pass

    def check_goal_reachability(self, domain) -> None:
        pass  # checked per part, with the part's goals


class MissionReader:
    """Reads one mission file again and again, keeping what did not change. Not thread-safe: one per file."""

    def __init__(self, path: str | Path, describe_model: ModelDescriber | None = None,
                 domains: DomainCache | None = None):
        self.file = str(path)
        self.describe_model = describe_model
        self.domains = domains or DomainCache()
        self._parsed: dict[tuple[str, str], ParsedPart] = {}
        self._resolved: dict[tuple[str, str], Resolved] = {}
        self._shifted: dict[tuple[str, str, int], tuple[RequirementDecl, ...]] = {}
        self._moved: dict[tuple[str, str, int], tuple[Resolved, Resolved]] = {}
        self._models: dict = {}
        self._against: tuple | None = None  # what the cached resolutions were resolved against

    def read(self, text: str) -> MissionRead:
        file = self.file
        text = without_bom(text)
        if _too_long(text, file, "mission file") is not None:  # refused whole, as read_mission refuses it
            return self._read_whole(text)
        cut = parts(text)
        known = self._parsed
        parsed = [known.get((p.rule, p.text)) or self._parse(p) for p in cut]
        errors: list[Diagnostic] = []
        failing = next((k for k, p in enumerate(parsed) if p.tree is None), None)
        at = -1
        skip = None
        if failing is not None:
            found = self._first_error(text, cut, failing)
            if found is None:  # the file parses although a part does not: as read_mission would read it
                return self._read_whole(text)
            first, at = found
            errors.append(first)
            skip = next(k for k, p in enumerate(cut)
                        if p.start <= at < p.start + len(p.text) or (at >= len(text) and k == len(cut) - 1))
        header: Header | None = None
        kept: list[int] = []
        for k, (part, pp) in enumerate(zip(cut, parsed)):
            if k == skip:
                continue
            if pp.tree is None:
                if skip is not None and part.start > at:
                    errors.append(_shift_diagnostic(pp.error, part.line, file))
                continue
            if pp.header is not None:
                header = pp.header
            kept.append(k)
        probe = self._builder()
        setting = Setting() if header is None else probe.source(header)
        self._resolving_against(probe, setting)
        asm = _Assembler(file, self.describe_model, self.domains, self._models)
        decls: list[RequirementDecl] = []
        placed: list[tuple[Part, ParsedPart]] = []
        for k in kept:
            part, pp = cut[k], parsed[k]
            res = self._placed_resolution(part, self._resolve(part, pp, probe, setting, asm.ids))
            asm.diag.diagnostics.extend(res.diagnostics)
            asm.goals.extend(res.goals)
            asm.requirements.extend(res.requirements)
            asm.ids.update(res.ids)
            decls.extend(pp.decls)
            placed.append((part, pp))
        mission = asm.build(MissionFile(Span(file, 1, 1), header, tuple(decls)), complete=not errors)
        ours = sorted([*errors, *asm.diag.diagnostics], key=lambda d: _position(d, file))
        self._prune(cut)
        return MissionRead(MissionResult(mission, (*asm.domain_diagnostics, *ours)), header,
                           lambda: self._placed(placed), asm.domain_result)

    def _read_whole(self, text: str) -> MissionRead:
        """read_mission's own path, through the cached domain."""
        parsed = parse_recovering("mission", text, self.file, what="mission file")
        syntax = mission_file(parsed.tree, self.file, text)
        builder = self._builder()
        mission = builder.build(syntax, complete=not parsed.diagnostics)
        ours = sorted([*parsed.diagnostics, *builder.diag.diagnostics], key=lambda d: _position(d, self.file))
        return MissionRead(MissionResult(mission, (*builder.domain_diagnostics, *ours)), syntax.header,
                           lambda: syntax.requirements, builder.domain_result)

    # --- parsing --------------------------------------------------------------------------------------------
    def _parse(self, part: Part) -> ParsedPart:
        key = (part.rule, part.text)
        hit = self._parsed.get(key)
        if hit is not None:
            return hit
        parser = grammar("mission")
        try:
            tree = parser.parse(part.text, start=part.rule)
        except UnexpectedInput as exc:
            pp = ParsedPart(None, _syntax_diagnostic(parser, "mission", exc, part.text, self.file, "requirement"))
        else:
            typed = mission_file(Tree("start", tree.children), self.file, part.text)
            pp = ParsedPart(tree, None, typed.header, typed.requirements)
        self._parsed[key] = pp
        return pp

    def _first_error(self, text: str, cut: list[Part], k: int) -> tuple[Diagnostic, int] | None:
        """What parsing the whole file reports, and where (an offset in the file): the parser run from part k
        (everything before it parses), over as many parts as it reads before it stops. None when the rest of
        the file parses after all."""
        parser = grammar("mission")
        start = cut[k].start
        pad = "\n" * cut[k].line
        j = k + 1
        while True:
            end = cut[j].start if j < len(cut) else len(text)
            chunk = pad + text[start:end]
            try:
                parser.parse(chunk, start=cut[k].rule)
            except UnexpectedInput as exc:
                at = _error_offset(exc, chunk)
                if at >= len(chunk) and end < len(text):
                    j += 1  # stopped at the end of what it was given: the next part may go on
                    continue
                diag = _syntax_diagnostic(parser, "mission", exc, chunk, self.file, "mission file")
                return diag, (len(text) if at >= len(chunk) else at - len(pad) + start)
            if end >= len(text):
                return None
            j += 1

    # --- resolution -----------------------------------------------------------------------------------------
    def _builder(self) -> _Builder:
        return _Builder(self.file, self.describe_model, self.domains, self._models)

    def _resolving_against(self, probe: _Builder, setting: Setting) -> None:
        """Drop the cached resolutions when the domain or model they were resolved against changed."""
        against = (probe.domain_result, probe.model, probe.uses_model, setting.model_type, setting.model_labels,
                   setting.model_rewards)
        old = self._against
        if old is None or old[0] is not against[0] or old[1:] != against[1:]:
            self._resolved = {}
        self._against = against

    def _resolve(self, part: Part, pp: ParsedPart, probe: _Builder, setting: Setting,
                 ids: dict[str, Span]) -> Resolved:
        key = (part.rule, part.text)
        clash = {d.id: ids[d.id] for d in pp.decls if d.id in ids} if any(d.id in ids for d in pp.decls) else {}
        if not clash:
            hit = self._resolved.get(key)
            if hit is not None:
                return hit
        b = self._builder()
        b.setting, b.domain, b.vocab, b.model, b.uses_model = (setting, probe.domain, probe.vocab, probe.model,
                                                               probe.uses_model)
        b.ids = dict(clash)  # earlier parts' IDs that this part uses again (their lines as in the file)
        for decl in pp.decls:
            b.requirement(decl)
        if b.domain is not None:
            b.check_goal_reachability(b.domain)
        res = Resolved(tuple(b.diag.diagnostics), tuple(b.goals), tuple(b.requirements),
                       tuple((rid, s) for rid, s in b.ids.items() if rid not in clash))
        if not clash:
            self._resolved[key] = res
        return res

    def _placed_resolution(self, part: Part, res: Resolved) -> Resolved:
        """A part's resolution with its positions as in the file (kept while the part stays on its lines)."""
        if part.line == 0:
            return res
        key = (part.rule, part.text, part.line)
        hit = self._moved.get(key)
        if hit is not None and hit[0] is res:
            return hit[1]
        lines, file = part.line, self.file
        moved = Resolved(
            tuple(_shift_diagnostic(d, lines, file) for d in res.diagnostics),
            tuple(_with(g, span=shift_span(g.span, lines, file)) for g in res.goals),
            tuple(_with(r, span=shift_span(r.span, lines, file), formula_span=shift_span(r.formula_span, lines, file))
                  for r in res.requirements),
            tuple((rid, shift_span(s, lines, file)) for rid, s in res.ids))
        self._moved[key] = (res, moved)
        return moved

    def _placed(self, placed: list[tuple[Part, ParsedPart]]) -> tuple[RequirementDecl, ...]:
        out: list[RequirementDecl] = []
        for part, pp in placed:
            key = (part.rule, part.text, part.line)
            decls = self._shifted.get(key)
            if decls is None:
                decls = self._shifted[key] = shift_node(pp.decls, part.line, self.file)
            out.extend(decls)
        return tuple(out)

    def _prune(self, cut: list[Part]) -> None:
        """Keep only what this reading used, so that memory does not grow with the edits (when the caches hold
        twice what one reading needs)."""
        if len(self._parsed) + len(self._moved) <= 4 * len(cut) + 64:
            return
        used = {(p.rule, p.text) for p in cut}
        self._parsed = {k: v for k, v in self._parsed.items() if k in used}
        self._resolved = {k: v for k, v in self._resolved.items() if k in used}
        lines = {(p.rule, p.text, p.line) for p in cut}
        self._shifted = {k: v for k, v in self._shifted.items() if k in lines}
        self._moved = {k: v for k, v in self._moved.items() if k in lines}


def _position(d: Diagnostic, file: str) -> tuple[int, int]:
    if d.span is None or d.span.file != file:
        return 0, 0
    return d.span.line, d.span.column
