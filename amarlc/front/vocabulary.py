"""The nouns of a mission and what they mean: noun phrases and conditions resolved against a domain
(or an existing model's labels), and conditions said back in English."""

from __future__ import annotations

from dataclasses import dataclass

from amarlc.diagnostics import Collector, Diagnostic, Span, did_you_mean
from amarlc.front.domain import Domain
from amarlc.front.expression import read_expression
from amarlc.front.mission_syntax import (
    BeenVisited,
    Condition,
    Conjunction,
    Disjunction,
    Expression,
    HasVisited,
    IsAt,
    IsState,
    Label,
    Negation,
    NounPhrase,
    Words,
)
from amarlc.ir.cond import (
    AgentCount,
    AgentVisited,
    And,
    Cond,
    FlagsCollected,
    MissionDone,
    MissionOver,
    ModelExpression,
    ModelLabel,
    Not,
    Or,
    Truth,
    Visited,
    all_of,
    any_of,
)
from amarlc.ir.expr import prism
from amarlc.numeric import MAX_COUNT

LOCATION_NOUNS = ("location", "place", "room", "point", "patrol point", "waypoint", "area", "site")
AGENT_NOUNS = ("agent", "robot", "drone", "rover", "vehicle", "uav", "member")
FLAG_NOUNS = ("flag", "goal", "item", "target", "object")
ARTICLES = ("a", "an", "the")


# the labels Storm gives every model it builds: its initial states, and the states without a transition (which its
# builder completes with a self-loop); a user's model may name them as its own (the PRISM case studies' brp:
# R=? [F "deadlock"])
STORM_LABELS = ("init", "deadlock")


def singular(word: str) -> str:
    w = word.lower()
    if w.endswith("ies") and len(w) > 4:
        return w[:-3] + "y"
    if w.endswith("s") and not w.endswith("ss") and len(w) > 2:
        return w[:-1]
    return w


def phrase(words: Words) -> tuple[str, list[str]]:
    """A noun phrase's words, without a leading article ("an irradiated zone" -> irradiated zone)."""
    raw = list(words.words)
    if len(raw) > 1 and raw[0].lower() in ARTICLES:
        raw = raw[1:]
    return " ".join(raw), raw


