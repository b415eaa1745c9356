"""The mission: which domain (or existing model), what completes it, and the requirements to check.

Mission goals ("Every patrol point shall be visited at least 3 times") define when the mission
is complete; caps ("No location shall be visited more than 4 times") restrict the model; other
requirements, in structured English or raw PCTL, are checked on it. Every statement carries an
ID, so every output traces back.

This module holds the values. Reading a mission (`front.reader`): the file is parsed with recovery at requirement
IDs (`syntax`), turned into typed syntax (`mission_syntax`), and resolved (`mission_builder`: the header and the
goals; `front.requirements`: the other sentences) against the domain or the user's model the header names. Every
independent error is reported: a syntax error in one requirement does not hide the others', and a domain in error
does not hide the mission's syntax errors or what can be checked without the domain. `read_mission`,
`load_mission` and `parse_mission` are that reading for one file on disk (or one text).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Callable

from amarlc.diagnostics import NO_LINES, AmarlcError, Diagnostic, Severity, SourceLines, Span
from amarlc.front.domain import Domain
from amarlc.front.expression import ModelNames
from amarlc.front.objectives import Objective, Selection, TradeOff
from amarlc.front.pctl_text import pctl_nesting
from amarlc.front.requirements import Reading
from amarlc.front.requirements.base import RequirementKind, StateFilter
from amarlc.ir.cond import Cond, agent_sets, all_of
from amarlc.ir.formula import Bound, Formula


@dataclass(frozen=True)
class ModelInfo:
    """What a mission needs to know about a user's own PRISM or JANI model."""

    path: str
    kind: str  # "prism" | "jani"
    model_type: str  # "mdp" | "dtmc" | ...
    labels: frozenset[str]
    rewards: frozenset[str]
    variables: frozenset[str]
    constants: tuple[tuple[str, str], ...] = ()
    # every constant of the model: name, type ("int", "real", "bool"), value (None when Storm gives none)
    constant_values: tuple[tuple[str, str, int | Fraction | bool | None], ...] = ()
    time_unit: str | None = None  # `with time in seconds`: the unit of a continuous-time model's clock
    # every name braces may use (variables, constants, formulas) with its type: "bool", "int", "real" or ""
    types: tuple[tuple[str, str], ...] = ()

    @property
    def names(self) -> ModelNames:
        """What braces may name, with the types their expressions are checked against (a model described without
        types: its variables and constants, types unknown)."""
        return ModelNames(self.types or [(name, "") for name in sorted(self.variables)])


@dataclass(frozen=True)
class Requirement:
    """One checked statement: a Storm property, the labels it needs, and how to judge its value."""

    id: str
    text: str
    span: Span
    kind: RequirementKind
    formula: str
    labels: tuple[tuple[str, Cond], ...] = ()
    verdict: str | None = None  # "one": holds iff 1; "bool": qualitative; "bound": compare with `bound`; None: query
    formula_span: Span | None = None
    note: str = ""
    bound: Bound | None = None
    reading: Reading | None = None
    readback: str = ""
    ir: Formula | None = None
    checked: bool = True  # trade-offs and selections are for the synthesis stage
    objective: Objective | None = None  # "Minimise the expected battery ..."
    tradeoff: TradeOff | None = None  # "Trade off battery against risk."
    selection: Selection | None = None  # "Select the policy with ..."
    state_rewards: tuple[str, ...] = ()
    over: StateFilter | None = None  # a value over a set of states: `formula` is Storm's filter(op, ..., states)
    complement: bool = False  # the value is 1 minus Storm's value of `formula` (a question checked as its complement)
    divisor: Fraction | None = None  # the value is Storm's value of `formula` divided by this (an average per step)

    def __post_init__(self):
        object.__setattr__(self, "kind", RequirementKind(self.kind))

    @property
    def details(self) -> dict:
        """What the synthesis stage reads from this requirement, as plain data (for results.json)."""
        if self.tradeoff is not None:
            return self.tradeoff.document()
        if self.selection is not None:
            return self.selection.document()
        if self.objective is not None:
            return {"direction": self.objective.direction}
        return {}

    def satisfied_by(self, value) -> bool | None:
        if value is None:
            return None
        if self.verdict == "one":
            return isinstance(value, float) and value >= 1 - 1e-9
        if self.verdict == "bool":
            return bool(value)
        if self.verdict == "bound":
            return self.bound.holds(float(value))
        return None


