"""The editor's requests answered from what the front end read: completion, hover, go to definition, find
references, rename, document symbols, code actions, semantic tokens, formatting and inlay hints.

Each function takes the `Project` and plain values (a file, its text, a protocol position) and returns
lsprotocol values; `server` only registers them.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, replace
from pathlib import Path

from lsprotocol import types

from amarlc.front.format import format_text
from amarlc.front.mission import Mission, Requirement
from amarlc.front.symbols import (
    DOMAIN_SNIPPETS,
    PHRASES,
    REQUIREMENT_SNIPPETS,
    Symbol,
    Use,
    domain_symbols,
    domain_uses,
    keyword_words,
    mission_uses,
    next_terminals,
    renamed,
    route_description,
)
from amarlc.front.syntax import BOUNDARIES, keywords
from amarlc.front.vocabulary import AGENT_NOUNS, LOCATION_NOUNS
from amarlc.lsp.convert import Lines, uri_of
from amarlc.lsp.project import Project, kind_of, norm
from amarlc.names import identifier_problem

TOKEN_TYPES = ["keyword", "variable", "class", "enumMember", "namespace", "type", "property", "event", "function",
               "label", "number", "string", "comment"]
_TOKEN_OF_KIND = {"location": "enumMember", "zone": "namespace", "kind": "type", "cost": "property",
                  "agent type": "class", "agent": "variable", "flag": "event", "route": "function"}
_SYMBOL_KIND = {"location": types.SymbolKind.Constant, "zone": types.SymbolKind.Namespace,
                "kind": types.SymbolKind.Enum, "cost": types.SymbolKind.Field, "agent type": types.SymbolKind.Class,
                "agent": types.SymbolKind.Variable, "flag": types.SymbolKind.Key, "route": types.SymbolKind.Function}
_COMPLETION_KIND = {"location": types.CompletionItemKind.EnumMember, "zone": types.CompletionItemKind.Module,
                    "kind": types.CompletionItemKind.Enum, "cost": types.CompletionItemKind.Property,
                    "agent type": types.CompletionItemKind.Class, "agent": types.CompletionItemKind.Variable,
                    "flag": types.CompletionItemKind.Constant, "route": types.CompletionItemKind.Function}
RENAMABLE = ("location", "zone", "cost", "agent type", "agent", "flag", "route")


# --- what is where ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Names:
    """The domain names seen from one file: declarations and every use (in that file and beyond)."""

    symbols: tuple[Symbol, ...]
    uses: tuple[Use, ...]  # in the file asked about


class Index:
    """Uses of names per file, computed once per reading."""

    def __init__(self, project: Project):
        self.project = project
        self._cache: dict[str, tuple[object, Names]] = {}

    def names(self, path: str) -> Names | None:
        path = norm(path)
        kind = kind_of(path)
        if kind == "mission":
            read = self.project.mission(path)
            hit = self._cache.get(path)
            if hit is not None and hit[0] is read:
                return hit[1]
            domain = read.domain.domain if read.domain is not None else None
            if domain is None:
                return None
            names = Names(domain_symbols(domain),
                          mission_uses(read.requirements, self.project.text(path) or "", domain))
            self._cache[path] = (read, names)
            return names
        domains = [path] if kind == "domain" else self.project.domains_importing(path)
        for d in domains:
            result = self.project.domain(d)
            if result.domain is None:
                continue
            hit = self._cache.get(path)
            if hit is not None and hit[0] is result:
                return hit[1]
            uses = tuple(u for u in domain_uses(result.domain) if norm(u.span.file) == path)
            names = Names(domain_symbols(result.domain), uses)
            self._cache[path] = (result, names)
            return names
        return None

    def forget(self, path: str) -> None:
        self._cache.pop(norm(path), None)

    def use_at(self, path: str, lines: Lines, position: types.Position) -> Use | None:
        names = self.names(path)
        if names is None:
            return None
        line, column = lines.column(position)
        for use in names.uses:
            s = use.span
            if s.line == line and s.column <= column <= (s.end_column or s.column + len(use.text)):
                return use
        return None

    def domain_of(self, path: str) -> str | None:
        kind = kind_of(path)
        if kind == "mission":
            return self.project.domain_path(path)
        if kind == "domain":
            return norm(path)
        found = self.project.domains_importing(path)
        return found[0] if found else None

    def everywhere(self, domain: str, folders: list[str]) -> list[Use]:
        """Every use of the domain's names: in the domain, its maps, and the missions that use it."""
        out: list[Use] = []
        result = self.project.domain(domain)
        if result.domain is None:
            return out
        out += domain_uses(result.domain)
        for mission in self.project.missions_using(domain, folders):
            names = self.names(mission)
            if names is not None:
                out += names.uses
        return out


