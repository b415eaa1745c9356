"""The mission: which domain, what completes the mission, and the requirements to check.

Mission goals ("Every patrol point shall be visited at least 3 times") define when the mission
is complete; caps ("No location shall be visited more than 4 times") restrict the model; other
requirements are checked on it. Every statement carries an ID, so every output traces back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lark import Token, Tree

from .diagnostics import Collector, Span, did_you_mean, error
from .domain import Domain, load_domain
from .logic import AgentCount, Cond, FlagsCollected, Not, Visited, all_of
from .names import identifier_problem
from .syntax import parse, span_of

# nouns that mean "any location" and "any agent" in every domain
LOCATION_NOUNS = ("location", "place", "room", "point", "patrol point", "waypoint", "area", "site")
AGENT_NOUNS = ("agent", "robot", "drone", "rover", "vehicle", "uav", "member")
FLAG_NOUNS = ("flag", "goal", "item", "target", "object")


@dataclass(frozen=True)
class Requirement:
    """One checked statement: a Storm property plus the labels it needs."""

    id: str
    text: str
    span: Span
    kind: str  # "mission" | "visits" | "cap" | "flags" | "end" | "pctl"
    formula: str
    labels: tuple[tuple[str, Cond], ...] = ()
    verdict: str | None = None  # "one": holds iff the value is 1; "bool": a qualitative result; None: a query
    formula_span: Span | None = None
    note: str = ""


@dataclass(frozen=True)
class Goal:
    """A mission goal or restriction, as amarlc read it."""

    id: str
    kind: str  # "visits" | "cap" | "flags" | "end"
    condition: Cond  # what holds when the mission is complete (caps: TRUE)
    caps: tuple[tuple[str, int], ...]  # location -> most visits allowed
    text: str
    span: Span
    agents: tuple[tuple[str, ...], ...] = ()  # agent sets named by the goal


@dataclass(frozen=True)
class Mission:
    name: str
    file: str
    domain: Domain
    goals: tuple[Goal, ...]
    requirements: tuple[Requirement, ...]
    spans: dict = field(default_factory=dict)
    warnings: tuple = ()

    @property
    def done_condition(self) -> Cond:
        return all_of(g.condition for g in self.goals if g.kind != "cap")

    @property
    def caps(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for g in self.goals:
            for loc, n in g.caps:
                out[loc] = min(out.get(loc, n), n)
        return out

    @property
    def agent_sets(self) -> list[tuple[str, ...]]:
        from .logic import agent_sets

        sets = [s for g in self.goals for s in g.agents]
        for r in self.requirements:
            for _, cond in r.labels:
                sets.extend(agent_sets(cond))
        return sets

    def requirement(self, rid: str) -> Requirement:
        return {r.id: r for r in self.requirements}[rid]


def load_mission(path: str | Path) -> Mission:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error("mission file not found", Span(str(path), 1, 1), code="E-file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"cannot read mission file: {exc}", Span(str(path), 1, 1), code="E-file") from None
    return parse_mission(text, str(path))


def parse_mission(text: str, file: str = "<mission>") -> Mission:
    tree = parse("mission", text, file, what="mission file")
    return MissionBuilder(file, text).build(tree)


def singular(word: str) -> str:
    w = word.lower()
    if w.endswith("ies") and len(w) > 4:
        return w[:-3] + "y"
    if w.endswith("s") and not w.endswith("ss") and len(w) > 2:
        return w[:-1]
    return w


ARTICLES = ("a", "an", "the")


def phrase(words: Tree) -> tuple[str, list[str]]:
    """A noun phrase's words, without a leading article ("an irradiated zone" -> irradiated zone)."""
    raw = [str(t) for t in words.children]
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

    def _norm(self, raw: list[str]) -> str:
        return " ".join(singular(w) for w in raw)

    def location_set(self, raw: list[str]) -> tuple[str, ...] | None:
        """Locations meant by a noun phrase: a kind, a generic noun, '<zone> <noun>', a zone, a name."""
        norm = self._norm(raw)
        all_locs = self.domain.location_names
        if len(raw) == 1 and raw[0] in self.locations:
            return (raw[0],)
        for name, locs in self.kinds.items():
            if norm == self._norm(name.split()):
                return locs
        if norm in LOCATION_NOUNS:
            return all_locs
        # "<zone> <noun>" or "<noun> in <zone>" or "<zone> zone" or "zone <zone>"
        words = norm.split()
        if len(raw) >= 2:
            zone_word, rest = raw[0], self._norm(raw[1:])
            if zone_word in self.zones and (rest in LOCATION_NOUNS or rest == "zone" or
                                            any(rest == self._norm(k.split()) for k in self.kinds)):
                locs = self.zones[zone_word]
                for name, klocs in self.kinds.items():
                    if rest == self._norm(name.split()):
                        return tuple(l for l in klocs if l in locs)
                return locs
            if words[0] == "zone" and len(raw) == 2 and raw[1] in self.zones:
                return self.zones[raw[1]]
        if len(raw) == 1 and raw[0] in self.zones:
            return self.zones[raw[0]]
        return None

    def location_candidates(self) -> list[str]:
        out = list(self.locations) + list(self.kinds) + list(LOCATION_NOUNS)
        out += [f"{z} zone" for z in self.zones] + [f"{z} location" for z in self.zones]
        return out

    def agent_set(self, raw: list[str]) -> tuple[str, ...] | None:
        norm = self._norm(raw)
        if len(raw) == 1 and raw[0] in self.agents:
            return (raw[0],)
        if norm in AGENT_NOUNS:
            return tuple(a.name for a in self.domain.agents)
        words = norm.split()
        for tname, members in self.types.items():
            if norm == tname.lower() or (len(words) >= 2 and raw[0] == tname and " ".join(words[1:]) in AGENT_NOUNS):
                return members
        return None

    def agent_candidates(self) -> list[str]:
        return list(self.agents) + list(self.types) + list(AGENT_NOUNS)

    def flag_set(self, raw: list[str]) -> tuple[str, ...] | None:
        norm = self._norm(raw)
        if norm in FLAG_NOUNS:
            return tuple(f.name for f in self.domain.flags)
        if len(raw) == 1 and raw[0] in {f.name for f in self.domain.flags}:
            return (raw[0],)
        return None