class Vocabulary:
    """The nouns a mission may use for one domain: kinds, zones, types, names."""

    def __init__(self, domain: Domain):
        self.domain = domain
        self.kinds = {k.name: k.locations for k in domain.kinds}
        self.zones = {z.name: z.locations for z in domain.zones}
        self.types = {t.name: tuple(a.name for a in domain.agents if a.type == t.name) for t in domain.agent_types}
        self.agents = {a.name for a in domain.agents}
        self.locations = set(domain.location_names)

    @staticmethod
    def norm(raw: list[str]) -> str:
        return " ".join(singular(w) for w in raw)

    def location_set(self, raw: list[str]) -> tuple[str, ...] | None:
        """Locations meant by a noun phrase: a kind, a generic noun, '<zone> <noun>', a zone, a name."""
        norm = self.norm(raw)
        if len(raw) == 1 and raw[0] in self.locations:
            return (raw[0],)
        if len(raw) >= 2 and raw[0].lower() in ("location", "room", "place", "point") and len(raw) == 2 \
                and raw[1] in self.locations:
            return (raw[1],)
        for name, locs in self.kinds.items():
            if norm == self.norm(name.split()):
                return locs
        if norm in LOCATION_NOUNS:
            return self.domain.location_names
        if len(raw) >= 2:
            zone_word, rest = raw[0], self.norm(raw[1:])
            if zone_word in self.zones:
                locs = self.zones[zone_word]
                if rest in LOCATION_NOUNS or rest == "zone":
                    return locs
                for name, klocs in self.kinds.items():
                    if rest == self.norm(name.split()):
                        return tuple(l for l in klocs if l in locs)
            if singular(raw[0]) == "zone" and len(raw) == 2 and raw[1] in self.zones:
                return self.zones[raw[1]]
        if len(raw) == 1 and raw[0] in self.zones:
            return self.zones[raw[0]]
        return None

    def location_candidates(self) -> list[str]:
        out = list(self.locations) + list(self.kinds) + list(LOCATION_NOUNS)
        out += [f"{z} zone" for z in self.zones] + [f"{z} location" for z in self.zones]
        return out

    def known_places(self, limit: int = 12) -> str:
        """What a place may be called, for a noun with no close match."""
        parts = [("locations", list(self.domain.location_names)), ("kinds", list(self.kinds)),
                 ("zones", [f"{z} zone" for z in self.zones])]
        return "known " + "; ".join(f"{what}: {_listed(names, limit)}" for what, names in parts if names) + \
            "; or a word for every location (location, place, room, point, ...)"

    def known_agents(self, limit: int = 12) -> str:
        parts = [("agents", [a.name for a in self.domain.agents]), ("agent types", list(self.types))]
        return "known " + "; ".join(f"{what}: {_listed(names, limit)}" for what, names in parts if names) + \
            "; or a word for every agent (agent, robot, ...)"

    def agent_set(self, raw: list[str]) -> tuple[str, ...] | None:
        norm = self.norm(raw)
        if len(raw) == 1 and raw[0] in self.agents:
            return (raw[0],)
        if len(raw) == 2 and singular(raw[0]) in AGENT_NOUNS and raw[1] in self.agents:
            return (raw[1],)
        # the domain's own type names win over the built-in nouns: with `agent type rover`, "the rover"
        # is the rovers, not every agent
        words = norm.split()
        for tname, members in self.types.items():
            if norm == tname.lower() or (len(words) >= 2 and raw[0] == tname and " ".join(words[1:]) in AGENT_NOUNS):
                return members
        if norm in AGENT_NOUNS:
            return tuple(a.name for a in self.domain.agents)
        return None

    def agent_candidates(self) -> list[str]:
        return list(self.agents) + list(self.types) + list(AGENT_NOUNS)

    def flag_set(self, raw: list[str]) -> tuple[str, ...] | None:
        norm = self.norm(raw)
        names = {f.name for f in self.domain.flags}
        if norm in FLAG_NOUNS:
            return tuple(f.name for f in self.domain.flags)
        if len(raw) == 1 and raw[0] in names:
            return (raw[0],)
        if len(raw) == 2 and singular(raw[0]) == "flag" and raw[1] in names:
            return (raw[1],)
        if len(raw) >= 3 and singular(raw[0]) == "flag" and raw[1].lower() in ("in", "at"):
            locs = self.location_set(raw[2:])
            if locs:
                return tuple(f.name for f in self.domain.flags if f.location in locs)
        return None

    # --- English ------------------------------------------------------------------------------
    def agents_noun(self, agents: tuple[str, ...]) -> tuple[str, bool]:
        """(noun, is_group): 'robot' for every agent, a type's name for all of its agents, else the names."""
        everyone = tuple(a.name for a in self.domain.agents)
        if tuple(agents) == everyone and len(agents) > 1:
            shadowed = "robot" in {t.lower() for t, members in self.types.items() if members != everyone}
            return ("agent" if shadowed else "robot"), True
        for tname, members in self.types.items():
            if tuple(agents) == members and len(members) > 1:
                return tname, True
        return ", ".join(agents), False

    def places_words(self, locations: tuple[str, ...]) -> str:
        if len(locations) == 1:
            return locations[0]
        for name, locs in self.zones.items():
            if tuple(locations) == tuple(locs):
                return f"zone {name} ({', '.join(locs)})"
        if tuple(locations) == self.domain.location_names:
            return "any location"
        return ", ".join(locations[:-1]) + " or " + locations[-1]

    def say(self, c: Cond) -> str:
        """A condition in plain English."""
        if isinstance(c, Not):
            return self.say_not(c.arg)
        if isinstance(c, Truth):
            return "true" if c.value else "false"
        if isinstance(c, MissionDone):
            return "the mission is complete"
        if isinstance(c, MissionOver):
            return "the mission is over"
        if isinstance(c, Visited):
            return f"{c.location} has been visited" + ("" if c.at_least == 1 else f" at least {c.at_least} times")
        if isinstance(c, AgentVisited):
            return f"{c.agent} has visited {c.location}"
        if isinstance(c, FlagsCollected):
            if c.at_least >= len(c.flags):
                return "all flags are collected" if len(c.flags) > 1 else f"flag {c.flags[0]} is collected"
            if len(c.flags) < len(self.domain.flags):
                return f"at least {c.at_least} of the flags {', '.join(c.flags)} are collected"
            return f"at least {c.at_least} flag{'s are' if c.at_least > 1 else ' is'} collected"
        if isinstance(c, AgentCount):
            state = f"in {self.places_words(c.locations)}" if c.what == "at" else "damaged"
            noun, group = self.agents_noun(c.agents)
            n = len(c.agents)
            if n == 1:
                return f"{c.agents[0]} is {'not ' if c.op == '<=' and c.n == 0 else ''}{state}"
            if c.op == "<=" and c.n == 0:
                return f"no {noun} is {state}" if group else f"none of {noun} is {state}"
            if c.op == ">=" and c.n >= n:
                return f"every {noun} is {state}" if group else f"all of {noun} are {state}"
            if c.op == ">=" and c.n == 1:
                return f"some {noun} is {state}" if group else f"one of {noun} is {state}"
            rel = {">=": "at least", "<=": "at most", "=": "exactly"}[c.op]
            return f"{rel} {c.n} {noun}s are {state}" if group else f"{rel} {c.n} of {noun} are {state}"
        if isinstance(c, ModelLabel):
            return f'"{c.label}" holds'
        if isinstance(c, ModelExpression):
            return f"{{{prism(c.expr)}}} holds"
        if isinstance(c, And):
            if all(isinstance(a, Visited) for a in c.args) and len({a.at_least for a in c.args}) == 1:
                n = c.args[0].at_least
                locs = [a.location for a in c.args]
                return f"each of {', '.join(locs)} has been visited" + ("" if n == 1 else f" at least {n} times")
            return " and ".join(self._paren(a) for a in c.args)
        if isinstance(c, Or):
            return " or ".join(self._paren(a) for a in c.args)
        raise TypeError(c)

    def say_not(self, c: Cond) -> str:
        """The negation of a condition, said positively where English allows."""
        if isinstance(c, Not):
            return self.say(c.arg)
        if isinstance(c, AgentCount) and len(c.agents) > 1:
            if c.op == "<=" and c.n == 0:
                return self.say(AgentCount(c.agents, c.what, c.locations, ">=", 1))
            if c.op == ">=" and c.n == 1:
                return self.say(AgentCount(c.agents, c.what, c.locations, "<=", 0))
        if isinstance(c, AgentCount) and len(c.agents) == 1:
            state = f"in {self.places_words(c.locations)}" if c.what == "at" else "damaged"
            return f"{c.agents[0]} is {'' if c.op == '<=' and c.n == 0 else 'not '}{state}"
        if isinstance(c, Visited):
            return f"{c.location} has not been visited" + ("" if c.at_least == 1 else f" {c.at_least} times")
        if isinstance(c, MissionDone):
            return "the mission is not complete"
        if isinstance(c, FlagsCollected) and c.at_least == 1:
            return "no flag is collected" if len(c.flags) > 1 else f"flag {c.flags[0]} is not collected"
        return f"not ({self.say(c)})"

    def _paren(self, c: Cond) -> str:
        text = self.say(c)
        return f"({text})" if isinstance(c, (And, Or)) else text