def _lines_of(project: Project, file: str, encoding: str) -> Lines:
    return Lines(project.text(file) or "", encoding)


# --- hover -----------------------------------------------------------------------------------------------------


def hover(project: Project, index: Index, path: str, lines: Lines, position: types.Position,
          verified: dict[str, dict], roots: list[str]) -> types.Hover | None:
    use = index.use_at(path, lines, position)
    names = index.names(path)
    if use is not None and names is not None:
        symbol = next((s for s in names.symbols if (s.kind, s.name) == (use.kind, use.name)), None)
        if symbol is not None:
            where = f"{Path(symbol.span.file).name}:{symbol.span.line}"
            text = f"**{symbol.kind}** `{symbol.name}`\n\n{symbol.detail}\n\ndeclared at {where}"
            return types.Hover(contents=types.MarkupContent(kind=types.MarkupKind.Markdown, value=text),
                               range=lines.range(use.span))
    line, _ = lines.column(position)
    kind = kind_of(path)
    if kind == "mission":
        read = project.mission(path)
        mission = read.result.mission
        if mission is None:
            return None
        req = _requirement_at(mission, line)
        if req is None:
            return None
        text = _explanation(mission, req)
        last = verified.get(req.id) or _last_results(path, roots).get(req.id)
        if last is not None and last.get("text") == req.text:
            text += "\n\n" + _verdict_line(last)
        return types.Hover(contents=types.MarkupContent(kind=types.MarkupKind.Markdown, value=text))
    if kind == "domain":
        result = project.domain(path)
        if result.domain is None:
            return None
        routes = route_description(result.domain, line)
        if routes:
            body = "\n".join(routes)
            return types.Hover(contents=types.MarkupContent(kind=types.MarkupKind.Markdown,
                                                            value=f"```\n{body}\n```"))
    return None


def _requirement_at(mission: Mission, line: int) -> Requirement | None:
    found = None
    for r in mission.requirements:
        if r.id == "mission":
            continue
        end = r.span.end_line or r.span.line
        if r.span.line <= line <= end:
            found = r
    return found


def _explanation(mission: Mission, req: Requirement) -> str:
    """What `amarlc explain` prints for this requirement."""
    from amarlc.report.terminal import explanation_text

    text = explanation_text(replace(mission, requirements=(req,)))
    body = text.split("\n", 2)[2].rstrip()
    return f"```\n{body}\n```"


def _verdict_line(entry: dict) -> str:
    verdict = verdict_of(entry)
    where = entry.get("from", "the last verification")
    return f"**last verified**: {verdict}, value {format_value(entry.get('value'))} ({where})"


def format_value(value) -> str:
    """A value as `amarlc check` prints it."""
    from amarlc.report.terminal import format_value as formatted  # with Storm's results: loaded when needed

    return formatted(value)


def verdict_of(entry: dict) -> str:
    if entry.get("error"):
        return "could not be checked"
    if entry.get("checked") is False:
        return "for the synthesis stage"
    satisfied = entry.get("satisfied")
    return "query" if satisfied is None else ("holds" if satisfied else "FAILS")


_RESULTS: dict[str, tuple[int, dict]] = {}


def _last_results(mission: str, roots: list[str]) -> dict[str, dict]:
    """The requirements of the newest results.json (an `amarlc compile` or `check --json` output folder under
    out/ of a workspace folder) written for this mission, by ID."""
    best: tuple[int, dict] | None = None
    for root in roots:
        for file in Path(root).glob("out/*/results.json"):
            try:
                stamp = file.stat().st_mtime_ns
                cached = _RESULTS.get(str(file))
                if cached is None or cached[0] != stamp:
                    cached = (stamp, json.loads(file.read_text(encoding="utf-8")))
                    _RESULTS[str(file)] = cached
                doc = cached[1]
                written_for = norm(Path(root) / doc["mission"]["file"])
            except (OSError, ValueError, KeyError, TypeError):
                continue
            if written_for == norm(mission) and (best is None or stamp > best[0]):
                entries = {e["id"]: {**e, "from": str(file.relative_to(root))} for e in doc.get("requirements", [])
                           if isinstance(e, dict) and "id" in e}
                best = (stamp, entries)
    return best[1] if best else {}


# --- definition, references, rename ------------------------------------------------------------------------------