class MissionBuilder:
    def __init__(self, file: str, text: str):
        self.file = file
        self.text = text
        self.diag = Collector()
        self.goals: list[Goal] = []
        self.requirements: list[Requirement] = []
        self.ids: dict[str, Span] = {}

    def span(self, node) -> Span:
        return span_of(node, self.file)

    def build(self, tree: Tree) -> Mission:
        header = tree.children[0]
        strings = [t for t in header.children if isinstance(t, Token)]
        name = strings[0].strip('"') if len(strings) == 2 else Path(self.file).stem
        domain_tok = strings[-1]
        domain_path = Path(str(domain_tok).strip('"'))
        if not domain_path.is_absolute():
            domain_path = Path(self.file).parent / domain_path
        if not domain_path.exists():
            raise error(f"domain file '{domain_path}' not found", self.span(domain_tok),
                        hint="paths are relative to the mission file", code="E-file")
        domain = load_domain(domain_path)
        self.vocab = Vocabulary(domain)
        self.domain = domain
        for stmt in tree.children[1:]:
            self.requirement(stmt)
        if not self.goals:
            self.diag.error("the mission states no goal, so it never completes", Span(self.file, 1, 1),
                            hint="add e.g. 'G1: Every location shall be visited at least once.'", code="E-goal")
        self.diag.raise_if_errors()
        requirements = [self.mission_requirement()] + self.requirements
        self.check_goal_reachability(domain)
        self.diag.raise_if_errors()
        return Mission(name, self.file, domain, tuple(self.goals), tuple(requirements), dict(self.ids),
                       tuple(domain.warnings) + tuple(self.diag.warnings))

    def mission_requirement(self) -> Requirement:
        ids = ", ".join(g.id for g in self.goals if g.kind != "cap")
        return Requirement(
            id="mission",
            text=f"The mission can be completed (goals {ids}) with probability 1.",
            span=Span(self.file, 1, 1),
            kind="mission",
            formula='Pmax=? [F "done"]',
            verdict="one",
        )

    # --- statements ---------------------------------------------------------------------
    def requirement(self, node: Tree) -> None:
        id_tok, body = node.children
        rid = str(id_tok)
        span = self.span(node)
        text = self.source_text(body)
        problem = identifier_problem(rid, standalone=True)
        if problem:
            self.diag.error(f"'{rid}' cannot be a requirement ID: {problem}", self.span(id_tok), code="E-name")
            return
        if rid == "mission":
            self.diag.error("'mission' is the ID amarlc gives the mission-completion check", self.span(id_tok))
            return
        if rid in self.ids:
            self.diag.error(f"duplicate requirement ID '{rid}' (first used at line {self.ids[rid].line})",
                            self.span(id_tok), code="E-duplicate")
            return
        self.ids[rid] = self.span(id_tok)
        if body.data == "pctl":
            tok = body.children[0]
            formula = _strip_comment(str(tok)).strip()
            self.requirements.append(Requirement(rid, text, span, "pctl", formula, (), _verdict_of(formula),
                                                 self.span(tok)))
            return
        handler = {"obligation": self.obligation, "end_goal": self.end_goal}[body.data]
        handler(rid, body, text, span)

    def source_text(self, node: Tree) -> str:
        """The requirement as written, without its ID, on one line, with its final period."""
        meta = node.meta
        end = meta.end_pos
        rest = self.text[end:end + 1]
        text = self.text[meta.start_pos:end] + ("." if rest == "." else "")
        return " ".join(text.split())

    def obligation(self, rid: str, node: Tree, text: str, span: Span) -> None:
        subject, predicate = node.children
        kind, pred = subject.data, predicate.data
        if pred in ("visited", "visited_more_than", "visited_at_most"):
            locs = self.locations_of(subject)
            if locs is None:
                return
            if pred == "visited":
                if kind == "none":
                    self.diag.error("'No ... shall be visited' forbids every visit; say 'more than N times' for a cap",
                                    self.span(subject), code="E-goal")
                    return
                n = self.count_of(predicate.children[0]) if predicate.children else 1
                if n is None:
                    return
                cond = all_of(Visited(l, n) for l in locs)
                self.goals.append(Goal(rid, "visits", cond, (), text, span))
                self.requirements.append(Requirement(
                    rid, text, span, "visits", f'Pmax=? [F "{rid}"]', ((rid, cond),), "one",
                    note="achievable with probability 1 on its own"))
            else:
                if pred == "visited_more_than" and kind != "none":
                    self.diag.error("a cap reads 'No <locations> shall be visited more than N times'",
                                    self.span(subject), code="E-goal")
                    return
                if pred == "visited_at_most" and kind == "none":
                    self.diag.error("say 'Every <location> shall be visited at most N times' or 'No <location> "
                                    "shall be visited more than N times'", self.span(subject), code="E-goal")
                    return
                n = self.count_of(predicate.children[0])
                if n is None:
                    return
                caps = tuple((l, n) for l in locs)
                holds = all_of(Not(Visited(l, n + 1)) for l in locs)
                self.goals.append(Goal(rid, "cap", holds, caps, text, span))
                self.requirements.append(Requirement(
                    rid, text, span, "cap", f'Pmin=? [G "{rid}"]', ((rid, holds),), "one",
                    note="enforced by the model: moves into a location at its cap are disabled"))
            return
        if pred == "collected":
            self.flags_goal(rid, subject, text, span)
            return
        self.diag.error("this sentence is not a mission goal amarlc knows", self.span(node),
                        hint="goals read like 'Every patrol point shall be visited at least 3 times', 'At least 6 "
                             "of the 9 flags shall be collected' or 'When the mission is complete, no robot shall "
                             "be in an irradiated zone'", code="E-goal")

    def flags_goal(self, rid: str, subject: Tree, text: str, span: Span) -> None:
        words = subject.children[-1]
        _, raw = phrase(words)
        flags = self.vocab.flag_set(raw)
        if flags is None:
            hint = did_you_mean(" ".join(raw), list(FLAG_NOUNS) + [f.name for f in self.domain.flags])
            self.diag.error(f"'{' '.join(raw)}' is not a flag or a kind of flag", self.span(words), hint=hint,
                            code="E-unknown")
            return
        if not self.domain.flags:
            self.diag.error("the domain has no flags to collect", self.span(subject),
                            hint="declare them with 'flags at ...' or put '*' cells in the map", code="E-goal")
            return
        if subject.data == "at_least":
            ints = [t for t in subject.children if isinstance(t, Token) and t.type == "INT"]
            n = int(ints[0])
            if len(ints) == 2 and int(ints[1]) != len(flags):
                self.diag.error(f"the domain has {len(flags)} flags, not {ints[1]}", self.span(ints[1]),
                                hint=f"write 'At least {n} of the {len(flags)} flags'", code="E-goal")
                return
            if n > len(flags):
                self.diag.error(f"only {len(flags)} flags exist, so {n} cannot be collected", self.span(ints[0]),
                                code="E-goal")
                return
            if n <= 0:
                self.diag.error("the number of flags must be at least 1", self.span(ints[0]), code="E-goal")
                return
        elif subject.data in ("every", "named"):
            n = len(flags)
        else:
            self.diag.error("say how many flags, e.g. 'At least 4 of the 6 flags shall be collected'",
                            self.span(subject), code="E-goal")
            return
        cond = FlagsCollected(flags, n)
        self.goals.append(Goal(rid, "flags", cond, (), text, span))
        self.requirements.append(Requirement(rid, text, span, "flags", f'Pmax=? [F "{rid}"]', ((rid, cond),), "one",
                                             note="achievable with probability 1 on its own"))

    def end_goal(self, rid: str, node: Tree, text: str, span: Span) -> None:
        subject, predicate = node.children[-2], node.children[-1]
        if predicate.data != "located":
            self.diag.error("at completion amarlc can require where agents are: '..., no robot shall be in <zone>'",
                            self.span(predicate), code="E-goal")
            return
        agents = self.agents_of(subject)
        if agents is None:
            return
        place = predicate.children[0]
        words = place.children[-1]
        _, raw = phrase(words)
        locs = self.vocab.location_set(raw)
        if locs is None:
            self.unknown_place(raw, words)
            return
        if subject.data == "none":
            cond = AgentCount(agents, "at", locs, "<=", 0)
        elif subject.data == "every" or len(agents) == 1:
            cond = AgentCount(agents, "at", locs, ">=", len(agents))
        elif subject.data == "at_least":
            n = int(next(t for t in subject.children if isinstance(t, Token) and t.type == "INT"))
            cond = AgentCount(agents, "at", locs, ">=", n)
        else:
            cond = AgentCount(agents, "at", locs, ">=", len(agents))
        self.goals.append(Goal(rid, "end", cond, (), text, span, (agents,)))
        self.requirements.append(Requirement(
            rid, text, span, "end", f'Pmax=? [F ("done" & "{rid}")]', ((rid, cond),), "one",
            note="holds when the mission completes, by construction of 'done'"))

    # --- noun phrases ------------------------------------------------------------------
    def locations_of(self, subject: Tree) -> tuple[str, ...] | None:
        words = subject.children[-1]
        _, raw = phrase(words)
        locs = self.vocab.location_set(raw)
        if locs is None:
            self.unknown_place(raw, words)
            return None
        if subject.data == "named" and len(locs) > 1:
            pass  # "Patrol points shall be visited" reads as every patrol point
        return locs

    def unknown_place(self, raw: list[str], words: Tree) -> None:
        text = " ".join(raw)
        hint = did_you_mean(text, self.vocab.location_candidates())
        if hint is None:
            kinds = [k for k in self.vocab.kinds] + ["location"] + [f"{z} zone" for z in self.vocab.zones]
            hint = "known: " + ", ".join(kinds[:8])
        self.diag.error(f"'{text}' is not a location, a kind of location or a zone of this domain",
                        self.span(words), hint=hint, code="E-unknown")

    def agents_of(self, subject: Tree) -> tuple[str, ...] | None:
        words = subject.children[-1]
        _, raw = phrase(words)
        agents = self.vocab.agent_set(raw)
        if agents is None:
            text = " ".join(raw)
            self.diag.error(f"'{text}' is not an agent, an agent type or a word for agents", self.span(words),
                            hint=did_you_mean(text, self.vocab.agent_candidates()), code="E-unknown")
            return None
        if not agents:
            self.diag.error(f"no agent has type '{' '.join(raw)}'", self.span(words), code="E-goal")
            return None
        return agents

    def count_of(self, node) -> int | None:
        if isinstance(node, Tree):
            if node.data in ("at_least_times", "exactly_times"):
                return self.count_of(node.children[0])
            if node.data == "once":
                return 1
            if node.data == "twice":
                return 2
            if node.data == "number":
                n = int(node.children[0])
                if n < 1:
                    self.diag.error("a visit count must be at least 1", self.span(node), code="E-goal")
                    return None
                return n
        return None

    def check_goal_reachability(self, domain: Domain) -> None:
        """A location that must be visited must be reachable by some agent (networkx)."""
        for goal in self.goals:
            if goal.kind != "visits":
                continue
            for cond in _visited_atoms(goal.condition):
                reachers = [a for a in domain.agents
                            if self._can_enter(domain, a, cond.location)]
                if not reachers:
                    self.diag.error(f"goal {goal.id} needs '{cond.location}' to be visited, but no agent can reach it "
                                    "from its start", goal.span,
                                    hint="check the routes into it and the agent types that avoid it",
                                    code="E-unreachable")

    @staticmethod
    def _can_enter(domain: Domain, agent, location: str) -> bool:
        import networkx as nx

        g = domain.movement_graph(domain.type_of(agent))
        if location not in g:
            return False
        # a visit is an entry: the location must be the target of a usable route reachable from the start
        preds = [u for u in g.predecessors(location)]
        return any(u == agent.start or nx.has_path(g, agent.start, u) for u in preds)


def _visited_atoms(cond: Cond) -> list[Visited]:
    from .logic import And

    if isinstance(cond, Visited):
        return [cond]
    if isinstance(cond, And):
        return [v for c in cond.args for v in _visited_atoms(c)]
    return []


def _strip_comment(text: str) -> str:
    """Drop a trailing // comment that is not inside a string."""
    in_string = False
    for i, ch in enumerate(text):
        if ch == '"':
            in_string = not in_string
        elif not in_string and text.startswith("//", i):
            return text[:i]
    return text


def _verdict_of(formula: str) -> str | None:
    """Queries (=?) have no verdict; bounded properties are qualitative."""
    return None if "=?" in formula else "bool"

