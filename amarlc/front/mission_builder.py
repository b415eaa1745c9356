"""Resolving a mission's typed syntax into a Mission, in three steps that any reading runs in this order.

1. `resolve_header`: the domain or the user's model the header names (`Against`, what the requirements are
   resolved against), read through the reader's provider of files (`front.reader`).
2. `resolve_requirements`: a run of requirement declarations (the whole file, or one part of it when the language
   server reads part by part), goals and requirements in file order; a requirement whose resolution fails is left
   out and the others go on (`Resolved`).
3. `build_mission`: the file-wide checks (a mission that states no goal, a name that cannot go into a generated
   file) and the Mission, from the header and every part's resolution.

When the domain or model cannot be read, requirements are still checked for what does not depend on it (IDs,
bounds, step intervals, the shape of goals), and no Mission is made.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from amarlc.diagnostics import (
    MAX_MODEL_BYTES,
    AmarlcError,
    Collector,
    Diagnostic,
    Severity,
    Span,
    char_name,
    did_you_mean,
    file_problem,
    printable,
    unprintable,
)
from amarlc.front.domain import Domain, reachable
from amarlc.front.domain_builder import DomainResult
from amarlc.front.mission import Goal, Mission, ModelDescriber, ModelInfo, Requirement
from amarlc.front.objectives import COMPLETION
from amarlc.front.mission_syntax import (
    EndGoal,
    Header,
    NounPhrase,
    Obligation,
    Pctl,
    Refused,
    RequirementDecl,
    Sentence,
    UsesDomain,
    UsesModel,
)
from amarlc.front.pctl_text import (
    filter_arguments,
    multi_problem,
    offset_span,
    pctl_nesting,
    strip_comment,
    top_level_boolean,
)
from amarlc.front.requirements import PATTERN_PREDICATES, Reading, Setting, Translation, translate
from amarlc.front.requirements.base import TIME_UNITS, Probability, Quantifier, RequirementKind, StateFilter
from amarlc.front.syntax import MAX_NESTING
from amarlc.front.vocabulary import ConditionReader, Vocabulary
from amarlc.ir import formula as fm
from amarlc.ir.cond import And, Cond, FlagsCollected, Not, Visited, all_of
from amarlc.ir.formula import Atom, F, Formula, G, Prob, Reward
from amarlc.ir.pctl import storm_text as storm
from amarlc.names import identifier_problem
from amarlc.numeric import MAX_COUNT, decimal_text, read_value

# the domain a mission names, read by the reader (its buffer, its file, or a Domain value given for its path), or
# why it cannot be read
DomainSource = Callable[[Path, Span], "DomainResult | Diagnostic"]


# --- 1. the header ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Against:
    """What a mission's requirements are resolved against: its domain, or its model, or neither when that could
    not be read (`setting.unavailable`); the header's own diagnostics; the domain's reading (its diagnostics come
    first in the mission's)."""

    setting: Setting
    diagnostics: tuple[Diagnostic, ...] = ()
    domain: Domain | None = None
    vocab: Vocabulary | None = None
    model: ModelInfo | None = None
    uses_model: bool = False
    domain_result: DomainResult | None = None
    domain_file: str | None = None  # the domain the header names (as reached from the mission's folder)
    domain_in_error: bool = False  # `domain` is the part of a domain in error that could be read


def source_path(header: Header, file: str) -> Path:
    """The file a header's `uses` names: relative to the mission's folder."""
    path = Path(header.source.path)
    return path if path.is_absolute() else Path(file).parent / path


def resolve_header(header: Header | None, file: str, domains: DomainSource,
                   describe_model: ModelDescriber | None) -> Against:
    """The domain or model the header names; an empty Setting when that cannot be done."""
    if header is None:
        return Against(Setting())
    diag = Collector()
    path = source_path(header, file)
    source = header.source
    if isinstance(source, UsesDomain):
        read = domains(path, source.path_span)
        if isinstance(read, Diagnostic):
            return Against(Setting(), (_relative(read),), domain_file=str(path))
        if read.domain is None or (read.errors and not read.lines.words()):  # nothing of it to resolve against
            return Against(Setting(), domain_result=read, domain_file=str(path))
        vocab = Vocabulary(read.domain)  # a domain in error: resolved against the part of it that could be read
        return Against(Setting(vocab, "mdp"), (), read.domain, vocab, domain_result=read, domain_file=str(path),
                       domain_in_error=bool(read.errors))
    model = _model(source, path, diag, describe_model)
    if model is None:
        return Against(Setting(), tuple(diag.diagnostics), uses_model=True)
    setting = Setting(None, model.model_type, frozenset(model.labels), frozenset(model.rewards), model.names,
                      model.constant_values, model.time_unit)
    return Against(setting, tuple(diag.diagnostics), model=model, uses_model=True)


def _model(source: UsesModel, path: Path, diag: Collector, describe_model: ModelDescriber | None) -> ModelInfo | None:
    """A user's model as Storm describes it, with the constants and time unit the header gives; None after
    reporting why it cannot be used."""
    found = file_problem(path, MAX_MODEL_BYTES)  # Storm reads the file itself: nothing unbounded, no FIFO
    if found is not None:
        code, why = found
        message = f"model file '{printable(str(path))}' {why}" if code == "E0001" else \
            f"cannot read model file '{printable(str(path))}': {why}"
        diag.diagnostics.append(_relative(Diagnostic(message, source.path_span, code=code)))
        return None
    if describe_model is None:
        diag.error("this mission uses an existing model; check it with amarlc compile/check/explain",
                   source.path_span, code="E0403")
        return None
    constants: dict[str, str] = {}
    twice = False
    for c in source.constants:
        if c.name in constants:
            diag.error(f"constant '{c.name}' is defined twice", c.span, code="E0601")
            twice = True
        value = read_value(c.value)
        if isinstance(value, str):
            diag.error(value, c.span, code="E0104")
            twice = True
        constants[c.name] = c.value
    if twice:
        return None
    try:
        info = describe_model(path, source.path_span, constants)
    except AmarlcError as exc:
        diag.extend(exc.diagnostics)
        return None
    unit = _time_unit(source, info.model_type, diag)
    return ModelInfo(info.path, info.kind, info.model_type, info.labels, info.rewards, info.variables,
                     tuple(sorted(constants.items())), info.constant_values, unit, info.types)


def _time_unit(source: UsesModel, model_type: str, diag: Collector) -> str | None:
    """The unit `with time in seconds` declares for a continuous-time model's clock (None: not declared, or
    an error reported)."""
    if source.time_unit is None:
        return None
    word = source.time_unit.words[0].lower()
    if word not in TIME_UNITS:
        diag.error(f"'{word}' is not a unit of time", source.time_unit.span,
                   hint=did_you_mean(word, ["seconds", "minutes", "hours", "days", "milliseconds"]) or
                   "say e.g. 'with time in seconds'", code="E0512")
        return None
    if model_type not in ("ctmc", "ma"):
        article = "an" if model_type.upper()[0] in "AEFHILMNORSX" else "a"
        diag.error(f"{article} {model_type.upper()} has no clock: its time is counted in steps",
                   source.time_unit.span,
                   hint="a unit of time is declared for CTMCs and Markov automata; drop 'time in ...'",
                   code="E0512")
        return None
    return word


# --- 2. the requirements -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Resolved:
    """A run of requirement declarations resolved: every diagnostic, the goals and requirements that resolved and
    the IDs it declared (where each is written), in file order."""

    diagnostics: tuple[Diagnostic, ...]
    goals: tuple[Goal, ...]
    requirements: tuple[Requirement, ...]
    ids: tuple[tuple[str, Span], ...]

    def moved(self, lines: int, file: str) -> Resolved:
        """The same resolution `lines` lines further down the file (its text moved, unchanged)."""
        if lines == 0:
            return self

        def at(span: Span | None) -> Span | None:
            return shift_span(span, lines, file)

        return Resolved(
            tuple(d if d.span is None else dataclasses.replace(d, span=at(d.span)) for d in self.diagnostics),
            tuple(dataclasses.replace(g, span=at(g.span)) for g in self.goals),
            tuple(dataclasses.replace(r, span=at(r.span), formula_span=at(r.formula_span))
                  for r in self.requirements),
            tuple((rid, at(s)) for rid, s in self.ids))


def shift_span(span: Span | None, lines: int, file: str) -> Span | None:
    """A span of `file` moved down by `lines` (a span in another file, or None, as it is)."""
    if span is None or lines == 0 or span.file != file:
        return span
    return Span(span.file, span.line + lines, span.column, None if span.end_line is None else span.end_line + lines,
                span.end_column)


def resolve_requirements(decls: Iterable[RequirementDecl], against: Against, file: str,
                         earlier: dict[str, Span] | None = None) -> Resolved:
    """Requirements resolved against the mission's domain or model. `earlier`: the IDs declared before these
    (where they are written), which these may not declare again; they are not in the result's `ids`."""
    resolver = RequirementResolver(file, against, dict(earlier or {}))
    for decl in decls:
        resolver.requirement(decl)
    if against.domain is not None:
        resolver.check_goal_reachability(against.domain)
    return Resolved(tuple(resolver.diag.diagnostics), tuple(resolver.goals), tuple(resolver.requirements),
                    tuple((rid, s) for rid, s in resolver.ids.items() if rid not in (earlier or {})))


class RequirementResolver:
    """Resolves requirement declarations one by one, collecting diagnostics, goals and requirements."""

    def __init__(self, file: str, against: Against, ids: dict[str, Span]):
        self.file = file
        self.setting = against.setting
        self.domain = against.domain
        self.vocab = against.vocab
        self.uses_model = against.uses_model
        self.diag = Collector()
        self.goals: list[Goal] = []
        self.requirements: list[Requirement] = []
        self.ids = ids

    # --- statements ---------------------------------------------------------------------
    def requirement(self, decl: RequirementDecl) -> None:
        rid, body, text, span = decl.id, decl.body, decl.text, decl.span
        problem = identifier_problem(rid, standalone=True)
        if problem:
            self.diag.error(f"'{rid}' cannot be a requirement ID: {problem}", decl.id_span, code="E0406")
            return
        if rid == "mission":
            self.diag.error("'mission' is the ID amarlc gives the mission-completion check", decl.id_span,
                            code="E0406")
            return
        if rid in self.ids:
            self.diag.error(f"duplicate requirement ID '{rid}' (first used at line {self.ids[rid].line})",
                            decl.id_span, code="E0406")
            return
        self.ids[rid] = decl.id_span
        if isinstance(body, Refused):
            self.diag.error(body.message, body.span, body.hint, code=body.code)
            return
        if isinstance(body, Pctl):
            self.pctl(rid, body, text, span)
            return
        if states_goal(body):
            self.goal(rid, body, text, span)
            return
        t = translate(self.setting, self.diag, rid, body)
        if t is not None:
            self.requirements.append(self.from_translation(rid, text, span, t))

    def from_translation(self, rid: str, text: str, span: Span, t: Translation) -> Requirement:
        verdict = "bound" if t.bound is not None else ("bool" if t.kind == RequirementKind.ACHIEVABILITY else None)
        formula = storm(t.formula) if t.formula is not None else ""
        if t.over is not None:
            formula = t.over.storm(formula)
        return Requirement(
            id=rid, text=text, span=span, kind=t.kind, formula=formula, labels=t.labels, verdict=verdict,
            note="; ".join(t.notes), bound=t.bound, reading=t.reading, readback=t.readback, ir=t.formula,
            checked=t.checked, objective=t.objective, tradeoff=t.tradeoff, selection=t.selection,
            state_rewards=t.state_rewards, over=t.over, complement=t.complement,
            divisor=t.formula.per[1] if isinstance(t.formula, Reward) and t.formula.per else None)

    def pctl(self, rid: str, body: Pctl, text: str, span: Span) -> None:
        formula = strip_comment(body.text).strip()
        lead = len(body.text) - len(body.text.lstrip())
        bad = unprintable(formula.replace("\t", " "))
        if bad is not None:
            self.diag.error(f"a PCTL formula cannot contain the character {char_name(bad)}",
                            offset_span(body.text_span, lead + formula.index(bad)), code="E0106")
            return
        depth, at = pctl_nesting(formula)
        if depth > MAX_NESTING:
            self.diag.error(f"the formula nests more than {MAX_NESTING} levels deep (Storm's parser would overflow "
                            "its stack)", offset_span(body.text_span, lead + at), code="E0105")
            return
        over = None
        if re.match(r"filter\s*\(", formula, re.I):
            over = self.pctl_filter(formula, body.text_span, lead)
            if over is None:
                return
        problem = multi_problem(formula)
        if problem is not None:
            message, at = problem
            self.diag.error(message, offset_span(body.text_span, lead + at), hint="say it in English: 'There is a "
                            "policy under which ... and ...', 'What is the maximum ... while ...?' or 'Trade off ... "
                            "against ...' (docs/requirements.md)", code="E0606")
            return
        note = ""
        if top_level_boolean(formula):
            self.diag.warning(
                f"requirement {rid}: Storm evaluates a PCTL formula in the initial state only, so '!a | P...' "
                "checks it there, not whenever a holds; for 'whenever', write "
                "P>=1 [G (!a | P...)] or say it in English ('Whenever ..., ...')", body.text_span, code="W0601")
            note = "evaluated in the initial state only"
        verdict = None if "=?" in formula else "bool"
        self.requirements.append(Requirement(rid, text, span, RequirementKind.PCTL, formula, (), verdict,
                                             body.text_span, note, readback="a formula given in PCTL (no read-back)",
                                             over=over))

    def pctl_filter(self, formula: str, at: Span, lead: int) -> StateFilter | None:
        """filter(min|max|avg, <query>, <states>): amarlc aggregates the query's per-state values over the states
        itself, as for the English 'the minimum, over all states where X, of ...' (stormpy ignores a filter and
        would give the inner formula's value in the initial states). Other filters are refused (E0605)."""
        parts = filter_arguments(formula)
        hint = ("write filter(min, P=? [...], states), filter(max, ...) or filter(avg, ...), or say it in English "
                "('What is the minimum, over all states where X, of the probability that ...?', 'From every state "
                "where X, ...')")
        if parts is None or len(parts) != 3:
            self.diag.error("a filter reads filter(op, formula, states) (the states may be true: every reachable "
                            "state)", offset_span(at, lead), hint=hint, code="E0605")
            return None
        op, inner = parts[0].strip().lower(), parts[1].strip()
        if op not in ("min", "max", "avg"):
            self.diag.error(f"amarlc checks the filters min, max and avg, not {parts[0].strip()!r}: stormpy ignores "
                            "a filter, so amarlc computes these three from the per-state values itself",
                            offset_span(at, lead + formula.index(parts[0].strip())), hint=hint, code="E0605")
            return None
        if "=?" not in inner:
            self.diag.error("the least, greatest or average over states is taken of a value: the formula inside "
                            "the filter must be a query (=?)", offset_span(at, lead + formula.index(inner)),
                            hint=hint, code="E0605")
            return None
        states = parts[2].strip()
        return StateFilter(op, "reachable" if states == "true" else "where", said=states, where_text=states)

    # --- goals ------------------------------------------------------------------------------
    def goal(self, rid: str, body: Obligation | EndGoal, text: str, span: Span) -> None:
        if self.uses_model:
            self.diag.error("mission goals need a domain; with 'uses model', state requirements on the "
                            "model's labels", body.span, code="E0403")
            return
        tails = body.tails if isinstance(body, Obligation) else ()
        if tails:
            self.diag.error("a mission goal takes no probability, time or policy phrase; it must hold when "
                            "the mission completes", tails[0].span, code="E0402")
            return
        if self.domain is None:
            return  # the domain could not be read
        if isinstance(body, Obligation):
            self.obligation(rid, body, text, span)
        else:
            self.end_goal(rid, body, text, span)

    def add_goal(self, goal: Goal, formula: Formula, note: str, read: str) -> None:
        """A goal and its requirement: the formula (over the goal's label) holds with probability 1."""
        self.goals.append(goal)
        self.requirements.append(Requirement(
            goal.id, goal.text, goal.span, goal.kind, storm(formula), ((goal.id, goal.condition),), "one", note=note,
            reading=Reading("mission goal", "globally", Probability.RUN, Quantifier.EXISTS), readback=read, ir=formula))

    def reader(self) -> ConditionReader:
        return ConditionReader(self.vocab, self.diag)

    def obligation(self, rid: str, node: Obligation, text: str, span: Span) -> None:
        np, predicate = node.subject, node.predicate
        kind, pred = np.kind, predicate.kind
        say = self.vocab.say
        if pred in ("visited", "visited_more_than", "visited_at_most"):
            locs = self.reader().places(np.words)
            if locs is None:
                return
            if pred == "visited":
                if kind == "none":
                    self.diag.error("'No ... shall be visited' forbids every visit; say 'more than N times' for a cap",
                                    np.span, code="E0402")
                    return
                n = predicate.count.value if predicate.count is not None else 1
                if n < 1:
                    self.diag.error("a visit count must be at least 1", predicate.span, code="E0404")
                    return
                if n > MAX_COUNT:
                    self.diag.error(f"a visit count is at most {MAX_COUNT:,}", predicate.count.span, code="E0104")
                    return
                cond = all_of(Visited(l, n) for l in locs)
                self.add_goal(Goal(rid, RequirementKind.VISITS, cond, (), text, span), Prob(F(Atom(rid)), "max"),
                              "achievable with probability 1 on its own",
                              f"there is a policy under which, with probability 1, eventually {say(cond)}")
            else:
                if pred == "visited_more_than" and kind != "none":
                    self.diag.error("a cap reads 'No <locations> shall be visited more than N times'",
                                    np.span, code="E0402")
                    return
                if pred == "visited_at_most" and kind == "none":
                    self.diag.error("say 'Every <location> shall be visited at most N times' or 'No <location> "
                                    "shall be visited more than N times'", np.span, code="E0402")
                    return
                n = predicate.count.value
                if n > MAX_COUNT:
                    self.diag.error(f"a visit count is at most {MAX_COUNT:,}", predicate.count.span, code="E0104")
                    return
                caps = tuple((l, n) for l in locs)
                holds = all_of(Not(Visited(l, n + 1)) for l in locs)
                self.add_goal(Goal(rid, RequirementKind.CAP, holds, caps, text, span), Prob(G(Atom(rid)), "min"),
                              "enforced by the model: moves into a location at its cap are disabled",
                              f"under every policy, with probability 1, always no location of {', '.join(locs)} has "
                              f"been visited more than {n} times")
            return
        if pred == "collected":
            self.flags_goal(rid, np, text, span)
            return
        self.diag.error("this sentence is not a mission goal amarlc knows", node.span,
                        hint="goals read like 'Every patrol point shall be visited at least 3 times', 'At least 6 "
                             "of the 9 flags shall be collected' or 'When the mission is complete, no robot shall "
                             "be in an irradiated zone'", code="E0402")

    def flags_goal(self, rid: str, np: NounPhrase, text: str, span: Span) -> None:
        if not self.domain.flags:
            self.diag.error("the domain has no flags to collect", np.span,
                            hint="declare them with 'flags at ...' or put '*' cells in the map", code="E0404")
            return
        if np.kind not in ("at_least", "every", "named"):
            self.diag.error("say how many flags, e.g. 'At least 4 of the 6 flags shall be collected'",
                            np.span, code="E0402")
            return
        cond = self.reader().flags(np)
        if cond is None:
            return
        if isinstance(cond, FlagsCollected) and cond.at_least <= 0:
            self.diag.error("the number of flags must be at least 1", np.span, code="E0404")
            return
        self.add_goal(Goal(rid, RequirementKind.FLAGS, cond, (), text, span), Prob(F(Atom(rid)), "max"),
                      "achievable with probability 1 on its own",
                      f"there is a policy under which, with probability 1, eventually {self.vocab.say(cond)}")

    def end_goal(self, rid: str, node: EndGoal, text: str, span: Span) -> None:
        np, predicate = node.subject, node.predicate
        if predicate.kind != "located":
            self.diag.error("at completion amarlc can require where agents are: '..., no robot shall be in <zone>'",
                            predicate.span, code="E0402")
            return
        reader = self.reader()
        who = reader.agents(np)
        locs = reader.places(predicate.place)
        if who is None or locs is None:
            return
        kind, agents, n = who
        cond = reader.count(kind, agents, n, "at", locs)
        self.add_goal(Goal(rid, RequirementKind.END, cond, (), text, span, (agents,)),
                      Prob(F(fm.And((Atom("done"), Atom(rid)))), "max"),
                      "holds when the mission completes, by construction of 'done'",
                      f"there is a policy under which, with probability 1, eventually the mission is complete and "
                      f"{self.vocab.say(cond)}")

    def check_goal_reachability(self, domain: Domain) -> None:
        """A location that must be visited must be reachable by some agent (networkx)."""
        goals = [g for g in self.goals if g.kind == RequirementKind.VISITS]
        entered = _enterable(domain) if goals else set()
        for goal in goals:
            for cond in _visited_atoms(goal.condition):
                if cond.location not in entered:
                    self.diag.error(f"goal {goal.id} needs '{cond.location}' to be visited, but no agent can reach it "
                                    "from its start", goal.span,
                                    hint="check the routes into it and the agent types that avoid it",
                                    code="E0210")


def _enterable(domain: Domain) -> set[str]:
    """The locations some agent can enter: a visit is an entry, so the target of a usable route from a location
    the agent can reach from its start. One search per agent (not per location and agent)."""
    moves: dict[str, dict[str, list[str]]] = {}
    out: set[str] = set()
    for agent in domain.agents:
        t = domain.type_of(agent)
        m = moves[t.name] if t.name in moves else moves.setdefault(t.name, domain.movement(t))
        if agent.start in m:
            for u in reachable(m, agent.start):
                out.update(m[u])
    return out


# --- 3. the mission ---------------------------------------------------------------------------------------------


def build_mission(file: str, header: Header | None, against: Against, parts: Iterable[Resolved],
                  states_a_goal: bool, complete: bool) -> tuple[Mission | None, list[Diagnostic]]:
    """The Mission (None when its domain or model could not be read, or its name cannot be used) and every
    diagnostic of the resolution, in the order found: the name's, the header's, each part's, the file-wide ones.
    `states_a_goal`: some requirement that parsed is a goal sentence; `complete`: every requirement parsed (else
    a goal may be among those that did not)."""
    diagnostics: list[Diagnostic] = []
    bad = None if header is None or header.name is None else unprintable(header.name)
    if bad is not None:  # the name goes into the header comments of the generated files
        diagnostics.append(Diagnostic(f"a mission's name cannot contain the character {char_name(bad)}",
                                      header.name_span or header.span, code="E0106"))
    diagnostics.extend(against.diagnostics)
    goals: list[Goal] = []
    requirements: list[Requirement] = []
    ids: dict[str, Span] = {}
    for part in parts:
        diagnostics.extend(part.diagnostics)
        goals.extend(part.goals)
        requirements.extend(part.requirements)
        ids.update(part.ids)
    if against.domain is not None and complete and not states_a_goal:
        diagnostics.append(Diagnostic("the mission states no goal, so it never completes", Span(file, 1, 1),
                                      hint="add e.g. 'G1: Every location shall be visited at least once.'",
                                      code="E0401"))
    if against.domain_in_error:  # the mission's own mistakes only: none its domain's errors could have caused
        return None, [d for d in diagnostics if _independent_of(d, against.domain_result.lines.words())]
    if against.setting.unavailable or bad is not None:
        return None, diagnostics
    if against.domain is not None and goals:
        completion = completion_bound(requirements)
        if completion is not None:
            requirements = [at_completion_bound(r, completion) for r in requirements]
        requirements = [mission_requirement(file, goals, completion)] + requirements
    if against.domain is not None and against.domain.agents_may_stop:
        diagnostics.extend(met_by_stopping(r) for r in requirements if met_by_stopping(r) is not None)
    name = header.name if header.name is not None else Path(file).stem
    warnings = tuple(against.domain.warnings if against.domain else ()) + \
        tuple(d for d in diagnostics if d.severity == Severity.WARNING)
    return Mission(name, file, against.domain, tuple(goals), tuple(requirements), ids, warnings,
                   against.model), diagnostics


@dataclass(frozen=True)
class CompletionBound:
    """The probability of completing the mission that the user asks for themselves (a mission that can fail):
    the strictest lower bound of a requirement 'The mission shall be complete with probability at least p', of an
    achievability requirement's threshold on it, or of the selection ('... whose probability of completing is at
    least p'), and where it is said."""

    bound: fm.Bound
    source: str  # the requirement's ID


def completion_bound(requirements: Iterable[Requirement]) -> CompletionBound | None:
    """The user's own lower bound on the probability of completing the mission, below 1 (None: there is none, and
    the mission must be completed with probability 1)."""
    done = Prob(F(Atom("done")), "max")
    found: list[CompletionBound] = []
    for r in requirements:
        if r.verdict == "bound" and r.ir == done and r.bound.op in (">=", ">") and r.bound.value < 1:
            found.append(CompletionBound(r.bound, r.id))
        if r.kind == RequirementKind.ACHIEVABILITY and isinstance(r.ir, fm.Multi):  # 'There is a policy under which
            for o in r.ir.objectives:  # the probability that the mission is complete is at least p and ...'
                b = o.bound if isinstance(o, Prob) and o.path == done.path else None
                if b is not None and b.op in (">=", ">") and b.value < 1:
                    found.append(CompletionBound(b, r.id))
        for c in r.selection.constraints if r.selection is not None else ():
            if c.name == COMPLETION and c.op in (">=", ">") and c.value < 1:
                found.append(CompletionBound(fm.Bound(c.op, c.value), r.id))
    if not found:
        return None
    return max(found, key=lambda c: (c.bound.value, c.bound.op == ">"))


def met_by_stopping(r: Requirement) -> Diagnostic | None:
    """W0505: with `agents may stop`, a requirement 'there is a policy' meets by stopping at once, a policy that never
    completes the mission: an upper bound on a cost until the mission is over (it spends nothing), an upper bound
    on the probability of reaching something other than completion, a lower bound on the probability that
    something never happens. The value printed is that of its own best policy; the deployed policy's value is
    reported beside it (docs/requirements.md)."""
    f, b = r.ir, r.bound
    if r.verdict != "bound" or b is None or r.reading is None or r.reading.quantifier != Quantifier.EXISTS:
        return None
    upper = b.op in ("<=", "<")
    trap = None
    if isinstance(f, fm.Reward) and upper and f.kind == "reach" and f.target == Atom("end"):
        trap = f"the expected {f.structure} until the mission is over is 0 when the team stops at once"
    elif isinstance(f, Prob) and isinstance(f.path, fm.Not) and isinstance(f.path.arg, fm.Until) and not upper \
            and f.path.arg.left == fm.TRUE and f.path.arg.steps.high is None:
        trap = "what must never happen does not happen when the team stops at once"
    elif isinstance(f, Prob) and isinstance(f.path, fm.Until) and upper and f.path.left == fm.TRUE \
            and f.path.right != Atom("done"):
        trap = "what it bounds is never reached when the team stops at once"
    if trap is None:
        return None
    return Diagnostic(f"{r.id} is met by a policy that never completes the mission: {trap} (agents may stop); "
                      "its row gives that policy's value, and the deployed policy's value is reported beside it",
                      r.span, Severity.WARNING,
                      hint="a policy is deployed only if it meets the requirement on its own chain; to see what "
                           "completing costs, trade the probability of completing off against it ('Trade off the "
                           "probability of completing against battery'), or write 'agents must move'", code="W0505")


def _at_least(c: CompletionBound) -> str:
    return f"with probability {'at least' if c.bound.op == '>=' else 'greater than'} {decimal_text(c.bound.value)}"


def at_completion_bound(r: Requirement, c: CompletionBound) -> Requirement:
    """A goal judged at the completion probability the mission asks for (caps stay invariants)."""
    if r.kind not in (RequirementKind.VISITS, RequirementKind.FLAGS, RequirementKind.END) or r.verdict != "one":
        return r
    return dataclasses.replace(r, verdict="bound", bound=c.bound,
                               note=f"judged {_at_least(c)}, the probability of completing the mission {c.source} "
                                    "asks for",
                               readback=r.readback.replace("with probability 1", _at_least(c)))


def _independent_of(d: Diagnostic, domain_words: frozenset[str]) -> bool:
    """Whether a diagnostic of a mission read against a domain in error is the mission's own mistake: it names
    nothing the domain's files mention (a name the domain declares in a statement that failed is missing from
    the part that was read because of the domain's error, not the mission's), and it is not about what the
    domain's routes reach (E0210)."""
    if d.code == "E0210":
        return False
    return not any(word in domain_words for quoted in re.findall(r"'([^']+)'", d.message)
                   for word in re.findall(r"[A-Za-z_][A-Za-z0-9_-]*", quoted))


def mission_requirement(file: str, goals: Iterable[Goal], completion: CompletionBound | None = None) -> Requirement:
    """The mission-completion check: some policy completes it with probability 1, or with the probability the
    user asks for themselves (`completion`: a mission that can fail)."""
    ids = ", ".join(g.id for g in goals if g.kind != RequirementKind.CAP)
    formula = Prob(F(Atom("done")), "max")
    if completion is not None:
        return Requirement(
            id="mission", text=f"The mission can be completed (goals {ids}) {_at_least(completion)} (as "
                               f"{completion.source} asks).",
            span=Span(file, 1, 1), kind=RequirementKind.MISSION, formula=storm(formula), verdict="bound",
            bound=completion.bound,
            readback=f"there is a policy under which, {_at_least(completion)}, eventually the mission is complete",
            ir=formula)
    return Requirement(
        id="mission",
        text=f"The mission can be completed (goals {ids}) with probability 1.",
        span=Span(file, 1, 1),
        kind=RequirementKind.MISSION,
        formula=storm(formula),
        verdict="one",
        readback="there is a policy under which, with probability 1, eventually the mission is complete",
        ir=formula,
    )


def _relative(d: Diagnostic) -> Diagnostic:
    """A file the mission names that is not there: say where amarlc looked."""
    return dataclasses.replace(d, hint="paths are relative to the mission file") if d.code == "E0001" else d


def states_goal(body: Sentence) -> bool:
    """A mission goal, not a pattern said of agents ("No robot shall ever be damaged")."""
    return isinstance(body, EndGoal) or (isinstance(body, Obligation) and body.predicate.kind not in PATTERN_PREDICATES)


def _visited_atoms(cond: Cond) -> list[Visited]:
    if isinstance(cond, Visited):
        return [cond]
    if isinstance(cond, And):
        return [v for c in cond.args for v in _visited_atoms(c)]
    return []


__all__ = ["Against", "Resolved", "RequirementResolver", "build_mission", "resolve_header", "resolve_requirements",
           "shift_span", "source_path", "states_goal"]