def definition(project: Project, index: Index, path: str, lines: Lines, position: types.Position,
               encoding: str) -> list[types.Location]:
    use = index.use_at(path, lines, position)
    if use is None:
        target = _path_at(project, path, lines, position)
        if target is not None:
            zero = types.Range(start=types.Position(line=0, character=0), end=types.Position(line=0, character=0))
            return [types.Location(uri=uri_of(target), range=zero)]
        return []
    names = index.names(path)
    for s in names.symbols:
        if (s.kind, s.name) == (use.kind, use.name):
            return [types.Location(uri=uri_of(s.span.file), range=_lines_of(project, s.span.file, encoding)
                                   .range(s.span))]
    return []


def _path_at(project: Project, path: str, lines: Lines, position: types.Position) -> str | None:
    """The file a quoted path under the cursor names (`uses "x.domain"`, `routes from map "x.map"`)."""
    text = lines.line(position.line)
    _, column = lines.column(position)
    for m in re.finditer(r'"([^"\n]+)"', text):
        if m.start() < column <= m.end() + 1:
            target = norm(Path(path).parent / m.group(1))
            if target in project.buffers or project.text(target) is not None:
                return target
    return None


def references(project: Project, index: Index, path: str, lines: Lines, position: types.Position,
               include_declaration: bool, folders: list[str], encoding: str) -> list[types.Location]:
    use = index.use_at(path, lines, position)
    domain = index.domain_of(path)
    if use is None or domain is None:
        return []
    names = index.names(path)
    declared = {(s.kind, s.name, s.span) for s in names.symbols}
    out = []
    seen = set()
    for u in index.everywhere(domain, folders):
        if (u.kind, u.name) != (use.kind, use.name):
            continue
        if not include_declaration and (u.kind, u.name, u.span) in declared:
            continue
        key = (norm(u.span.file), u.span.line, u.span.column)
        if key not in seen:
            seen.add(key)
            out.append(types.Location(uri=uri_of(u.span.file), range=_lines_of(project, u.span.file, encoding)
                                      .range(u.span)))
    return out


class RenameRefused(Exception):
    """A rename that cannot be made (the message says why)."""


def prepare_rename(index: Index, path: str, lines: Lines, position: types.Position):
    use = index.use_at(path, lines, position)
    if use is None or use.kind not in RENAMABLE:
        return None
    return types.PrepareRenamePlaceholder(range=lines.range(use.span), placeholder=use.text)


def rename(project: Project, index: Index, path: str, lines: Lines, position: types.Position, new: str,
           folders: list[str], encoding: str) -> types.WorkspaceEdit | None:
    use = index.use_at(path, lines, position)
    domain = index.domain_of(path)
    if use is None or domain is None:
        return None
    if use.kind not in RENAMABLE:
        raise RenameRefused(f"a {use.kind} is a phrase, not a name: rename it in the domain's kind statement")
    problem = identifier_problem(new, standalone=use.kind in ("cost", "agent"))
    if problem:
        raise RenameRefused(f"'{new}' cannot be the name of a {use.kind}: {problem}")
    changes: dict[str, list[types.TextEdit]] = {}
    seen = set()
    for u in index.everywhere(domain, folders):
        if (u.kind, u.name) != (use.kind, use.name):
            continue
        if kind_of(u.span.file) == "map":
            raise RenameRefused(f"'{use.name}' is named in the map {Path(u.span.file).name}: rename it there")
        key = (norm(u.span.file), u.span.line, u.span.column)
        if key in seen:
            continue
        seen.add(key)
        edit = types.TextEdit(range=_lines_of(project, u.span.file, encoding).range(u.span),
                              new_text=renamed(u, new))
        changes.setdefault(uri_of(u.span.file), []).append(edit)
    _check_renamed_domain(project, domain, changes.get(uri_of(domain), []), encoding)
    return types.WorkspaceEdit(changes=changes)


def _check_renamed_domain(project: Project, domain: str, edits: list[types.TextEdit], encoding: str) -> None:
    """Refuse a rename after which the domain would have an error it does not have now (a name taken twice)."""
    from amarlc.front.domain_builder import read_domain

    text = project.text(domain) or ""
    lines = Lines(text, encoding)
    for e in sorted(edits, key=lambda e: (e.range.start.line, e.range.start.character), reverse=True):
        a, b = lines.offset(e.range.start), lines.offset(e.range.end)
        text = text[:a] + e.new_text + text[b:]
    before = {(d.code, d.message) for d in project.domain(domain).errors}
    new = [d for d in read_domain(domain, text).errors if (d.code, d.message) not in before]
    if new:
        raise RenameRefused(f"after this rename the domain would say: {new[0].message}")


