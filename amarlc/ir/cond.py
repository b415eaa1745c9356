"""Conditions on the mission state, independent of how a model encodes that state.

Requirements speak about agents, locations, visits and flags; an encoding lowers each
condition to an expression over its own variables and defines it as a PRISM label. This is
what lets two encodings answer the same properties.
"""

from __future__ import annotations

from dataclasses import dataclass

from amarlc.ir.expr import Expr


class Cond:
    """A state condition."""

    __slots__ = ()


@dataclass(frozen=True)
class AgentCount(Cond):
    """How many of `agents` satisfy `what` ("at" some of `locations`, or "damaged") compared to n.

    `op` is ">=", "<=" or "=". "every agent is at L" is count >= len(agents); "no agent" is <= 0.
    """

    agents: tuple[str, ...]
    what: str  # "at" | "damaged"
    locations: tuple[str, ...]
    op: str
    n: int


@dataclass(frozen=True)
class Visited(Cond):
    """Location has been entered at least `at_least` times (an agent's start is not a visit)."""

    location: str
    at_least: int


@dataclass(frozen=True)
class FlagsCollected(Cond):
    """At least `at_least` of `flags` have been collected (a flag is collected on entering its location)."""

    flags: tuple[str, ...]
    at_least: int


@dataclass(frozen=True)
class AgentVisited(Cond):
    """This agent has entered the location (the model keeps one bit per such pair)."""

    agent: str
    location: str


@dataclass(frozen=True)
class MissionDone(Cond):
    pass


@dataclass(frozen=True)
class MissionOver(Cond):
    """The mission is over: complete, or stuck."""


@dataclass(frozen=True)
class ModelLabel(Cond):
    """A label of the model itself ("done", or a label of a user's own PRISM model)."""

    label: str


@dataclass(frozen=True)
class ModelExpression(Cond):
    """A Boolean expression over a user's model's variables and constants (parsed, its names checked)."""

    expr: Expr


@dataclass(frozen=True)
class Truth(Cond):
    value: bool


@dataclass(frozen=True)
class Not(Cond):
    arg: Cond


@dataclass(frozen=True)
class And(Cond):
    args: tuple[Cond, ...]


@dataclass(frozen=True)
class Or(Cond):
    args: tuple[Cond, ...]


TRUE = Truth(True)
FALSE = Truth(False)


def all_of(conds) -> Cond:
    items = [c for c in conds if c != TRUE]
    if any(c == FALSE for c in items):
        return FALSE
    if not items:
        return TRUE
    return items[0] if len(items) == 1 else And(tuple(items))


def any_of(conds) -> Cond:
    items = [c for c in conds if c != FALSE]
    if any(c == TRUE for c in items):
        return TRUE
    if not items:
        return FALSE
    return items[0] if len(items) == 1 else Or(tuple(items))


def agent_sets(cond: Cond) -> list[tuple[str, ...]]:
    """The agent sets a condition quantifies over (decides which agents may be merged)."""
    if isinstance(cond, AgentCount):
        return [cond.agents]
    if isinstance(cond, AgentVisited):
        return [(cond.agent,)]
    if isinstance(cond, Not):
        return agent_sets(cond.arg)
    if isinstance(cond, (And, Or)):
        return [s for c in cond.args for s in agent_sets(c)]
    return []


def visit_needs(cond: Cond) -> dict[str, int]:
    """Largest visit count per location that a condition can ask about."""
    out: dict[str, int] = {}
    if isinstance(cond, Visited):
        out[cond.location] = cond.at_least
    elif isinstance(cond, Not):
        out = visit_needs(cond.arg)
    elif isinstance(cond, (And, Or)):
        for c in cond.args:
            for loc, n in visit_needs(c).items():
                out[loc] = max(out.get(loc, 0), n)
    return out


def walk(cond: Cond):
    """Every sub-condition, this one included."""
    yield cond
    if isinstance(cond, Not):
        yield from walk(cond.arg)
    elif isinstance(cond, (And, Or)):
        for c in cond.args:
            yield from walk(c)
