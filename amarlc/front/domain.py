"""The domain: locations, zones, agents and their types, routes with costs, risks and damage, flags.

A domain comes from a `.domain` file; its routes may also come from a thesis-style Matrix
World View or an ASCII grid map (see `amarlc.front.sources`). Whatever the source, the result is one
`Domain` value, checked and resolved: every name is known, every number is in range (or, for an
editor, the part of a domain in error that did resolve).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property
from typing import TYPE_CHECKING, Mapping


from amarlc.diagnostics import Diagnostic, Span
from amarlc.front.sources.gridmap import GridMap
from amarlc.numeric import decimal_text

if TYPE_CHECKING:
    import networkx as nx

ZERO = Fraction(0)
ONE = Fraction(1)

# attribute names with a meaning of their own; every other attribute is a declared cost
SPECIAL_ATTRIBUTES = ("risk", "damage", "reward")


@dataclass(frozen=True)
class Location:
    name: str
    index: int
    span: Span


@dataclass(frozen=True)
class LocationSet:
    """A zone (`zone irradiated: p3 p4`) or a kind of location (`kind patrol point: ...`)."""

    name: str
    is_zone: bool
    locations: tuple[str, ...]
    span: Span


@dataclass(frozen=True)
class AgentType:
    name: str
    factors: Mapping[str, Fraction]  # attribute -> multiplier
    avoids: frozenset[str]
    span: Span
    implicit: bool = False


@dataclass(frozen=True)
class Agent:
    name: str
    type: str
    start: str
    index: int
    span: Span


@dataclass(frozen=True)
class Attributes:
    """Per-crossing attributes of a route: named costs, additive risk, damage probability, reward."""

    costs: tuple[tuple[str, Fraction], ...] = ()
    risk: Fraction = ZERO
    damage: Fraction = ZERO
    reward: Fraction = ZERO

    def cost(self, name: str) -> Fraction:
        return dict(self.costs).get(name, ZERO)

    def describe(self) -> str:
        parts = [f"{n} {decimal_text(v)}" for n, v in self.costs]
        for key in SPECIAL_ATTRIBUTES:
            v = getattr(self, key)
            if v:
                parts.append(f"{key} {decimal_text(v)}")
        return ", ".join(parts) if parts else "no costs"


@dataclass(frozen=True)
class Route:
    """One direction of travel between two locations."""

    source: str
    target: str
    attributes: Attributes
    span: Span
    name: str | None = None
    overrides: tuple[tuple[str, Mapping[str, Fraction]], ...] = ()  # agent type -> attribute values
    origin: str = "domain"  # "domain" | "matrix" | "map"

    @property
    def key(self) -> str:
        base = f"{self.source}_{self.target}"
        return f"{base}_{self.name}" if self.name else base


STAY = "stay"


@dataclass(frozen=True)
class Action:
    """One of an agent's abstract actions: stay where it is, or take a route (with what it costs that agent).
    Masks, the runner and external learners index actions in the order `Domain.actions` gives."""

    name: str  # "stay" or the route's key
    route: Route | None
    costs: dict[str, Fraction]
    risk: Fraction
    damage: Fraction

    @property
    def source(self) -> str | None:
        return self.route.source if self.route else None

    @property
    def target(self) -> str | None:
        return self.route.target if self.route else None

    def quantity(self, name: str) -> Fraction:
        return self.risk if name == "risk" else self.costs.get(name, Fraction(0))


@dataclass(frozen=True)
class Flag:
    name: str
    location: str
    span: Span


@dataclass(frozen=True)
class Reference:
    """A use of a declared name in the domain file (a location in a route, an agent type in an agent, a cost
    in an attribute, ...): what a language server needs for go-to-definition, find-references and rename.
    The declarations themselves are `Domain.spans`."""

    kind: str  # "location" | "agent type" | "cost"
    name: str
    span: Span


@dataclass(frozen=True)
class Domain:
    name: str
    file: str
    locations: tuple[Location, ...]
    zones: tuple[LocationSet, ...]
    kinds: tuple[LocationSet, ...]
    costs: tuple[str, ...]
    agent_types: tuple[AgentType, ...]
    agents: tuple[Agent, ...]
    routes: tuple[Route, ...]
    flags: tuple[Flag, ...]
    agents_may_stop: bool
    grid: GridMap | None = None  # when routes come from a map
    spans: Mapping[str, Span] = field(default_factory=dict)  # declared name -> its declaration
    warnings: tuple[Diagnostic, ...] = ()
    references: tuple[Reference, ...] = ()  # in file order
    imports: tuple[str, ...] = ()  # the maps and matrices the domain file imports (paths as reached from it)

    def inputs(self) -> tuple[str, ...]:
        """The files the domain is read from: its own and the maps and matrices it imports."""
        return tuple(dict.fromkeys((self.file, *self.imports)))

    # --- look-ups -----------------------------------------------------------------
    def location(self, name: str) -> Location:
        return self._locations[name]

    @cached_property
    def _locations(self) -> dict[str, Location]:
        return {loc.name: loc for loc in self.locations}

    @cached_property
    def location_names(self) -> tuple[str, ...]:
        return tuple(loc.name for loc in self.locations)

    @cached_property
    def _agent_types(self) -> dict[str, AgentType]:
        return {t.name: t for t in self.agent_types}

    def agent_type(self, name: str) -> AgentType:
        return self._agent_types[name]

    def type_of(self, agent: Agent) -> AgentType:
        return self.agent_type(agent.type)

    def flags_at(self, location: str) -> list[Flag]:
        return [f for f in self.flags if f.location == location]

    @property
    def flag_locations(self) -> tuple[str, ...]:
        seen: list[str] = []
        for f in self.flags:
            if f.location not in seen:
                seen.append(f.location)
        return tuple(sorted(seen, key=lambda n: self.location(n).index))

    def may_enter(self, agent_type: AgentType, location: str) -> bool:
        return location not in agent_type.avoids

    def attributes_for(self, route: Route, agent_type: AgentType) -> Attributes:
        """A route's attributes as seen by one agent type (overrides, then multipliers)."""
        override = dict(route.overrides).get(agent_type.name, {})

        def value(key: str, base: Fraction) -> Fraction:
            if key in override:
                return override[key]
            return base * agent_type.factors.get(key, ONE)

        base = route.attributes
        costs = tuple((c, value(c, base.cost(c))) for c in self.costs)
        costs = tuple((c, v) for c, v in costs if v != 0)
        return Attributes(costs, value("risk", base.risk), value("damage", base.damage), value("reward", base.reward))

    def usable_routes(self, agent_type: AgentType) -> list[Route]:
        return [r for r in self.routes if self.may_enter(agent_type, r.target) and self.may_enter(agent_type, r.source)]

    def movement(self, agent_type: AgentType) -> dict[str, list[str]]:
        """Where an agent of the type may move from each location it may enter (plain adjacency lists: the front
        end needs reachability only, and networkx is slow to import)."""
        out: dict[str, list[str]] = {n: [] for n in self.location_names if self.may_enter(agent_type, n)}
        for r in self.usable_routes(agent_type):
            out[r.source].append(r.target)
        return out

    def movement_graph(self, agent_type: AgentType) -> nx.DiGraph:
        import networkx as nx  # only the search engine's estimate wants the graph itself

        g = nx.DiGraph()
        g.add_nodes_from(n for n in self.location_names if self.may_enter(agent_type, n))
        g.add_edges_from((r.source, r.target) for r in self.usable_routes(agent_type))
        return g

    def reachable_from_starts(self) -> set[str]:
        """Locations some agent can reach from its start."""
        out: set[str] = set()
        for agent in self.agents:
            out |= reachable(self.movement(self.type_of(agent)), agent.start)
        return out

    def actions(self) -> dict[str, list[Action]]:
        """Per agent, its fixed action order: "stay", then every route it may use, by key."""
        out = {}
        for agent in self.agents:
            t = self.type_of(agent)
            acts = [Action(STAY, None, {}, Fraction(0), Fraction(0))]
            for r in sorted(self.usable_routes(t), key=lambda r: r.key):
                attrs = self.attributes_for(r, t)
                acts.append(Action(r.key, r, dict(attrs.costs), attrs.risk, attrs.damage))
            out[agent.name] = acts
        return out

    def passage_of(self, route: Route) -> int | None:
        """The passage (door) of the grid map that a route from the map goes through; None for other routes."""
        grid = self.grid
        if grid is None or route.origin != "map":
            return None
        if route.name and route.name.startswith("door"):
            return int(route.name[4:])
        found = [c.passage for c in grid.crossings if (c.source, c.target) == (route.source, route.target)]
        return found[0] if len(found) == 1 else None

    @property
    def has_damage(self) -> bool:
        return any(self.attributes_for(r, t).damage > 0 for t in self.agent_types for r in self.usable_routes(t))


def reachable(moves: dict[str, list[str]], start: str) -> set[str]:
    """Every location reachable from `start` (itself included) along `moves` (Domain.movement)."""
    seen, todo = {start}, [start]
    while todo:
        for v in moves.get(todo.pop(), ()):
            if v not in seen:
                seen.add(v)
                todo.append(v)
    return seen