# --- document symbols --------------------------------------------------------------------------------------------


def document_symbols(project: Project, index: Index, path: str, lines: Lines) -> list[types.DocumentSymbol]:
    kind = kind_of(path)
    out = []
    if kind == "mission":
        read = project.mission(path)
        if read.header is not None:
            h = read.header
            r = lines.range(h.span)
            out.append(types.DocumentSymbol(name=f"mission {h.name or Path(path).stem}", kind=types.SymbolKind.Module,
                                            range=r, selection_range=r, detail=f"uses {h.source.path}"))
        for decl in read.requirements:
            r = lines.range(decl.span)
            out.append(types.DocumentSymbol(name=decl.id, kind=types.SymbolKind.Property, range=r,
                                            selection_range=lines.range(decl.id_span), detail=decl.text))
        return out
    names = index.names(path)
    if names is None:
        return out
    details = {(s.kind, s.name): s.detail for s in names.symbols}
    if kind == "map":  # the rooms and flags the map names
        for u in names.uses:
            r = lines.range(u.span)
            out.append(types.DocumentSymbol(name=u.name, kind=_SYMBOL_KIND[u.kind], range=r, selection_range=r,
                                            detail=details.get((u.kind, u.name))))
        return sorted(out, key=lambda s: (s.range.start.line, s.range.start.character))
    for s in names.symbols:
        if norm(s.span.file) != norm(path):
            continue
        r = lines.range(s.span)
        out.append(types.DocumentSymbol(name=s.name, kind=_SYMBOL_KIND[s.kind], range=r, selection_range=r,
                                        detail=s.detail))
    if kind == "domain":
        result = project.domain(path)
        for route in result.domain.routes if result.domain is not None else ():
            if route.origin != "domain" or route.name or norm(route.span.file) != norm(path):
                continue
            r = lines.range(route.span)
            out.append(types.DocumentSymbol(name=f"{route.source} -> {route.target}", kind=types.SymbolKind.Function,
                                            range=r, selection_range=r, detail=route.attributes.describe()))
    return sorted(out, key=lambda s: (s.range.start.line, s.range.start.character))


# --- completion --------------------------------------------------------------------------------------------------

_PARTIAL = re.compile(r"[A-Za-z_][A-Za-z0-9_']*$")
_ID = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_]*)\s*:", re.M)


def completion(project: Project, index: Index, path: str, lines: Lines,
               position: types.Position) -> types.CompletionList:
    kind = kind_of(path)
    text = lines.text
    offset = lines.offset(position)
    before = text[:offset]
    partial = _PARTIAL.search(before, max(0, len(before) - 200))
    typed = partial.group(0) if partial else ""
    before = before[:len(before) - len(typed)]
    if kind == "mission":
        items = _mission_completion(project, index, path, text, before)
    elif kind == "domain":
        items = _domain_completion(project, path, before)
    else:
        items = []
    if typed and len(items) > 50:  # only what the typed letters can still become (asked again as they change)
        return types.CompletionList(is_incomplete=True, items=[i for i in items if _could_be(typed, i.label)])
    return types.CompletionList(is_incomplete=False, items=items)


def _could_be(typed: str, label: str) -> bool:
    """Whether the typed letters appear in the label in order (as editors match completions)."""
    rest = iter(label.lower())
    return all(ch in rest for ch in typed.lower())


def _statement_start(grammar_name: str, before: str) -> tuple[str, str]:
    """The text of the statement the cursor is in, from its start (the last line before the cursor where a
    statement may start), and the grammar rule to parse it with."""
    pattern = BOUNDARIES[grammar_name]
    end = len(before)
    cut = 0
    while end > 0:
        start = before.rfind("\n", 0, end - 1) + 1 if end > 1 else 0
        if pattern.match(before, start) and (start > 0 or grammar_name == "domain"):
            cut = start
            break
        end = start
    if grammar_name == "mission" and cut == 0:
        return before, "start"
    pad = "\n" * before.count("\n", 0, cut)
    return pad + before[cut:], "statements" if grammar_name == "mission" else "start"


def _fill(snippet: str, names: dict[str, str]) -> str:
    return re.sub(r"\$\{(\d+):([A-Z_]+)\}", lambda m: "${" + m.group(1) + ":" + names.get(m.group(2), m.group(2))
                  + "}", snippet)


