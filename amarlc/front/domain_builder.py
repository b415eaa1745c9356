"""Resolving a domain file into a `Domain`: names, references, numbers, connectivity.

The file is parsed with recovery (a syntax error per statement) into typed declarations
(`amarlc.front.domain_syntax`). A first pass reads them in file order: it declares names, reads numbers and
imports matrices and maps. Resolution rules then check what refers to what, each returning its diagnostics,
so one run reports every independent error, in file order. A name whose declaration may have been lost to
an earlier error (it is in the text of a statement that did not parse, or its declaration was refused) is
excused: a use of it is not reported again as unknown. A domain in error still yields the part of it that
resolved, for editors.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path
from typing import Collection, Iterable, Mapping, Sequence

from amarlc.diagnostics import (
    NO_LINES,
    AmarlcError,
    Collector,
    Diagnostic,
    Severity,
    SourceLines,
    Span,
    char_name,
    did_you_mean,
    read_input,
    unknown,
    unprintable,
    without_bom,
)
from amarlc.front.domain import (
    ONE,
    SPECIAL_ATTRIBUTES,
    ZERO,
    Agent,
    AgentType,
    Attributes,
    Domain,
    Flag,
    Location,
    LocationSet,
    Reference,
    Route,
)
from amarlc.front.domain_syntax import (
    AgentDecl,
    AgentTypeDecl,
    Attribute,
    CostsDecl,
    Declaration,
    DomainNameDecl,
    FlagsAtDecl,
    KindDecl,
    LocationsDecl,
    MapImportDecl,
    MatrixImportDecl,
    MovementDecl,
    Name,
    NamedFlagsDecl,
    Number,
    RouteDecl,
    ZoneDecl,
    domain_declarations,
)
from amarlc.front.sources.gridmap import GridMap, load_gridmap
from amarlc.front.sources.matrix import MatrixWorld, import_matrix
from amarlc.front.syntax import BOUNDARIES, parse_recovering
from amarlc.names import identifier_problem
from amarlc.numeric import decimal_text, limit_words, read_value, too_large


@dataclass(frozen=True)
class DomainResult:
    """A domain as far as it could be read: the Domain (partial when the file has errors, None when not even
    its locations could be read) and every diagnostic (errors and warnings, in file order). What the mission
    loader and the language server use: it never raises for a mistake in the file. `imports`: the maps and matrices
    its import statements name (paths as reached from the domain file), also when they could not be read; `lines`:
    what the reading may quote."""

    domain: Domain | None
    diagnostics: tuple[Diagnostic, ...]
    imports: tuple[str, ...] = ()
    lines: SourceLines = field(default=NO_LINES, compare=False, repr=False)

    @property
    def errors(self) -> tuple[Diagnostic, ...]:
        return tuple(d for d in self.diagnostics if d.severity == Severity.ERROR)


def read_domain(path: str | Path, text: str | None = None, explicit: bool = True,
                lines: SourceLines | None = None) -> DomainResult:
    """Read and resolve a domain file (or `text` as that file), collecting every diagnostic. `explicit`: the
    user named the file (its lines are quoted in diagnostics); a mission's `uses` is not explicit, and its
    file is quoted only when some statement of it parsed (syntax.parse_recovering). `lines`: the reading's record of
    what may be quoted, when the domain is read as part of a mission's reading (then the mission's reading quotes
    the diagnostics); without, the domain's own diagnostics are quoted."""
    path = Path(path)
    if text is None:
        read = read_input(path, "domain file", Span(str(path), 1, 1))
        if isinstance(read, Diagnostic):
            if read.code == "E0001":
                read = Diagnostic("domain file not found", read.span, Severity.ERROR, None, "E0001")
            return DomainResult(None, (read,))
        text = read
    return resolve_domain(without_bom(text), str(path), explicit, lines)


def load_domain(path: str | Path) -> Domain:
    """The domain of a file; raises AmarlcError with every diagnostic when it has errors."""
    return _checked(read_domain(path))


def parse_domain(text: str, file: str = "<domain>") -> Domain:
    """The domain of `text`, read as the file `file`; raises AmarlcError with every diagnostic on errors."""
    return _checked(resolve_domain(text, file))


def _checked(result: DomainResult) -> Domain:
    if result.errors or result.domain is None:
        raise AmarlcError(list(result.diagnostics))
    return result.domain