@dataclass(frozen=True)
class Goal:
    """A mission goal or restriction, as amarlc read it."""

    id: str
    kind: RequirementKind  # VISITS, CAP, FLAGS or END: its requirement's kind
    condition: Cond  # what holds when the mission is complete (caps: the invariant)
    caps: tuple[tuple[str, int], ...]  # location -> most visits allowed
    text: str
    span: Span
    agents: tuple[tuple[str, ...], ...] = ()  # agent sets named by the goal

    def __post_init__(self):
        object.__setattr__(self, "kind", RequirementKind(self.kind))


@dataclass(frozen=True)
class Mission:
    name: str
    file: str
    domain: Domain | None
    goals: tuple[Goal, ...]
    requirements: tuple[Requirement, ...]
    spans: dict[str, Span] = field(default_factory=dict)  # requirement ID -> where it is written
    warnings: tuple[Diagnostic, ...] = ()
    model: ModelInfo | None = None  # set when the mission `uses model "x.prism"`
    # the lines of the files its reading read, which diagnostics about it quote (the stages after the front end
    # locate errors in the mission and domain files too)
    lines: SourceLines = field(default=NO_LINES, compare=False, repr=False)

    def inputs(self) -> tuple[str, ...]:
        """What the mission reads besides itself: its model, or its domain and the maps and matrices the domain
        imports (paths as reached from the mission)."""
        if self.model is not None:
            return (self.model.path,)
        return self.domain.inputs() if self.domain is not None else ()

    @property
    def done_condition(self) -> Cond:
        return all_of(g.condition for g in self.goals if g.kind != RequirementKind.CAP)

    @property
    def caps(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for g in self.goals:
            for loc, n in g.caps:
                out[loc] = min(out.get(loc, n), n)
        return out

    @property
    def agent_sets(self) -> list[tuple[str, ...]]:
        sets = [s for g in self.goals for s in g.agents]
        for r in self.requirements:
            for _, cond in r.labels:
                sets.extend(agent_sets(cond))
        return sets

    @property
    def state_rewards(self) -> tuple[str, ...]:
        return tuple(sorted({s for r in self.requirements for s in r.state_rewards}))

    def requirement(self, rid: str) -> Requirement:
        return {r.id: r for r in self.requirements}[rid]


ModelDescriber = Callable[[Path, Span, dict], ModelInfo]


@dataclass(frozen=True)
class MissionResult:
    """A mission as far as it could be read: the Mission (None when its domain or model could not be read),
    holding the goals and requirements that resolved, and every diagnostic, the domain file's first, then the
    mission file's in file order. What the language server uses: reading never raises for a user's mistake."""

    mission: Mission | None
    diagnostics: tuple[Diagnostic, ...]

    @property
    def errors(self) -> tuple[Diagnostic, ...]:
        return tuple(d for d in self.diagnostics if d.severity == Severity.ERROR)

    def checked(self) -> Mission:
        """The mission; one AmarlcError with every diagnostic when anything is wrong."""
        if self.errors:
            raise AmarlcError(self.diagnostics)
        return self.mission



def read_mission(path: str | Path, text: str | None = None,
                 describe_model: ModelDescriber | None = None, sources=None) -> MissionResult:
    """Read a mission file (or `text` as that file) with its domain, collecting every independent error; its files
    come from `sources` (a `reader.Sources`; None: the disk)."""
    from amarlc.front.reader import DISK, Reader

    return Reader(sources or DISK, describe_model=describe_model).mission(path, text).result


def load_mission(path: str | Path, describe_model: ModelDescriber | None = None, sources=None) -> Mission:
    """The mission of a file; raises one AmarlcError with every diagnostic when anything is wrong."""
    return read_mission(path, None, describe_model, sources).checked()


def parse_mission(text: str, file: str = "<mission>", describe_model: ModelDescriber | None = None) -> Mission:
    return read_mission(file, text, describe_model).checked()


__all__ = ["Mission", "Goal", "Requirement", "ModelInfo", "MissionResult", "ModelDescriber", "load_mission",
           "parse_mission", "pctl_nesting", "read_mission"]