def _placeholders(project: Project, path: str) -> dict[str, str]:
    read = project.mission(path)
    domain = read.domain.domain if read.domain is not None else None
    out = {"AGENT": "r0", "PLACE": "p1", "COST": "battery", "AGENT_NOUN": "robot", "PLACE_NOUN": "location",
           "FLAGS": "2", "condition": "condition"}
    if domain is not None:
        if domain.agents:
            out["AGENT"] = domain.agents[0].name
        if domain.locations:
            out["PLACE"] = domain.locations[-1].name
        out["COST"] = domain.costs[0] if domain.costs else "risk"
        types_ = [t.name for t in domain.agent_types if not t.implicit]
        out["AGENT_NOUN"] = types_[0] if types_ else "agent"
        out["PLACE_NOUN"] = domain.kinds[0].name if domain.kinds else "location"
        out["FLAGS"] = str(len(domain.flags) or 1)
    model = read.result.mission.model if read.result.mission is not None else None
    if model is not None:
        out["COST"] = min(_structure_words(model.rewards), default="cost")
    return out


def _next_id(text: str, prefix: str = "R") -> str:
    taken = set(m.group(1) for m in _ID.finditer(text))
    numbers = [int(m.group(1)) for t in taken if (m := re.fullmatch(prefix + r"(\d+)", t))]
    n = max(numbers, default=0) + 1
    while f"{prefix}{n}" in taken:
        n += 1
    return f"{prefix}{n}"


def _snippet(label: str, text: str, detail: str, sort: str, kind=types.CompletionItemKind.Snippet):
    return types.CompletionItem(label=label, kind=kind, detail=detail, insert_text=text,
                                insert_text_format=types.InsertTextFormat.Snippet, sort_text=sort)


def _mission_completion(project: Project, index: Index, path: str, text: str, before: str) -> list:
    line_before = before[before.rfind("\n") + 1:]
    holes = _placeholders(project, path)
    items: list[types.CompletionItem] = []
    if not line_before.strip():  # a new line: a whole requirement, or the header
        if not re.search(r"^\s*mission\b", text, re.M | re.I):
            items.append(_snippet("mission header", 'mission "${1:name}" uses "${2:world.domain}"',
                                  "the first line of a mission", "0"))
        rid = _next_id(text)
        gid = _next_id(text, "G")
        for label, frame in REQUIREMENT_SNIPPETS:
            ident = gid if label.startswith("goal") else rid
            items.append(_snippet(f"{ident}: {label}", f"{ident}: " + _fill(frame, holes),
                                  "a whole requirement", "1" + label))
        return items
    statement, rule = _statement_start("mission", before)
    accepted = next_terminals("mission", statement, rule)
    sentence_start = bool(re.search(r":\s*$", line_before))
    read = project.mission(path)
    mission = read.result.mission
    domain = read.domain.domain if read.domain is not None else None
    model = mission.model if mission is not None else None
    if model is not None and line_before.count('"') % 2 == 1:  # inside a quoted label of the model
        return [types.CompletionItem(label=label, kind=types.CompletionItemKind.Constant,
                                     detail="a label of the model", sort_text="0" + label)
                for label in sorted(model.labels)]
    if accepted is None:
        return _names(domain, "any", model)
    words: list[str] = []
    for terminal in sorted(accepted):
        for word in keyword_words("mission", terminal):
            words.append(word[0].upper() + word[1:] if sentence_start else word)
    for word in sorted(set(words)):
        items.append(types.CompletionItem(label=word, kind=types.CompletionItemKind.Keyword, sort_text="2" + word))
    for word in sorted({w.lower() for w in words}):
        for phrase in PHRASES.get(word, ()):
            if phrase[0].isupper() != sentence_start:  # sentence starters are written with a capital
                continue
            filled = _fill(phrase, holes)
            label = re.sub(r"\$\{\d+:([^}]*)\}", r"\1", filled)
            items.append(_snippet(label, filled, "a phrase of the requirement language", "1" + label))
    if "REQ_ID" in accepted:
        items.append(_snippet(_next_id(text) + ":", _next_id(text) + ": ", "a new requirement", "0"))
    if "WORD" in accepted:
        previous = re.findall(r"[A-Za-z_][A-Za-z0-9_']*", before[-60:])
        last = previous[-1].lower() if previous else ""
        context = ("place" if last in ("at", "in", "visited", "zone") else
                   "cost" if last in ("expected", "average", "off", "against", "least", "most", "whose") else "any")
        items += _names(domain, context, model)
    if model is not None and "STRING" in accepted:
        items += [types.CompletionItem(label=f'"{label}"', kind=types.CompletionItemKind.Constant,
                                       detail="a label of the model", sort_text="0" + label)
                  for label in sorted(model.labels)]
    return items


