"""The verification stage's values: a mission prepared to check, and what checking it found (each
requirement's result, the model's size, the search engine's work). Prepared -> Checked."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Callable

from amarlc import storm
from amarlc.diagnostics import Diagnostic
from amarlc.front.mission import Mission, Requirement
from amarlc.options import CompileOptions

if TYPE_CHECKING:  # the search engine (numpy, networkx) is imported by the stages that run it
    from amarlc.search import engine as search
    from amarlc.search.estimate import Size
    from amarlc.search.problem import Problem
    from amarlc.search.recheck import RunChain

from amarlc.verify.source import SearchInput, Source


@dataclass(frozen=True)
class Prepared:
    """A mission ready to check: the Source of its model (the model its domain encodes, or the user's own file)
    and the properties file. Nothing is built yet."""

    mission: Mission
    options: CompileOptions
    source: Source  # prepared from `mission`
    properties: Callable[[Source], str] = field(repr=False)  # writes the properties file of a Source

    @cached_property
    def properties_text(self) -> str:
        """properties.props, written when it is first asked for (`explain` never asks: no template engine)."""
        return self.properties(self.source)

    @property
    def prism_text(self) -> str | None:
        """The generated PRISM model; None for a user's model."""
        return self.source.prism_text

    @property
    def encoding(self) -> str:
        return self.source.encoding

    def description(self) -> storm.ModelDescription:
        """The model as Storm parses it (generated PRISM text is parsed here, once per call)."""
        return self.source.description()


@dataclass(frozen=True)
class Recheck:
    """Storm's value of a requirement on the chain of the run the search engine answered it with."""

    value: float | bool | None
    states: int  # states of that chain

    def document(self) -> dict:
        return {"value": self.value, "states": self.states}


@dataclass(frozen=True)
class RequirementResult:
    requirement: Requirement
    value: float | bool | None
    satisfied: bool | None
    seconds: float
    lower: float | None = None
    upper: float | None = None
    error: str | None = None
    notes: tuple[str, ...] = ()
    engine: str = ""  # "storm (sparse)", "storm (dd)" or "search"; "" for requirements not checked here
    method: str = ""  # how the search engine answered
    recheck: Recheck | None = None  # Storm on the run that attains or witnesses the search's answer
    initial: InitialValues | None = None  # set when the model has several initial states
    state_set: StateSetValue | None = None  # a value over a set of states (a filter)
    solver: str = ""  # Storm's solver settings that answered (amarlc.storm.settings: "sound", ...); "" if not Storm


@dataclass(frozen=True)
class StateSetValue:
    """A value aggregated over a set of states: the aggregate, the set (Storm's state formula) and its size, and
    the least and greatest value in it (None when the set is empty)."""

    op: str  # "min" | "max" | "avg"
    states: str  # the set as a Storm state formula: "init", true (every reachable state), or the condition
    count: int
    least: float | None = None
    greatest: float | None = None
    condition: str = ""  # the set's condition in words (states where ...)

    def document(self) -> dict:
        out: dict = {"aggregate": {"min": "least", "max": "greatest", "avg": "average"}[self.op],
                     "states": self.states, "count": self.count}
        if self.condition:
            out["condition"] = self.condition
        if self.count:
            out["least"], out["greatest"] = self.least, self.greatest
        else:
            out["value"] = "none: the set of states is empty"
        return out


@dataclass(frozen=True)
class InitialValues:
    """A requirement's value over a model's several initial states: it holds only if it holds in each;
    `values` is per initial state (in Storm's order) where the engine gives them (sparse), else empty."""

    count: int
    least: float | bool | None
    greatest: float | bool | None
    values: tuple[float | bool, ...] = ()

    def document(self) -> dict:
        out = {"count": self.count, "least": self.least, "greatest": self.greatest}
        if self.values:
            out["values"] = list(self.values)
        else:
            out["values"] = "not given by the dd engine (use --engine sparse for each initial state's value)"
        return out


def show(value: float | bool | None) -> str:
    """A value in a note: 6 significant digits, true/false."""
    return f"{value:.6g}" if isinstance(value, float) else str(value).lower()


def decide(req: Requirement, res: storm.CheckResult, count: int) -> tuple[float | bool | None, bool | None,
                                                                          InitialValues | None]:
    """The value to report, the verdict, and the per-initial-state values. With several initial states a
    requirement holds iff it holds in every one; as the set of values that satisfy a bound is an interval,
    checking the least and the greatest value decides it. The reported value is the one that decides (the
    least for lower bounds and 'with probability 1', the greatest for upper bounds); a question reports
    no single value unless all initial states agree."""
    if res.error:
        return None, None, None
    if count <= 1:
        return res.value, req.satisfied_by(res.value), None
    initial = InitialValues(count, res.least, res.greatest, res.initial)
    if req.verdict is None:
        return (res.least if res.least == res.greatest else None), None, initial
    satisfied = bool(req.satisfied_by(res.least)) and bool(req.satisfied_by(res.greatest))
    upper = req.verdict == "bound" and req.bound.op in ("<=", "<")
    return (res.greatest if upper else res.least), satisfied, initial


@dataclass(frozen=True)
class ModelSize:
    """What is known of the whole model's size: Storm's figures when it built the model, else the
    estimate (a bound, and the count when one was made)."""

    states: int | None
    transitions: int | None
    choices: int | None
    engine: str  # "sparse" | "dd" | "search" | "search + sparse" ...
    build_seconds: float
    estimate: Size | None = None
    explored: int | None = None  # states the search engine explored

    def text(self) -> str:
        if self.states is not None:
            return f"{self.states:,} states, {self.transitions:,} transitions, {self.choices:,} choices"
        return (self.estimate.text() if self.estimate is not None else "size unknown") + " (not built)"


@dataclass(frozen=True)
class SearchSession:
    """The search engine's work, for the synthesis stage: the mission's graph, the answers, and every run
    it reported as Storm built it."""

    input: SearchInput
    report: search.SearchReport
    chains: tuple[RunChain, ...]
    budget: int

    @property
    def problem(self) -> Problem:
        return self.input.problem


@dataclass(frozen=True)
class Checked:
    """Every requirement checked; the built model (when Storm built it) and the search's work stay for the
    synthesis stage."""

    prepared: Prepared
    results: tuple[RequirementResult, ...]
    built: storm.Built | None  # the whole model, when Storm built it
    program: storm.ModelDescription
    properties: tuple[storm.Property, ...]  # parsed, one per checked requirement, in the mission's order
    size: ModelSize
    search: SearchSession | None = None
    skipped: tuple[str, ...] = field(default_factory=tuple)  # what was not done, and why (for the report)
    warnings: tuple[Diagnostic, ...] = ()  # about the model Storm built (several initial states)

    @property
    def mission(self) -> Mission:
        return self.prepared.mission

    @property
    def stats(self) -> ModelSize:
        return self.size

    @property
    def exit_code(self) -> int:
        """3 when Storm could not check a requirement, 1 when one fails, else 0."""
        if any(r.error for r in self.results):
            return 3
        if any(r.satisfied is False for r in self.results):
            return 1
        return 0
