"""Which engine answers, decided before anything is built, from the model's size: a bound from its variables,
then an exact count of its states up to the limit (amarlc.search.estimate). `auto` answers by search what the
search engine can once the model is large; Storm builds the whole model for the rest."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from amarlc.diagnostics import UnsupportedError, UserError
from amarlc.front.mission import Mission, Requirement
from amarlc.search import engine as search
from amarlc.search.estimate import Size
from amarlc.search.problem import Problem
from amarlc.verify.source import SearchInput
from amarlc.verify.values import Prepared

AUTO_SEARCH_FROM = 250_000  # states: from here on, `auto` answers by search what the search engine can
NOTICE = "note: "  # progress lines the command line shows even when stderr is not a terminal


@dataclass
class Plan:
    """The engine chosen ("search", "sparse" or "dd"), the model's size when it was needed to decide, the
    requirements Storm must answer on the whole model (id -> why not the search engine; the search adds those
    it leaves), and the search engine's input (None: it cannot take the mission)."""

    engine: str
    size: Size | None
    needs_storm: dict[str, str]
    search: SearchInput | None

    @property
    def problem(self) -> Problem | None:
        return self.search.problem if self.search is not None else None


def whole_size(prepared: Prepared, search_input: SearchInput | None, limit: int, say: Callable[[str], None]) -> Size:
    """The whole model's size: the bound, and the count (up to `limit`) when the bound is above it."""
    bound = prepared.source.size_bound()
    if bound <= limit or search_input is None:
        return Size(bound)
    say(f"counting the model's states before building it (at most {bound:,}; stopping at {limit:,}) ...")
    try:
        size = search_input.count(limit, bound)
    except UnsupportedError:
        return Size(bound)
    say(f"{NOTICE if size.best > AUTO_SEARCH_FROM else ''}the model has {size.text()} (counted in "
        f"{size.seconds:.1f} s)")
    return size


def choose(prepared: Prepared, checked: list[Requirement], for_policies: bool, say) -> Plan:
    """The engine, the size when it was needed to decide, and what Storm must answer on the whole model."""
    requested = prepared.options.engine
    prepared.source.check_engine(requested)
    search_input, why_not = prepared.source.search_input()
    everything = {r.id: "" for r in checked}
    if requested in ("sparse", "dd"):
        return Plan(requested, None, everything, search_input)
    if search_input is None:
        if requested == "search":
            raise UserError(f"the search engine cannot answer this mission: {why_not}",
                            hint="use --engine sparse or dd (Storm)")
        return Plan("sparse", None, everything, None)
    needs_storm = search_gaps(prepared, search_input.problem, checked, for_policies)
    if requested == "search":
        return Plan("search", None, needs_storm, search_input)
    if needs_storm:  # Storm builds the whole model anyway: it answers everything, as it always has
        return Plan("sparse", None, everything, search_input)
    bound = prepared.source.size_bound()
    if bound > 100 * AUTO_SEARCH_FROM:
        return Plan("search", Size(bound), needs_storm, search_input)
    size = whole_size(prepared, search_input, AUTO_SEARCH_FROM, say)
    if size.best <= AUTO_SEARCH_FROM:
        return Plan("sparse", size, everything, search_input)
    return Plan("search", size, needs_storm, search_input)


def search_gaps(prepared: Prepared, problem: Problem | None, checked: list[Requirement],
                for_policies: bool) -> dict[str, str]:
    """What the search engine would leave to Storm (id -> why): to choose the engine, and for the advice when
    Storm's model is too large."""
    if problem is None:
        return {}
    gaps = search.unsupported(problem, checked)
    gaps.update(over_states(checked))
    if for_policies:
        issue = front_issue(prepared.mission, problem)
        if issue is not None:
            rid = next(r.id for r in prepared.mission.requirements if r.tradeoff is not None or r.objective is not None)
            gaps[rid] = issue
    return gaps


def over_states(checked: list[Requirement]) -> dict[str, str]:
    """Values over a set of states: Storm checks them in every state of the whole model, the search does not."""
    return {r.id: "a value over a set of states" for r in checked if r.over is not None}


def front_issue(mission: Mission, problem: Problem) -> str | None:
    """Why the search engine cannot compute the mission's front (None: it can)."""
    for r in mission.requirements:
        objectives = r.tradeoff.objectives if r.tradeoff is not None else ([r.objective] if r.objective else [])
        for o in objectives:
            issue = search.objective_issue(problem, o.name, o.direction)
            if issue is not None:
                return issue
    return None