def resolve_domain(text: str, file: str, explicit: bool = True, lines: SourceLines | None = None,
                   read=None) -> DomainResult:
    """The domain of `text`, read as the file `file`. `read(path, what, span)` reads the maps and matrices it
    imports (the text, or the diagnostic why not; None: from disk): an adaptation's true world is its believed
    domain over another map."""
    own = lines is None
    lines = SourceLines() if own else lines
    parsed = parse_recovering("domain", text, file, what="domain file", explicit=explicit, lines=lines)
    declarations = domain_declarations(parsed.tree, file)
    builder = DomainBuilder(file, Unparsed.of(text, declarations) if parsed.diagnostics else Unparsed(), lines, read)
    for declaration in declarations:
        builder.read(declaration)
    domain, diagnostics = builder.resolve(had_syntax_errors=bool(parsed.diagnostics))
    ordered = in_file_order([*parsed.diagnostics, *diagnostics], file, builder.anchors)
    if own:
        ordered = lines.quote(ordered)
    imports = imported_files(declarations, file)
    if domain is not None:
        domain = replace(domain, warnings=tuple(d for d in ordered if d.severity == Severity.WARNING),
                         references=references(declarations, domain), imports=imports)
    return DomainResult(domain, ordered, imports, lines)


def imported_files(declarations: Iterable[Declaration], file: str) -> tuple[str, ...]:
    """The maps and matrices the import statements name, as paths reached from the domain file's folder."""
    out = [str(imported_path(d.path, file)) for d in declarations if isinstance(d, (MapImportDecl, MatrixImportDecl))]
    return tuple(dict.fromkeys(out))


def imported_path(path: Name, file: str) -> Path:
    """An imported file's path: relative to the domain file's folder."""
    return Path(path.text) if Path(path.text).is_absolute() else Path(file).parent / path.text


def in_file_order(diagnostics: Iterable[Diagnostic], file: str, anchors: Mapping[str, Span]) -> tuple[Diagnostic, ...]:
    """Diagnostics sorted by where they are in the domain file; those in an imported file sit at its import
    statement, in their own order."""

    def key(d: Diagnostic) -> tuple[int, int]:
        span = d.span
        if span is None:
            return (0, 0)
        if span.file != file:
            span = anchors.get(span.file, span)
        return (span.line, span.column)

    return tuple(sorted(diagnostics, key=key))


# --- what an error may have hidden ------------------------------------------------------------------------