_NAMES: dict[tuple[int, str], tuple[object, list[types.CompletionItem]]] = {}


def _names(domain, context: str, model) -> list[types.CompletionItem]:
    """Names the mission may use here: places after 'at'/'in', costs after 'expected', else everything (kept
    per domain and context)."""
    key = (id(domain if model is None else model), context)
    hit = _NAMES.get(key)
    if hit is not None and hit[0] is (domain if model is None else model):
        return hit[1]
    items = _names_of(domain, context, model)
    if len(_NAMES) >= 16:
        _NAMES.clear()
    _NAMES[key] = (domain if model is None else model, items)
    return items


# a model's unnamed reward structure (`rewards ... endrewards`), as the English says it (requirements/base.py)
UNNAMED_WORD = "reward"
UNNAMED_DETAIL = ("the model's unnamed reward structure (rewards ... endrewards): 'the expected reward until ...', "
                  "'the expected total reward'")


def _structure_words(rewards) -> list[str]:
    """How the mission may name a model's reward structures: their names, and "reward" for an unnamed one where
    it is the only one (with named ones too, the English refuses it: E0609)."""
    return sorted(r for r in rewards if r) or ([UNNAMED_WORD] if "" in rewards else [])


def _names_of(domain, context: str, model) -> list[types.CompletionItem]:
    items = []
    if model is not None:
        return [types.CompletionItem(label=r, kind=types.CompletionItemKind.Property,
                                     detail=UNNAMED_DETAIL if r not in model.rewards else
                                     "a reward structure", sort_text="0" + r)
                for r in _structure_words(model.rewards)]
    if domain is None:
        return items
    for s in domain_symbols(domain):
        if s.kind == "route":
            continue
        if context == "place" and s.kind not in ("location", "zone", "kind"):
            continue
        if context == "cost" and s.kind != "cost":
            continue
        label = s.name + (" zone" if s.kind == "zone" and context == "place" else "")
        items.append(types.CompletionItem(label=label, kind=_COMPLETION_KIND[s.kind], detail=s.detail,
                                          sort_text="0" + label))
    if context == "cost":
        items += [types.CompletionItem(label=w, kind=types.CompletionItemKind.Property, sort_text="1" + w)
                  for w in ("risk", "flags")]
    elif context == "place":
        items += [types.CompletionItem(label=w, kind=types.CompletionItemKind.Text, sort_text="1" + w)
                  for w in LOCATION_NOUNS]
    else:
        items += [types.CompletionItem(label=w, kind=types.CompletionItemKind.Text, sort_text="1" + w)
                  for w in AGENT_NOUNS[:3] + LOCATION_NOUNS[:2] + ("mission", "flags")]
    return items


def _domain_completion(project: Project, path: str, before: str) -> list:
    line_before = before[before.rfind("\n") + 1:]
    result = project.domain(path)
    domain = result.domain
    items: list[types.CompletionItem] = []
    if not line_before.strip():
        for label, snippet in DOMAIN_SNIPPETS:
            items.append(_snippet(label, snippet, "a domain statement", "0" + label))
        return items
    statement, rule = _statement_start("domain", before)
    accepted = next_terminals("domain", statement, rule)
    if accepted is None:
        return items
    for terminal in sorted(accepted):
        for word in keyword_words("domain", terminal):
            items.append(types.CompletionItem(label=word, kind=types.CompletionItemKind.Keyword, sort_text="2" + word))
    if "NAME" in accepted and domain is not None:
        previous = re.findall(r"[A-Za-z_][A-Za-z0-9_]*|->|<->|[:\[,*]", statement)
        last = previous[-1] if previous else ""
        head = previous[0].lower() if previous else ""
        if last == "[" or (head == "agent" and last == ":" and "type" not in [p.lower() for p in previous[:2]]):
            wanted = ("agent type",)
        elif (last in (":", ",") and head in ("route", "agent")) or last == "*" or (head == "routes" and
                                                                                  "step" in previous):
            wanted = ("cost",)
            items += [types.CompletionItem(label=w, kind=types.CompletionItemKind.Keyword, sort_text="1" + w)
                      for w in ("risk", "damage", "reward") if not any(i.label == w for i in items)]
        elif head in ("locations", "location", "cost", "costs", "domain") or (head == "agent" and len(previous) <= 2):
            wanted = ()
        else:
            wanted = ("location",)
        for s in domain_symbols(domain):
            if s.kind in wanted:
                items.append(types.CompletionItem(label=s.name, kind=_COMPLETION_KIND[s.kind], detail=s.detail,
                                                  sort_text="0" + s.name))
    return items


