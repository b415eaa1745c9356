"""What the server knows of the files: the editor's buffers, what the front end read from them, and which
diagnostics belong to which file.

Every file is read by one `front.reader.Reader` that keeps what it read: the editor's buffer when the file is
open, else the file on disk; a domain read once per text, a mission's requirements read again only when their
text changed. What a file reads (a mission's domain, a domain's maps and matrices) is what the front end read,
not a search of the text. A domain's diagnostics belong to the domain file and to the maps and matrices it
imports; a mission shows its own, and each error of its domain again at its `uses` line, so that the mission
says its domain has errors.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

from amarlc.diagnostics import Diagnostic, Severity, Span, read_input
from amarlc.front.domain_builder import DomainResult
from amarlc.front.mission import ModelInfo
from amarlc.front.reader import MissionRead, Reader, Texts

KINDS = {".req": "mission", ".domain": "domain", ".map": "map"}


def norm(path: str | Path) -> str:
    """One spelling per file (spans name files as they were reached: `folder/../x.domain`)."""
    return os.path.normpath(os.path.abspath(str(path)))


def kind_of(path: str | Path) -> str | None:
    return KINDS.get(Path(path).suffix.lower())


def _describe_model(path: Path, span: Span, constants: dict) -> ModelInfo:
    """A user's model as the CLI describes it (Storm parses it; loaded only for missions that use a model)."""
    from amarlc.pipeline import describe_model

    return describe_model(path, span, constants)


@dataclass(frozen=True)
class Related:
    """A diagnostic to show in one file, and where it really is when that is another file."""

    diagnostic: Diagnostic
    elsewhere: Span | None = None


class Project:
    """Open buffers and what was read from them, for every file the server has seen."""

    def __init__(self) -> None:
        self.buffers: dict[str, str] = {}
        self.reader = Reader(Texts(lambda p: self.buffers.get(norm(p))), _describe_model, keep=True)
        self._reads: dict[str, tuple[tuple[str, int], MissionRead]] = {}
        self.generation = 0  # counts changes of files other than missions (domains, maps, saves)
        self.deep: dict[str, tuple[str, tuple[Diagnostic, ...]]] = {}  # mission -> (text checked, diagnostics)

    # --- buffers ---------------------------------------------------------------------------------------------
    def set_buffer(self, path: str, text: str) -> None:
        path = norm(path)
        self.buffers[path] = text
        if kind_of(path) != "mission":
            self.generation += 1

    def close(self, path: str) -> None:
        path = norm(path)
        self.buffers.pop(path, None)
        if kind_of(path) == "mission":
            self.reader.forget(path)
            self._reads.pop(path, None)
        self.generation += 1

    def saved(self, path: str) -> None:
        """A file was written: what imports it (a domain importing a map) is read again."""
        path = norm(path)
        self.generation += 1
        if kind_of(path) != "mission":
            for domain in self.domains_importing(path):
                self.reader.forget(domain)
            self.reader.forget(path)

    def text(self, path: str) -> str | None:
        path = norm(path)
        if path in self.buffers:
            return self.buffers[path]
        # as the front end reads a user's file: a FIFO, a device, a NUL in the path or a huge file is refused
        text = read_input(path, "file", None)
        return text if isinstance(text, str) else None

    # --- reading ---------------------------------------------------------------------------------------------
    def mission(self, path: str) -> MissionRead:
        path = norm(path)
        text = self.text(path) or ""
        key = (text, self.generation)
        hit = self._reads.get(path)
        if hit is not None and hit[0] == key:
            return hit[1]
        read = self.reader.mission(path, text)
        if path in self.buffers:
            self._reads[path] = (key, read)
        else:  # a mission on disk, read for references: keep its reading only while the file is open
            self.reader.forget(path)
        return read

    def domain(self, path: str) -> DomainResult:
        return self.reader.domain(norm(path))

    def domain_path(self, mission: str) -> str | None:
        """The domain a mission uses: the one its header names (also when that domain cannot be read)."""
        found = self.mission(mission).domain_file
        return norm(found) if found is not None else None

    def domains_importing(self, path: str) -> list[str]:
        """The domain files beside a map or matrix that import it."""
        path = norm(path)
        folder = Path(path).parent
        candidates = set(folder.glob("*.domain")) | {Path(p) for p in self.buffers if kind_of(p) == "domain"}
        return [norm(c) for c in sorted(candidates) if path in self.imports_of(str(c))]

    def imports_of(self, domain: str) -> list[str]:
        """The maps and matrices a domain imports (its import statements that parsed, read or not)."""
        return [norm(p) for p in self.domain(domain).imports]

    def missions_using(self, domain: str, folders: list[str] = ()) -> list[str]:
        """Missions (open, beside the domain, or in the workspace folders) that use this domain."""
        domain = norm(domain)
        seen: set[str] = set()
        candidates = [p for p in self.buffers if kind_of(p) == "mission"]
        for folder in [str(Path(domain).parent), *folders]:
            candidates += [norm(p) for p in Path(folder).glob("*.req")]
        out = []
        for c in candidates:
            if c not in seen and self.domain_path(c) == domain:
                out.append(c)
            seen.add(c)
        return sorted(out)

    # --- diagnostics by file -------------------------------------------------------------------------------------
    def mission_diagnostics(self, path: str) -> dict[str, list[Related]]:
        """A mission's diagnostics by file: its own (its domain's errors again at its `uses` line) and its
        domain's, in the domain file and the files the domain imports."""
        path = norm(path)
        read = self.mission(path)
        out: dict[str, list[Related]] = {path: []}
        header = read.header
        anchor = header.source.path_span if header is not None else Span(path, 1, 1)
        for d in read.result.diagnostics:
            where = norm(d.span.file) if d.span is not None else path
            if where == path:
                out[path].append(Related(d))
            elif d.severity == Severity.ERROR:
                shown = os.path.relpath(d.span.file, Path(path).parent)
                out[path].append(Related(replace(d, message=f"{shown}:{d.span.line}:{d.span.column}: {d.message}",
                                                 span=anchor), d.span))
        deep = self.deep.get(path)
        if deep is not None and deep[0] == (self.text(path) or ""):
            known = {(d.code, d.message, d.span) for d in read.result.diagnostics}
            out[path] += [Related(d) for d in deep[1] if (d.code, d.message, d.span) not in known]
        if read.domain is not None:
            for file, items in self.domain_diagnostics(self.domain_path(path) or "").items():
                out.setdefault(file, items)
        return out

    def domain_diagnostics(self, path: str) -> dict[str, list[Related]]:
        """A domain's diagnostics by file (the domain, its maps and matrices)."""
        if not path:
            return {}
        path = norm(path)
        result = self.domain(path)
        out: dict[str, list[Related]] = {path: []}
        for d in result.diagnostics:
            where = norm(d.span.file) if d.span is not None else path
            out.setdefault(where, []).append(Related(d))
        return out