@dataclass(frozen=True)
class Unparsed:
    """The statements that did not parse: whether there are any, and every word in their text."""

    failed: bool = False
    names: frozenset[str] = frozenset()

    def said(self, *keywords: str) -> bool:
        """Whether one of these keywords (lower case) is in a statement that did not parse."""
        return any(name.lower() in keywords for name in self.names)

    @classmethod
    def of(cls, text: str, declarations: Sequence[Declaration]) -> Unparsed:
        """Cut the text where `parse_recovering` cuts it; a part in which no declaration starts did not parse."""
        cuts = [0] + [m.start() for m in BOUNDARIES["domain"].finditer(text) if m.start() > 0] + [len(text)]
        parsed_lines = {d.span.line for d in declarations}
        names: set[str] = set()
        first = 1  # the part's first line, counted as the parts go (linear in the file)
        for a, b in zip(cuts, cuts[1:]):
            last = first + text.count("\n", a, max(a, b - 1))
            part_first, first = first, first + text.count("\n", a, b)
            if not any(line in parsed_lines for line in range(part_first, last + 1)):
                names.update(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", re.sub(r"(#|//)[^\n]*", "", text[a:b])))
        return cls(True, frozenset(names))


@dataclass(frozen=True)
class Excused:
    """Uses that are not reported as unknown, because an error already reported may have hidden their
    declaration."""

    names: frozenset[str] = frozenset()  # in a statement that did not parse, or refused when declared
    any_location: bool = False  # an import (a source of locations) did not parse or could not be read
    unparsed: bool = False  # some statement did not parse: it may have been the locations or the agents
    lost_agents: bool = False  # an agent statement did not parse: which agents exist, and their order, is unsure

    def location(self, name: str) -> bool:
        return self.any_location or name in self.names


class Namespace:
    """Locations, zones, costs, agent types, agents and flags share one namespace."""

    def __init__(self) -> None:
        self.declared: dict[str, tuple[str, Span]] = {}  # name -> (kind of thing, where)
        self.refused: set[str] = set()

    def declare(self, name: str, what: str, span: Span, standalone: bool = False) -> Diagnostic | None:
        """None when the name is now declared; else why not."""
        problem = identifier_problem(name, standalone)
        if problem:
            self.refused.add(name)
            return Diagnostic(f"'{name}' cannot be used as the name of a {what}: {problem}", span, Severity.ERROR, None,
                              "E0205")
        if name in self.declared:
            self.refused.add(name)
            prev_what, prev_span = self.declared[name]
            return Diagnostic(f"duplicate name '{name}': already declared as a {prev_what} at line {prev_span.line}",
                              span, Severity.ERROR,
                              "every location, zone, cost, agent type, agent and flag needs its own name", "E0204")
        self.declared[name] = (what, span)
        return None


@dataclass(frozen=True)
class FlagUse:
    """A flag to declare: named in the domain file, or a flag cell of the map (its location then stands at
    the map's import)."""

    name: str
    span: Span
    location: Name


# --- the first pass: declarations in file order ------------------------------------------------------------


class DomainBuilder:
    """Reads a domain file's declarations in file order (names declared, numbers read, matrices and maps
    imported); `resolve` then applies the resolution rules."""

    def __init__(self, file: str, unparsed: Unparsed, lines: SourceLines | None = None, read=None):
        self.file = file
        self.unparsed = unparsed
        self.lines = lines  # the reading's record of the files its diagnostics may quote
        self.read_import = read  # how an imported map or matrix is read (None: from disk; resolve_domain)
        self.diag = Collector()
        self.namespace = Namespace()
        self.name = Path(file).stem
        self.locations: list[Location] = []
        self.zones: list[LocationSet] = []
        self.kinds: list[LocationSet] = []
        self.costs: list[str] = []
        self.types: list[AgentType] = []
        self.agents: list[AgentDecl] = []
        self.routes: list[RouteDecl] = []
        self.flags: list[FlagUse] = []
        self.movement: MovementDecl | None = None
        self.imported_routes: list[Route] = []
        self.grid: GridMap | None = None
        self.import_failed = False
        self.members: list[Name] = []  # locations of zones and kinds, and avoided by agent types
        self.anchors: dict[str, Span] = {}  # an imported file -> the path in its import statement

    def excused(self) -> Excused:
        unparsed = self.unparsed
        return Excused(unparsed.names | frozenset(self.namespace.refused),
                       self.import_failed or unparsed.said("routes", "from", "matrix", "map"), unparsed.failed,
                       unparsed.said("agent"))

    def read(self, decl: Declaration) -> None:
        match decl:
            case DomainNameDecl():
                bad = unprintable(decl.name.text)
                if bad is not None:  # the name goes into the header comments of the generated files
                    self.diag.error(f"a domain's name cannot contain the character {char_name(bad)}", decl.name.span,
                                    code="E0106")
                else:
                    self.name = decl.name.text
            case LocationsDecl():
                for name in decl.names:
                    self.add_location(name.text, name.span)
            case ZoneDecl():
                if self.declare(decl.name.text, "zone", decl.name.span):
                    self.add_set(LocationSet(decl.name.text, True, tuple(m.text for m in decl.members),
                                             decl.name.span), decl)
            case KindDecl():
                self.read_kind(decl)
            case CostsDecl():
                self.read_costs(decl)
            case AgentTypeDecl():
                self.read_agent_type(decl)
            case AgentDecl():
                self.agents.append(decl)
            case RouteDecl():
                self.routes.append(decl)
            case NamedFlagsDecl():
                self.flags.extend(FlagUse(name.text, name.span, decl.location) for name in decl.names)
            case FlagsAtDecl():
                self.flags.extend(FlagUse(f"flag_{loc.text}", loc.span, loc) for loc in decl.locations)
            case MovementDecl():
                self.read_movement(decl)
            case MatrixImportDecl():
                self.read_matrix(decl)
            case MapImportDecl():
                self.read_map(decl)

    def declare(self, name: str, what: str, span: Span, standalone: bool = False) -> bool:
        problem = self.namespace.declare(name, what, span, standalone)
        if problem is not None:
            self.diag.diagnostics.append(problem)
        return problem is None

    def add_location(self, name: str, span: Span) -> None:
        if self.declare(name, "location", span):
            self.locations.append(Location(name, len(self.locations), span))

    def add_set(self, location_set: LocationSet, decl: ZoneDecl | KindDecl) -> None:
        (self.zones if location_set.is_zone else self.kinds).append(location_set)
        self.members.extend(decl.members)

    def read_kind(self, decl: KindDecl) -> None:
        phrase = decl.words.text.lower()
        if any(k.name == phrase for k in self.kinds):
            self.diag.error(f"kind '{phrase}' is declared twice", decl.words.span, code="E0204")
            return
        self.add_set(LocationSet(phrase, False, tuple(m.text for m in decl.members), decl.words.span), decl)

    def read_costs(self, decl: CostsDecl) -> None:
        for name in decl.names:
            if name.text.lower() in SPECIAL_ATTRIBUTES:
                self.diag.error(f"'{name.text}' is built in and need not be declared as a cost", name.span,
                                code="E0212")
                continue
            if self.declare(name.text, "cost", name.span, standalone=True):
                self.costs.append(name.text)

    def failed(self, *results: object) -> bool:
        """Whether a resolution failed, reporting why."""
        wrong = problems(*results)
        self.diag.extend(wrong or ())
        return wrong is not None

    def read_agent_type(self, decl: AgentTypeDecl) -> None:
        factors: dict[str, Fraction] = {}
        for factor in decl.factors:
            key = attribute_key(factor.key, self.costs, self.excused())
            value = read_number(factor.value, f"multiplier of {key if isinstance(key, str) else None}")
            if self.failed(key, value):
                continue
            if value < 0:
                self.diag.error(f"a multiplier cannot be negative (got {decimal_text(value)})", factor.value.span,
                                code="E0206")
                continue
            factors[key] = value
        self.members.extend(decl.avoids)
        if self.declare(decl.name.text, "agent type", decl.name.span):
            self.types.append(AgentType(decl.name.text, factors, frozenset(a.text for a in decl.avoids),
                                        decl.name.span))

    def read_movement(self, decl: MovementDecl) -> None:
        if self.movement is not None and self.movement.may_stop != decl.may_stop:
            previous = self.movement.span.line
            self.diag.error("the movement rule is given twice, differently", decl.span,
                            hint=f"keep one of 'agents must move' and 'agents may stop' (line {previous})",
                            code="E0212")
        self.movement = decl

    def read_matrix(self, decl: MatrixImportDecl) -> None:
        scales: dict[str, Fraction] = {}
        wrong = False
        for scale in decl.scales:
            key = scale.key.text.lower()
            value = read_number(scale.divisor, f"{key} divisor")
            if self.failed(value):
                wrong = True
            elif value <= 0:
                self.diag.error("a divisor must be positive", scale.divisor.span, code="E0206")
                wrong = True
            else:
                scales[key] = value
        if wrong:  # read with a wrong scale, every cell would be in error
            self.import_failed = True
            return
        path = self.imported(decl.path)
        names = [n.text for n in decl.names] if decl.names is not None else None
        world = import_matrix(path, decl.path.span, scales, names, self.diag, self.lines, self.read_import)
        if world is None:
            self.import_failed = True
            return
        self.merge_imported_locations(world.locations, decl.path.span)
        self.imported_routes.extend(matrix_routes(world))

    def read_map(self, decl: MapImportDecl) -> None:
        per_step: dict[str, Fraction] = {}
        for attr in decl.per_step:
            key = attribute_key(attr.key, self.costs, self.excused())
            value = read_number(attr.value, "cost per step")
            if not self.failed(key, value) and (key == "risk" or key in self.costs):
                per_step[key] = value
        grid = load_gridmap(self.imported(decl.path), decl.path.span, per_step, self.diag, self.lines, self.read_import)
        if grid is not None and self.grid is not None:
            self.diag.error("only one map can be imported", decl.path.span, code="E0212")
            grid = None
        if grid is None:
            self.import_failed = True
            return
        self.grid = grid
        self.merge_imported_locations([room.name for room in grid.rooms], decl.path.span)
        self.imported_routes.extend(map_routes(grid))
        self.flags.extend(FlagUse(name, grid.cell_span(name), Name(room, decl.path.span))
                          for name, room in grid.flag_cells())

    def imported(self, path: Name) -> Path:
        """An imported file's path (relative to the domain file's folder), remembered for the diagnostics' order."""
        full = imported_path(path, self.file)
        self.anchors[str(full)] = path.span
        return full

    def merge_imported_locations(self, names: Iterable[str], span: Span) -> None:
        known = {loc.name for loc in self.locations}
        for name in names:
            if name not in known:
                self.add_location(name, span)

    # --- resolution ---------------------------------------------------------------------------------------
    def resolve(self, had_syntax_errors: bool) -> tuple[Domain | None, list[Diagnostic]]:
        """The domain (None without locations: there is nothing to edit) and every diagnostic of the file,
        syntax errors aside."""
        excused = self.excused()
        diags = list(self.diag.diagnostics)
        if not self.locations:
            if not (excused.unparsed or excused.any_location):
                diags.append(Diagnostic("the domain declares no locations", Span(self.file, 1, 1), Severity.ERROR,
                                        "add 'locations a b c', or import routes from a matrix or a map", "E0211"))
            excused = replace(excused, any_location=True)  # every use of a location would say the same
        known = dict.fromkeys(loc.name for loc in self.locations)  # in declaration order, O(1) membership
        diags += unknown_locations(self.members, known, excused)
        diags += repeated_members(self.zones + self.kinds)

        per_declaration, types, found = resolve_agents(self.agents, self.types, known, self.namespace, excused)
        agents = [a for a in per_declaration if a is not None]
        diags += found
        if not self.agents and not excused.unparsed:
            diags.append(Diagnostic("the domain declares no agents", Span(self.file, 1, 1), Severity.ERROR,
                                    "add e.g. 'agent r0 at p1'", "E0211"))
        if self.grid is not None:
            diags += check_map_starts(self.grid, self.agents, per_declaration, excused)

        routes = list(self.imported_routes)
        for decl in self.routes:
            resolved, found = resolve_route(decl, types, self.costs, known, excused)
            routes += resolved
            diags += found
        diags += check_route_keys(routes)
        flags, found = resolve_flags(self.flags, known, self.namespace, excused)
        diags += found
        diags += check_ranges(routes, types.values())

        in_use = {a.type for a in agents}
        domain = Domain(
            name=self.name,
            file=self.file,
            locations=tuple(self.locations),
            zones=tuple(only_known(z, known) for z in self.zones),
            kinds=tuple(only_known(k, known) for k in self.kinds),
            costs=tuple(self.costs),
            agent_types=tuple(t for t in types.values() if not t.implicit or t.name in in_use),
            agents=tuple(agents),
            routes=tuple(routes),
            flags=tuple(flags),
            agents_may_stop=self.movement is not None and self.movement.may_stop,
            grid=self.grid,
            spans={name: span for name, (_, span) in self.namespace.declared.items()},
        )
        if not had_syntax_errors and not any(d.severity == Severity.ERROR for d in diags):
            diags += check_connectivity(domain)
        return (domain if self.locations else None), diags


# --- the resolution rules ----------------------------------------------------------------------------------


def unknown_location(name: Name, known: Collection[str], excused: Excused) -> list[Diagnostic]:
    if name.text in known or excused.location(name.text):
        return []
    return [unknown("location", name.text, name.span, known, code="E0201")]


def unknown_locations(uses: Iterable[Name], known: Collection[str], excused: Excused) -> list[Diagnostic]:
    """The locations named by zones, kinds and agent types' avoids must be declared."""
    return [d for name in uses for d in unknown_location(name, known, excused)]


def repeated_members(sets: Iterable[LocationSet]) -> list[Diagnostic]:
    return [Diagnostic(f"{'zone' if s.is_zone else 'kind'} '{s.name}' lists a location twice", s.span, Severity.WARNING,
                       None, "W0201")
            for s in sets if len(set(s.locations)) != len(s.locations)]


def only_known(location_set: LocationSet, known: Collection[str]) -> LocationSet:
    return replace(location_set, locations=tuple(n for n in location_set.locations if n in known))


def resolve_agents(decls: Sequence[AgentDecl], declared_types: Sequence[AgentType], known: Collection[str],
                   names: Namespace, excused: Excused
                   ) -> tuple[list[Agent | None], dict[str, AgentType], list[Diagnostic]]:
    """Per declaration its agent (None when it is in error), the agent types by name (with an implicit type
    'agent' for agents declared without one) and the diagnostics: unknown types and starts, starts the type
    avoids, names already taken."""
    types = {t.name: t for t in declared_types}
    diags: list[Diagnostic] = []
    agents: list[Agent | None] = []
    count = 0
    for decl in decls:
        agents.append(None)
        name, start = decl.name.text, decl.start.text
        if decl.type is None:
            if "agent" not in types:
                types["agent"] = AgentType("agent", {}, frozenset(), decl.name.span, implicit=True)
            type_name = "agent"
        else:
            type_name = decl.type.text
            if type_name not in types:
                if type_name not in excused.names:
                    diags.append(unknown("agent type", type_name, decl.type.span,
                                         [t for t in types if not types[t].implicit], code="E0202"))
                continue
        problem = names.declare(name, "agent", decl.name.span, standalone=True)
        if problem is not None:
            diags.append(problem)
            continue
        missing = unknown_location(decl.start, known, excused)
        if missing or start not in known:
            diags += missing
            continue
        avoids = types[type_name].avoids
        if start in avoids:
            diags.append(Diagnostic(
                f"agent '{name}' starts at '{start}', where agents of type '{type_name}' may not be",
                decl.start.span, Severity.ERROR, f"type '{type_name}' avoids {', '.join(sorted(avoids))}", "E0209"))
            continue
        agents[-1] = Agent(name, type_name, start, count, decl.name.span)
        count += 1
    return agents, types, diags


def check_map_starts(grid: GridMap, decls: Sequence[AgentDecl], agents: Sequence[Agent | None],
                     excused: Excused) -> list[Diagnostic]:
    """Start markers in the map ('1': the first agent declared, or a legend's 'start r0') must agree with the
    domain's agents and their start rooms."""
    diags = []
    for key, cell in sorted(grid.starts.items(), key=lambda kv: str(kv[0])):
        if isinstance(key, int):
            if excused.lost_agents:
                continue
            at = key - 1 if 1 <= key <= len(decls) else None
            marker = str(key)
        else:
            at = next((i for i, d in enumerate(decls) if d.name.text == key), None)
            marker = f"start {key}"
            if at is None and key in excused.names:
                continue
        if at is None:
            diags.append(Diagnostic(f"the map has a start marker '{marker}' but no such agent is declared",
                                    grid.span_of_cell(cell), Severity.ERROR, None, "E0209"))
            continue
        agent = agents[at]
        if agent is None:
            continue  # the agent's declaration is in error, reported already
        room = grid.room_of[cell]
        if room != agent.start:
            diags.append(Diagnostic(f"agent '{agent.name}' starts at '{agent.start}', but its start marker '{marker}' "
                                    f"in the map is in room '{room}'", agent.span, Severity.ERROR, None, "E0209"))
    return diags


def problems(*results: object) -> list[Diagnostic] | None:
    """None when every result is a value; else the diagnostics of those that are not. A resolution that
    fails gives a list of diagnostics, empty when the failure is excused."""
    failed = [r for r in results if isinstance(r, list)]
    return [d for r in failed for d in r] if failed else None


def read_number(number: Number, what: str) -> Fraction | list[Diagnostic]:
    value = read_value(number.text)
    if isinstance(value, str):
        code = "E0207" if value.endswith("is not a number") else "E0104"
        return [Diagnostic(f"{value} ({what})", number.span, Severity.ERROR, None, code)]
    return value


def attribute_key(name: Name, costs: Sequence[str], excused: Excused) -> str | list[Diagnostic]:
    """A declared cost or one of the built-in attributes; else the diagnostics (none when excused)."""
    text = name.text
    if text.lower() in SPECIAL_ATTRIBUTES:
        return text.lower()
    if text in costs:
        return text
    if text in excused.names:
        return []
    hint = did_you_mean(text, list(costs) + list(SPECIAL_ATTRIBUTES))
    if hint is None:
        hint = f"declare it first with 'cost {text}'" if not costs else (
            f"declared costs: {', '.join(costs)}; declare new ones with 'cost {text}'")
    return [Diagnostic(f"unknown cost '{text}'", name.span, Severity.ERROR, hint, "E0203")]


def attribute_values(attributes: Iterable[Attribute], what: str, costs: Sequence[str], excused: Excused
                     ) -> tuple[dict[str, Fraction], list[Diagnostic]]:
    """The values of a route's (or an override's) attributes, each in its range."""
    values: dict[str, Fraction] = {}
    diags: list[Diagnostic] = []
    for attr in attributes:
        key = attribute_key(attr.key, costs, excused)
        value = read_number(attr.value, what)
        wrong = problems(key, value)
        if wrong is not None:
            diags += wrong
            continue
        if key in values:
            diags.append(Diagnostic(f"{key} is given twice for {what}", attr.key.span, Severity.ERROR, None, "E0212"))
            continue
        if key in ("risk", "damage"):
            if not (0 <= value <= 1):
                diags.append(Diagnostic(f"{key} must be a probability in [0, 1], got {decimal_text(value)}",
                                        attr.value.span, Severity.ERROR, "percentages are written like 5%", "E0206"))
                continue
        elif value < 0:
            label = "reward" if key == "reward" else f"cost '{key}'"
            diags.append(Diagnostic(f"{label} cannot be negative, got {decimal_text(value)}", attr.value.span,
                                    Severity.ERROR, None, "E0206"))
            continue
        values[key] = value
    return values, diags


def resolve_route(decl: RouteDecl, types: Mapping[str, AgentType], costs: Sequence[str], known: Collection[str],
                  excused: Excused) -> tuple[list[Route], list[Diagnostic]]:
    """A route declaration's routes (two for '<->'), none when it is in error, and its diagnostics."""
    src, dst = decl.source.text, decl.target.text
    diags = unknown_location(decl.source, known, excused) + unknown_location(decl.target, known, excused)
    ok = src in known and dst in known
    problem = identifier_problem(decl.name.text, False) if decl.name is not None else None
    if problem:
        diags.append(Diagnostic(f"'{decl.name.text}' cannot be a route name: {problem}", decl.name.span, Severity.ERROR,
                                None, "E0205"))
        ok = False
    what = f"route {src} {decl.arrow} {dst}"
    values, found = attribute_values(decl.attributes, what, costs, excused)
    diags += found
    attrs = Attributes(tuple((c, values[c]) for c in costs if c in values), values.get("risk", ZERO),
                       values.get("damage", ZERO), values.get("reward", ZERO))
    overrides: list[tuple[str, dict[str, Fraction]]] = []
    for override in decl.overrides:
        type_name = override.type.text
        if type_name not in types:
            if type_name not in excused.names:
                diags.append(unknown("agent type", type_name, override.type.span, list(types), code="E0202"))
            continue
        values, found = attribute_values(override.attributes, f"{what} for {type_name}", costs, excused)
        diags += found
        overrides.append((type_name, values))
    if not ok:
        return [], diags
    if src == dst:
        return [], diags + [Diagnostic(f"a route cannot lead from '{src}' to itself", decl.span, Severity.ERROR, None,
                                       "E0208")]
    name = decl.name.text if decl.name else None
    out = [Route(src, dst, attrs, decl.span, name, tuple(overrides))]
    if decl.arrow == "<->":
        out.append(Route(dst, src, attrs, decl.span, name, tuple(overrides)))
    return out, diags


def check_route_keys(routes: Sequence[Route]) -> list[Diagnostic]:
    """Parallel routes (the same source and target) need names, each its own."""
    by_pair: dict[tuple[str, str], list[Route]] = {}
    for r in routes:
        by_pair.setdefault((r.source, r.target), []).append(r)
    diags = []
    for (src, dst), group in by_pair.items():
        if len(group) == 1:
            continue
        names = [r.name for r in group]
        if None in names:
            diags.append(Diagnostic(
                f"there are {len(group)} routes from '{src}' to '{dst}'; parallel routes need names", group[1].span,
                Severity.ERROR, f"name each one, e.g. 'route north: {src} -> {dst}: ...'", "E0208"))
        elif len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            diags.append(Diagnostic(f"route '{dup}' from '{src}' to '{dst}' is declared twice", group[-1].span,
                                    Severity.ERROR, None, "E0204"))
    return diags


def resolve_flags(uses: Sequence[FlagUse], known: Collection[str], names: Namespace, excused: Excused
                  ) -> tuple[list[Flag], list[Diagnostic]]:
    flags: list[Flag] = []
    diags: list[Diagnostic] = []
    for use in uses:
        missing = unknown_location(use.location, known, excused)
        if missing or use.location.text not in known:
            diags += missing
            continue
        problem = names.declare(use.name, "flag", use.span)
        if problem is not None:
            diags.append(problem)
            continue
        flags.append(Flag(use.name, use.location.text, use.span))
    return flags, diags


def check_ranges(routes: Iterable[Route], types: Iterable[AgentType]) -> list[Diagnostic]:
    """Risk and damage must stay in [0, 1] for every agent type that uses the route (multipliers and
    overrides included), and costs and rewards within numeric.MAX_VALUE (a multiplier, or a map's cost per
    step times the steps of a crossing, can push them beyond what a generated model holds)."""
    types = list(types)
    diags = []
    for route in routes:
        for t in types:
            if route.source in t.avoids or route.target in t.avoids:
                continue
            override = dict(route.overrides).get(t.name, {})
            for key in ("risk", "damage"):
                value = override.get(key, getattr(route.attributes, key) * t.factors.get(key, ONE))
                if not (0 <= value <= 1):
                    diags.append(Diagnostic(
                        f"{key} of route {route.source} -> {route.target} for agent type '{t.name}' is "
                        f"{decimal_text(value)}, outside [0, 1]", route.span, Severity.ERROR,
                        "a multiplier or override makes it exceed 1" if value > 1 else None, "E0206"))
            for key, base in (*route.attributes.costs, ("reward", route.attributes.reward)):
                value = override.get(key, base * t.factors.get(key, ONE))
                if too_large(value):
                    diags.append(Diagnostic(
                        f"{'reward' if key == 'reward' else f'cost {key!r}'} of route {route.source} -> "
                        f"{route.target} for agent type '{t.name}' is too large: {limit_words()}", route.span,
                        Severity.ERROR, None, "E0104"))
                    break
    return diags


def check_connectivity(domain: Domain) -> list[Diagnostic]:
    """Every flag must be reachable by some agent (networkx on each type's movement graph)."""
    if not domain.agents:
        return []
    reachable = domain.reachable_from_starts()
    return [Diagnostic(f"flag '{flag.name}' at '{flag.location}' cannot be reached: no agent has a route to it "
                       "from its start", flag.span, Severity.ERROR,
                       "add a route to it, or check the agents' start locations and avoided locations", "E0209")
            for flag in domain.flags if flag.location not in reachable]


# --- imported routes and references ------------------------------------------------------------------------


def matrix_routes(world: MatrixWorld) -> list[Route]:
    return [Route(m.source, m.target, Attributes((), m.risk, ZERO, m.reward), m.span, origin="matrix")
            for m in world.moves]


def map_routes(grid: GridMap) -> list[Route]:
    """A route per crossing of a passage, named door<passage> when several passages join the same two rooms;
    its costs are the map's costs per step times the crossing's steps."""
    out = []
    pairs = Counter((c.source, c.target) for c in grid.crossings)
    for c in grid.crossings:
        parallel = pairs[(c.source, c.target)] > 1
        costs = tuple((name, value * c.steps) for name, value in sorted(grid.per_step.items()) if name != "risk")
        risk = min(ONE, c.risk + grid.per_step.get("risk", ZERO) * c.steps)
        out.append(Route(c.source, c.target, Attributes(costs, risk, c.damage, ZERO), grid.passages[c.passage].span,
                         name=f"door{c.passage}" if parallel else None, origin="map"))
    return out


def references(declarations: Iterable[Declaration], domain: Domain) -> tuple[Reference, ...]:
    """Every use, in the domain file, of a location, agent type or cost the domain declares, in file order."""
    uses: list[tuple[str, Name]] = []
    for decl in declarations:
        match decl:
            case KindDecl() | ZoneDecl():
                uses += [("location", m) for m in decl.members]
            case AgentTypeDecl():
                uses += [("cost", f.key) for f in decl.factors] + [("location", a) for a in decl.avoids]
            case AgentDecl():
                uses += ([("agent type", decl.type)] if decl.type else []) + [("location", decl.start)]
            case RouteDecl():
                uses += [("location", decl.source), ("location", decl.target)]
                uses += [("cost", a.key) for a in decl.attributes]
                for override in decl.overrides:
                    uses += [("agent type", override.type)] + [("cost", a.key) for a in override.attributes]
            case NamedFlagsDecl():
                uses.append(("location", decl.location))
            case FlagsAtDecl():
                uses += [("location", loc) for loc in decl.locations]
            case MapImportDecl():
                uses += [("cost", a.key) for a in decl.per_step]
    declared = {"location": set(domain.location_names), "cost": set(domain.costs),
                "agent type": {t.name for t in domain.agent_types if not t.implicit}}
    found = [Reference(kind, name.text, name.span) for kind, name in uses if name.text in declared[kind]]
    return tuple(sorted(found, key=lambda r: (r.span.line, r.span.column)))