# --- code actions ------------------------------------------------------------------------------------------------

_HINT = re.compile(r"did you mean '([^']+)'\?")
_QUOTED = re.compile(r"'([^']+)'")


def code_actions(project: Project, path: str, lines: Lines, diagnostics, encoding: str) -> list[types.CodeAction]:
    out = []
    for d in diagnostics:
        code = d.code
        text = d.message
        hint = _HINT.search(text)
        if hint is not None:
            edit = _replacement(lines, d.range, text, hint.group(1))
            if edit is not None:
                out.append(types.CodeAction(title=f"Change to '{hint.group(1)}'", kind=types.CodeActionKind.QuickFix,
                                            diagnostics=[d], is_preferred=True,
                                            edit=types.WorkspaceEdit(changes={uri_of(path): [edit]})))
        quoted = _QUOTED.search(text)
        if code == "E0203" and quoted:
            action = _declare(project, path, "cost", quoted.group(1), d, encoding)
            if action:
                out.append(action)
        elif code == "E0501" and quoted and "is not a cost" in text:
            domain = project.domain_path(path)
            if domain:
                action = _declare(project, domain, "cost", quoted.group(1), d, encoding)
                if action:
                    out.append(action)
        elif code == "E0201" and quoted and kind_of(path) == "domain":
            action = _declare(project, path, "location", quoted.group(1), d, encoding)
            if action:
                out.append(action)
        elif code in ("E0101", "E0102") and "requirement ID" in text and kind_of(path) == "mission":
            line = lines.line(d.range.start.line)
            indent = len(line) - len(line.lstrip())
            if line.strip() and d.range.start.character <= indent:
                rid = _next_id(lines.text)
                at = types.Position(line=d.range.start.line, character=indent)
                edit = types.TextEdit(range=types.Range(start=at, end=at), new_text=f"{rid}: ")
                out.append(types.CodeAction(title=f"Add the ID '{rid}:'", kind=types.CodeActionKind.QuickFix,
                                            diagnostics=[d], is_preferred=True,
                                            edit=types.WorkspaceEdit(changes={uri_of(path): [edit]})))
    return out


def _replacement(lines: Lines, rng: types.Range, message: str, suggestion: str) -> types.TextEdit | None:
    """Replace the misspelt word: the quoted name of the message inside the range, else the whole range."""
    if rng.start.line != rng.end.line:
        return None
    line = lines.line(rng.start.line)
    start_line, start_col = lines.column(rng.start)
    _, end_col = lines.column(rng.end)
    written = line[start_col - 1:end_col - 1]
    quoted = _QUOTED.search(message)
    if quoted and quoted.group(1) != suggestion and quoted.group(1) in written:
        at = written.index(quoted.group(1))
        a = lines.position(start_line, start_col + at)
        b = lines.position(start_line, start_col + at + len(quoted.group(1)))
        return types.TextEdit(range=types.Range(start=a, end=b), new_text=suggestion)
    if not written or written == suggestion:
        return None
    return types.TextEdit(range=rng, new_text=suggestion)


def _declare(project: Project, domain: str, what: str, name: str, d, encoding: str) -> types.CodeAction | None:
    """Declare a cost (`cost NAME` after the last cost statement) or a location (at the end of the last
    `locations` statement) in a domain file."""
    if identifier_problem(name, standalone=what == "cost"):
        return None
    text = project.text(domain)
    if text is None:
        return None
    lines = Lines(text, encoding)
    if what == "cost":
        rows = [i for i, s in enumerate(lines.lines) if re.match(r"\s*costs?\b", s, re.I)]
        rows = rows or [i for i, s in enumerate(lines.lines) if re.match(r"\s*(locations?|domain)\b", s, re.I)]
        row = rows[-1] + 1 if rows else 0
        at = types.Position(line=row, character=0)
        edit = types.TextEdit(range=types.Range(start=at, end=at), new_text=f"cost {name}\n")
    else:
        rows = [i for i, s in enumerate(lines.lines) if re.match(r"\s*locations?\b", s, re.I)]
        if not rows:
            return None
        row = rows[-1]
        code = re.split(r"#|//", lines.line(row))[0].rstrip()
        at = lines.position(row + 1, len(code) + 1)
        edit = types.TextEdit(range=types.Range(start=at, end=at), new_text=f" {name}")
    return types.CodeAction(title=f"Declare {what} '{name}' in {Path(domain).name}", kind=types.CodeActionKind.QuickFix,
                            diagnostics=[d], edit=types.WorkspaceEdit(changes={uri_of(domain): [edit]}))