@dataclass(frozen=True)
class Unresolved(Cond):
    """A condition of a mission whose domain or model could not be read: it stands in for the nouns so that the
    rest of the sentence is still checked. Never part of a Mission."""

    span: Span


class ConditionReader:
    """Turns the conditions of a mission into Conds, collecting located errors.

    Against a domain (`vocabulary`), a user's model (`model_labels`: its labels), or neither when that could
    not be read: then only what does not depend on it is checked, and nouns stay `Unresolved`."""

    def __init__(self, vocabulary: Vocabulary | None, diag: Collector, model_labels: frozenset[str] | None = None,
                 model_names: frozenset[str] | None = None):
        self.v = vocabulary
        self.diag = diag
        self.model_labels = model_labels
        self.model_names = model_names  # a model's variables, constants and formulas (a ModelNames, typed)

    @property
    def unavailable(self) -> bool:
        return self.v is None and self.model_labels is None

    def cond(self, t: Condition) -> Cond | None:
        if isinstance(t, Negation):
            inner = self.cond(t.arg)
            return None if inner is None else Not(inner)
        if isinstance(t, Conjunction):
            parts = [self.cond(c) for c in t.args]
            return None if any(p is None for p in parts) else all_of(parts)
        if isinstance(t, Disjunction):
            parts = [self.cond(c) for c in t.args]
            return None if any(p is None for p in parts) else any_of(parts)
        if isinstance(t, Expression):
            return self.expression(t)
        if self.unavailable:
            return Unresolved(t.span)
        if isinstance(t, Label):
            name = t.name
            if self.model_labels is not None and name not in self.model_labels and name not in STORM_LABELS:
                self.diag.error(f"the model has no label \"{name}\"", t.span,
                                hint=did_you_mean(name, self.model_labels) or
                                f"its labels: {', '.join(sorted(self.model_labels)) or 'none'}", code="E0603")
                return None
            if self.model_labels is None and name not in ("done", "stuck", "end"):
                self.diag.error(f"\"{name}\" is not a label amarlc knows in a domain's model", t.span,
                                hint="say it in words (e.g. 'r0 is at p1'), or use \"done\", \"stuck\" or \"end\"",
                                code="E0603")
                return None
            return ModelLabel(name)
        if self.v is None:
            self.diag.error(MODEL_CONDITIONS, t.span, code="E0604")
            return None
        if isinstance(t, IsAt):
            return self.is_at(t)
        if isinstance(t, IsState):
            return self.is_state(t)
        if isinstance(t, BeenVisited):
            return self.been_visited(t)
        if isinstance(t, HasVisited):
            return self.has_visited(t)
        raise TypeError(t)

    def expression(self, t: Expression) -> Cond | None:
        if self.v is not None:
            self.diag.error("braces hold an expression over the variables of a user's model ('uses model'); "
                            "over a domain, say the condition in words", t.span,
                            hint="for example 'r0 is at p1', 'p3 has been visited' or 'the mission is complete'",
                            code="E0604")
            return None
        expr = read_expression(t.text, t.text_span, self.model_names)
        if isinstance(expr, Diagnostic):
            self.diag.diagnostics.append(expr)
            return None
        return ModelExpression(expr)

    # noun phrases ---------------------------------------------------------------------------------
    def agents(self, np: NounPhrase) -> tuple[str, tuple[str, ...], int | None] | None:
        _, raw = phrase(np.words)
        agents = self.v.agent_set(raw)
        if agents is None:
            text = " ".join(raw)
            self.diag.error(f"'{text}' is not an agent, an agent type or a word for agents", np.words.span,
                            hint=did_you_mean(text, self.v.agent_candidates()) or self.v.known_agents(), code="E0501")
            return None
        return np.kind, agents, (np.numbers[0].value if np.numbers else None)

    def places(self, words: Words) -> tuple[str, ...] | None:
        _, raw = phrase(words)
        locs = self.v.location_set(raw)
        if locs is None:
            text = " ".join(raw)
            hint = did_you_mean(text, self.v.location_candidates()) or self.v.known_places()
            self.diag.error(f"'{text}' is not a location, a kind of location or a zone of this domain",
                            words.span, hint=hint, code="E0501")
        return locs

    def count(self, kind: str, agents: tuple[str, ...], n: int | None, what: str, locs) -> Cond:
        total = len(agents)
        if kind == "every" or (kind == "named" and total > 1):
            return AgentCount(agents, what, locs, ">=", total)
        if kind == "none":
            return AgentCount(agents, what, locs, "<=", 0)
        if kind == "some":
            return AgentCount(agents, what, locs, ">=", 1)
        if kind == "at_least":
            return AgentCount(agents, what, locs, ">=", n)
        return AgentCount(agents, what, locs, ">=", total)

    # atoms -------------------------------------------------------------------------------------------
    def is_at(self, t: IsAt) -> Cond | None:
        np = t.subject
        who = self.agents(np)
        locs = self.places(t.place)
        if who is None or locs is None:
            return None
        kind, agents, n = who
        if n is not None and n > len(agents):
            self.diag.error(f"there are only {len(agents)} such agents, not {n}", np.span, code="E0507")
            return None
        c = self.count(kind, agents, n, "at", locs)
        return Not(c) if t.negated else c

    def is_state(self, t: IsState) -> Cond | None:
        np = t.subject
        state = t.state
        _, raw = phrase(np.words)
        if state in ("complete", "completed", "over"):
            if self.v.norm(raw) not in ("mission", "mission complete"):
                self.diag.error(f"only the mission is {state}; say 'the mission is {state}'", np.span,
                                code="E0509")
                return None
            c = MissionOver() if state == "over" else MissionDone()
        elif state == "collected":
            c = self.flags(np)
            if c is None:
                return None
        else:  # damaged
            who = self.agents(np)
            if who is None:
                return None
            if not self.v.domain.has_damage:
                self.diag.warning("no route of this domain can damage an agent, so this is never true", t.span,
                                  code="W0502")
            kind, agents, n = who
            c = self.count(kind, agents, n, "damaged", ())
        return Not(c) if t.negated else c

    def flags(self, np: NounPhrase) -> Cond | None:
        _, raw = phrase(np.words)
        flags = self.v.flag_set(raw)
        if flags is None:
            text = " ".join(raw)
            self.diag.error(f"'{text}' is not a flag or a kind of flag", np.words.span,
                            hint=did_you_mean(text, list(FLAG_NOUNS) + [f.name for f in self.v.domain.flags]),
                            code="E0501")
            return None
        if not flags:
            self.diag.error("the domain has no such flags", np.span, code="E0501")
            return None
        if np.kind == "at_least":
            first = np.numbers[0]
            n = first.value
            if len(np.numbers) == 2 and np.numbers[1].value != len(flags):
                self.diag.error(f"the domain has {len(flags)} flags, not {np.numbers[1].value}", np.numbers[1].span,
                                hint=f"write 'At least {n} of the {len(flags)} flags'", code="E0507")
                return None
            if n > len(flags):
                self.diag.error(f"only {len(flags)} flags exist, so {n} cannot be collected", first.span,
                                code="E0507")
                return None
            if n <= 0:
                self.diag.error("the number of flags must be at least 1", first.span, code="E0507")
                return None
        elif np.kind == "some":
            n = 1
        elif np.kind == "none":
            return Not(FlagsCollected(flags, 1))
        else:
            n = len(flags)
        return FlagsCollected(flags, n)

    def been_visited(self, t: BeenVisited) -> Cond | None:
        np = t.subject
        locs = self.places(np.words)
        if locs is None:
            return None
        n = t.times.value if t.times is not None else 1
        if n > MAX_COUNT:
            self.diag.error(f"a visit count is at most {MAX_COUNT:,}", t.times.span, code="E0104")
            return None
        parts = [Visited(l, n) for l in locs]
        if np.kind == "none":
            return all_of(Not(p) for p in parts)
        if np.kind == "some":
            return any_of(parts)
        return all_of(parts)

    def has_visited(self, t: HasVisited) -> Cond | None:
        np = t.subject
        who = self.agents(np)
        locs = self.places(t.place)
        if who is None or locs is None:
            return None
        kind, agents, n = who
        if kind == "some" or (kind == "at_least" and n == 1):
            c = all_of(Visited(l, 1) for l in locs)
        elif kind == "none":
            c = all_of(Not(Visited(l, 1)) for l in locs)
        elif kind == "at_least":
            self.diag.error("amarlc can say whether one agent, some agent, every agent or no agent has visited a "
                            "place, not how many", np.span, code="E0506")
            return None
        else:
            c = all_of(AgentVisited(a, l) for a in agents for l in locs)
        return Not(c) if t.negated else c


MODEL_CONDITIONS = ("with 'uses model', conditions are the model's labels in quotes (\"elected\") or expressions "
                    "over its variables in braces ({s = 7})")


def _listed(names: list[str], limit: int) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")