# --- semantic tokens ---------------------------------------------------------------------------------------------

_LEX = re.compile(r'(?P<comment>(#|//)[^\n]*)|(?P<string>"[^"\n]*"?)|(?P<number>\d+(\.\d+)?%?)'
                  r"|(?P<word>[A-Za-z_][A-Za-z0-9_']*)")


def semantic_tokens(project: Project, index: Index, path: str, lines: Lines) -> types.SemanticTokens:
    kind = kind_of(path)
    names = index.names(path)
    by_place: dict[tuple[int, int], tuple[int, str]] = {}
    if names is not None:
        for u in names.uses:
            if u.span.end_line == u.span.line and u.span.end_column:
                by_place[(u.span.line, u.span.column)] = (u.span.end_column - u.span.column, _TOKEN_OF_KIND[u.kind])
    grammar_name = "domain" if kind == "domain" else "mission"
    words = keywords(grammar_name) if kind != "map" else frozenset({"legend", "map", "wall", "floor", "room", "door",
                                                                   "flag", "start", "risk", "damage"})
    data: list[int] = []
    last_line, last_start = 0, 0
    in_map = False
    for index_, raw in enumerate(lines.lines):
        line = raw.rstrip("\r")
        if kind == "map":
            if line.strip().lower() == "map":
                in_map = True
            if in_map:
                continue
        tokens: list[tuple[int, int, str]] = []
        if kind == "mission":
            m = _ID.match(line)
            if m:
                tokens.append((m.start(1), len(m.group(1)), "label"))
        for m in _LEX.finditer(line):
            group = m.lastgroup
            start = m.start()
            if tokens and start < tokens[-1][0] + tokens[-1][1]:
                continue
            if group == "word":
                named = by_place.get((index_ + 1, start + 1))
                if named is not None:
                    tokens.append((start, named[0], named[1]))
                elif m.group(0).lower() in words:
                    tokens.append((start, len(m.group(0)), "keyword"))
            elif group in ("comment", "string", "number"):
                tokens.append((start, len(m.group(0)), group))
                if group == "comment":
                    break
        for start, length, what in tokens:
            pos = lines.position(index_ + 1, start + 1)
            end = lines.position(index_ + 1, start + 1 + length)
            delta_line = pos.line - last_line
            delta_start = pos.character - last_start if delta_line == 0 else pos.character
            data += [delta_line, delta_start, end.character - pos.character, TOKEN_TYPES.index(what), 0]
            last_line, last_start = pos.line, pos.character
    return types.SemanticTokens(data=data)


# --- formatting and inlay hints ----------------------------------------------------------------------------------


def formatting(path: str, lines: Lines) -> list[types.TextEdit]:
    kind = kind_of(path)
    if kind not in ("mission", "domain"):
        return []
    formatted = format_text(kind, lines.text)
    if formatted is None or formatted == lines.text:
        return []
    last = len(lines.lines) - 1
    end = types.Position(line=last, character=Lines(lines.text, lines.encoding)._units(lines.lines[last]))
    return [types.TextEdit(range=types.Range(start=types.Position(line=0, character=0), end=end),
                           new_text=formatted)]


def inlay_hints(project: Project, path: str, lines: Lines, verified: dict[str, dict]) -> list[types.InlayHint]:
    """Each verified requirement's verdict and value at the end of its sentence (while its text is unchanged)."""
    read = project.mission(path)
    mission = read.result.mission
    if mission is None or not verified:
        return []
    out = []
    for req in mission.requirements:
        entry = verified.get(req.id)
        if entry is None or entry.get("text") != req.text:
            continue
        if req.id == "mission":  # the mission's completion: at the end of its header
            line = (read.header.span.end_line or read.header.span.line) if read.header is not None else 1
            position = lines.position(line, len(lines.line(line - 1)) + 1)
        else:
            line = req.span.end_line or req.span.line
            position = lines.position(line, req.span.end_column or len(lines.line(line - 1)) + 1)
        label = f"{verdict_of(entry)}: {format_value(entry.get('value'))}"
        out.append(types.InlayHint(position=position, label=label, padding_left=True))
    return out
