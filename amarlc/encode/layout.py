"""From a resolved mission to an MDP (ModelIR): the semantics, and the lowering both layouts share.

Agents move one at a time along routes; a move into a location at its visit cap is disabled;
entering a location counts a visit and collects its flags; a route with damage probability d
leaves the agent damaged (it arrives, then moves no more) with probability d. When the
mission goals hold, the policy may choose `done`, which ends the mission. If the domain says
`agents may stop`, the team may also stop at any time, ending the mission unfinished (an agent
that merely waits is one the policy does not move: moves interleave); with `agents must move`
the team goes on while any move is possible, as in the thesis's models. A mission that ends
unfinished, stopped or with no move left, is `stuck`. Both ends loop in an absorbing `end`.

Two layouts of this semantics (amarlc.encode.compact, amarlc.encode.thesis) differ only in the
state they keep: which agents share variables, which locations get visit counters and how large,
and what the variables are called. `Layout` does everything else: conditions lowered to those
variables, the commands, labels, rewards, and the check that generated names do not clash.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from fractions import Fraction
from typing import NamedTuple

from amarlc.diagnostics import AmarlcError, Diagnostic
from amarlc.encode.ir import Command, Constant, ModelIR, Named, RewardItem, RewardStructure, Section, Update, Variable
from amarlc.front.domain import Agent, AgentType, Attributes, Domain, Route
from amarlc.front.mission import Mission, RequirementKind
from amarlc.ir.cond import (
    AgentCount,
    AgentVisited,
    And,
    Cond,
    FlagsCollected,
    MissionDone,
    MissionOver,
    ModelLabel,
    Not,
    Or,
    Truth,
    Visited,
    visit_needs,
    walk,
)
from amarlc.ir.expr import FALSE, TRUE, Expr, add, and_, eq, ge, ite, le, lit, lt, max_, min_, ne, not_, or_, var


@dataclass(frozen=True)
class Move:
    """What a move action means, for reading policies back."""

    action: str
    group: str
    agents: tuple[str, ...]
    source: str
    target: str
    route: str
    damage: Fraction


STATUS_ACTIVE, STATUS_DAMAGED = "active", "damaged"
COUNT_FROM = 4  # from this many interchangeable agents on, a group is counted per location (see Group)


class AgentGroup(NamedTuple):
    """Agents that share variables: a single agent and its location, a sorted tuple of locations, or (with
    `counted`) one count per location code (variables[code] agents of the group are at that code)."""

    name: str  # prefix of its action labels
    agents: tuple[str, ...]
    variables: tuple[str, ...]
    counted: bool = False


@dataclass(frozen=True)
class EncodedModel:
    """The encoding stage's result: the model, and what its actions, labels and variables mean."""

    ir: ModelIR
    encoding: str
    moves: dict[str, Move]  # action -> the move it makes
    labels: dict[str, Expr]  # label -> its expression over the model's variables
    groups: tuple[AgentGroup, ...]
    status_codes: tuple[str, ...]  # an agent's variable is location + (number of locations) * status index
    counters: dict[str, Counter]  # location -> its visit counter (for estimating the model's size)


@dataclass(frozen=True)
class Group:
    """Agents merged into one sorted tuple of variables (or a single agent), as the layout sees them.

    A sorted tuple needs, per route, one command per member with an assignment per member: its text
    grows with the square of the group. From COUNT_FROM agents on, a group is counted instead: one
    variable per location code holding how many members are there, one command per route. Both are
    the same quotient (a multiset of locations), so they have the same states."""

    name: str
    type: AgentType
    agents: tuple[Agent, ...]
    slots: tuple[str, ...]  # variable names: kept sorted by value, or (counted) one per location code
    counted: bool = False

    @property
    def commands_per_move(self) -> int:
        return 1 if self.counted else len(self.slots)


@dataclass(frozen=True)
class Counter:
    """A location's visit counter."""

    variable: str
    high: int
    capped: bool  # the location has a visit cap: moves into it stop at the cap instead of saturating


@dataclass(frozen=True)
class GroupMove:
    """One group's move along one route."""

    action: str
    group: Group
    route: Route
    attributes: Attributes


class Layout(ABC):
    """The shared lowering; a subclass says which state the model keeps (the methods marked 'layout')."""

    encoding: str
    module: str

    def __init__(self, mission: Mission):
        if mission.domain is None:
            raise ValueError("a mission that uses its own model has nothing to encode")
        self.mission = mission
        self.domain: Domain = mission.domain
        self.loc_index = {loc.name: loc.index for loc in self.domain.locations}
        self.L = len(self.domain.locations)
        self.caps = mission.caps
        _check_caps_against_goals(mission)
        self.statuses = (STATUS_ACTIVE, STATUS_DAMAGED) if self.domain.has_damage else (STATUS_ACTIVE,)
        self.groups = self._groups()
        self.counters = self.make_counters(self._visit_needs())
        self.flag_vars = {loc: self.flag_variable(loc) for loc in self.domain.flag_locations}
        self.visit_bits = self._visit_bits()
        self.group_moves = self._group_moves()

    # --- what a layout decides -----------------------------------------------------------
    @abstractmethod
    def agent_classes(self) -> list[list[Agent]]:
        """layout: the agents that share variables (each class becomes a group)."""

    @abstractmethod
    def make_counters(self, needs: dict[str, int]) -> dict[str, Counter]:
        """layout: the visit counters, given the count each location needs (capped locations included)."""

    @abstractmethod
    def flag_variable(self, location: str) -> str:
        """layout: the Boolean that says a flagged location's flags are collected."""

    @abstractmethod
    def counter_comment(self, location: str, counter: Counter) -> str:
        """layout: the comment on a counter's declaration."""

    def constants(self) -> tuple[Constant, ...]:
        """layout: constants of the generated model."""
        return ()

    def bound(self, n: int) -> Expr | int:
        """layout: a counter's bound as written in commands (a number, or a constant naming it)."""
        return n

    # --- the model --------------------------------------------------------------------------
    def encode(self) -> EncodedModel:
        sections = self.commands()
        guards = [c.guard for s in sections for c in s.commands if c.action != "stop"]
        blocked = not_(or_(guards))
        stopped = or_(var("stopped"), blocked) if self.domain.agents_may_stop else blocked
        stuck = and_(not_(var("finished")), stopped)
        sections.append(Section("the mission ends: completed ('done') or no move left ('stuck')", (
            Command("end", or_(var("finished"), var("stuck")), (Update(Fraction(1), ()),)),)))
        labels = self.labels()
        ir = ModelIR(
            title=f"{self.mission.name} ({self.encoding} encoding)",
            header=tuple(self.header()),
            module=self.module,
            constants=self.constants(),
            variables=tuple(self.variables()),
            sections=tuple(sections),
            formulas=(Named("stuck", stuck, "the mission is over but not complete: "
                                                     + ("the team stopped, or " if self.domain.agents_may_stop else "")
                                                     + "no move and no 'done' is possible"),),
            labels=tuple(labels),
            rewards=tuple(self.rewards()),
        )
        self.check_names(ir)
        return EncodedModel(
            ir=ir,
            encoding=self.encoding,
            moves={m.action: Move(m.action, m.group.name, tuple(a.name for a in m.group.agents), m.route.source,
                                  m.route.target, m.route.key, m.attributes.damage) for m in self.group_moves},
            labels={l.name: l.expr for l in labels},
            groups=tuple(AgentGroup(g.name, tuple(a.name for a in g.agents), g.slots, g.counted) for g in self.groups),
            status_codes=self.statuses,
            counters=dict(self.counters),
        )

    def code(self, location: str, status: str = STATUS_ACTIVE) -> int:
        return self.loc_index[location] + self.L * self.statuses.index(status)

    def _groups(self) -> list[Group]:
        d = self.domain
        groups = []
        per_type: dict[str, int] = {}
        for cls in sorted(self.agent_classes(), key=lambda c: c[0].index):
            t = d.type_of(cls[0])
            if len(cls) == 1:
                groups.append(Group(cls[0].name, t, tuple(cls), (cls[0].name,)))
                continue
            whole = len(cls) == sum(1 for a in d.agents if a.type == t.name)
            per_type[t.name] = per_type.get(t.name, 0) + 1
            name = t.name if whole else f"{t.name}_g{per_type[t.name]}"
            if len(cls) >= COUNT_FROM:
                counts = tuple(f"{name}_at_{loc.name}" + ("" if status == STATUS_ACTIVE else f"_{status}")
                               for status in self.statuses for loc in d.locations)
                groups.append(Group(name, t, tuple(cls), counts, counted=True))
            else:
                groups.append(Group(name, t, tuple(cls), tuple(f"{name}_{k + 1}" for k in range(len(cls)))))
        return groups

    def all_conditions(self) -> list[Cond]:
        return mission_conditions(self.mission)

    def _visit_needs(self) -> dict[str, int]:
        return mission_visit_needs(self.mission)

    def _visit_bits(self) -> dict[tuple[str, str], str]:
        """(agent, location) -> Boolean, for requirements that ask whether one agent has been somewhere."""
        return {pair: f"visited_{pair[0]}_{pair[1]}" for pair in mission_visit_pairs(self.mission)}

    def _group_moves(self) -> list[GroupMove]:
        d = self.domain
        parallel = _parallel_pairs(d.routes)
        out = []
        for g in self.groups:
            for route in d.usable_routes(g.type):
                action = f"{g.name}_{route.source}_{route.target}"
                if (route.source, route.target) in parallel:
                    action += f"_{route.name}"
                out.append(GroupMove(action, g, route, d.attributes_for(route, g.type)))
        return out

    def variables(self) -> list[Variable]:
        out = []
        high = self.L * len(self.statuses) - 1
        code_note = ""
        if len(self.statuses) > 1:
            code_note = f"; code = location + {self.L} * status"
        for g in self.groups:
            starts = sorted(self.code(a.start) for a in g.agents)
            if g.counted:
                names = ", ".join(a.name for a in g.agents)
                for code, slot in enumerate(g.slots):
                    loc = self.domain.locations[code % self.L].name
                    status = self.statuses[code // self.L]
                    where = loc if status == STATUS_ACTIVE else f"{loc}, {status}"
                    out.append(Variable(slot, starts.count(code), 0, len(g.agents),
                                        f"how many of {names} are at {where}" if code == 0 else f"... at {where}"))
                continue
            for k, slot in enumerate(g.slots):
                if len(g.agents) == 1:
                    comment = f"location of {g.agents[0].name} (type {g.type.name}){code_note}"
                else:
                    names = ", ".join(a.name for a in g.agents)
                    comment = (f"{k + 1}. smallest location among {names} (interchangeable {g.type.name}s, "
                               f"kept sorted){code_note}")
                out.append(Variable(slot, starts[k], 0, high, comment))
        for loc, counter in self.counters.items():
            out.append(Variable(counter.variable, 0, 0, counter.high, self.counter_comment(loc, counter)))
        for loc, name in self.flag_vars.items():
            names = ", ".join(f.name for f in self.domain.flags_at(loc))
            out.append(Variable(name, False, comment=f"flags at {loc} collected ({names})"))
        for (agent, loc), name in self.visit_bits.items():
            out.append(Variable(name, False, comment=f"{agent} has entered {loc}"))
        out.append(Variable("finished", False, comment="the mission has been declared complete ('done')"))
        if self.domain.agents_may_stop:
            out.append(Variable("stopped", False, comment="the team has stopped before completing the mission"))
        return out

    # --- conditions -------------------------------------------------------------------
    def groups_of(self, agents: tuple[str, ...]) -> list[Group]:
        wanted = set(agents)
        out = []
        for g in self.groups:
            names = {a.name for a in g.agents}
            if names <= wanted:
                out.append(g)
            elif names & wanted:  # cannot happen: groups are refined by every agent set
                raise AssertionError(f"agent set {sorted(wanted)} splits group {g.name}")
        return out

    def lower(self, c: Cond) -> Expr:
        if isinstance(c, Truth):
            return TRUE if c.value else FALSE
        if isinstance(c, MissionDone):
            return var("finished")
        if isinstance(c, MissionOver):
            return or_(var("finished"), var("stuck"))
        if isinstance(c, ModelLabel):
            return {"done": var("finished"), "stuck": var("stuck"), "end": or_(var("finished"), var("stuck"))}[c.label]
        if isinstance(c, AgentVisited):
            return var(self.visit_bits[(c.agent, c.location)])
        if isinstance(c, Not):
            return not_(self.lower(c.arg))
        if isinstance(c, And):
            return and_(self.lower(a) for a in c.args)
        if isinstance(c, Or):
            return or_(self.lower(a) for a in c.args)
        if isinstance(c, Visited):
            counter = self.counters[c.location]
            return ge(var(counter.variable), c.at_least) if c.at_least <= counter.high else FALSE
        if isinstance(c, FlagsCollected):
            by_loc: dict[str, int] = {}
            for f in self.domain.flags:
                if f.name in c.flags:
                    by_loc[f.location] = by_loc.get(f.location, 0) + 1
            total = sum(by_loc.values())
            if c.at_least >= total:
                return and_(var(self.flag_vars[l]) for l in sorted(by_loc, key=self.loc_index.get))
            terms = [ite(var(self.flag_vars[loc]), n, 0)
                     for loc, n in sorted(by_loc.items(), key=lambda kv: self.loc_index[kv[0]])]
            return ge(add(*terms), c.at_least)
        if isinstance(c, AgentCount):
            if c.what == "at":
                codes = sorted(self.code(l, s) for l in c.locations for s in self.statuses)
            elif c.what == "damaged":
                codes = sorted(self.code(l, STATUS_DAMAGED) for l in self.domain.location_names) \
                    if STATUS_DAMAGED in self.statuses else []
            else:
                raise TypeError(f"unknown agent predicate {c.what!r}")
            atoms = []  # one truth value per agent of a single or sorted group
            counts = []  # how many agents of counted groups
            size = 0
            for g in self.groups_of(c.agents):
                size += len(g.agents)
                if g.counted:
                    counts.extend(var(g.slots[code]) for code in codes)
                else:
                    atoms.extend(or_(eq(var(s), code) for code in codes) for s in g.slots)
            if c.op == "<=" and c.n <= 0:
                return and_([not_(a) for a in atoms] + [eq(v, 0) for v in counts])
            if c.op == ">=" and c.n >= size and not counts:
                return and_(atoms)
            if c.op == ">=" and c.n == 1:
                return or_(atoms + [ge(v, 1) for v in counts])
            count = add(*[ite(a, 1, 0) for a in atoms], *counts)
            return {">=": ge, "<=": le, "=": eq}[c.op](count, c.n)
        raise TypeError(f"cannot lower {c!r}")

    # --- commands -----------------------------------------------------------------------
    def commands(self) -> list[Section]:
        sections: list[Section] = []
        for g in self.groups:
            cmds = [self.move_command(m, k) for m in self.group_moves if m.group is g for k in range(g.commands_per_move)]
            who = g.agents[0].name if len(g.agents) == 1 else ", ".join(a.name for a in g.agents)
            title = f"moves of {who} (type {g.type.name})" if len(g.agents) == 1 else (
                f"moves of {who} (interchangeable {g.type.name}s, counted per location: one of those at the "
                "source moves)" if g.counted else
                f"moves of {who} (interchangeable {g.type.name}s: the smallest location among equals moves)")
            sections.append(Section(title, tuple(cmds)))
        done_guard = and_(self.running(), self.lower(self.mission.done_condition))
        ids = ", ".join(g.id for g in self.mission.goals if g.kind != RequirementKind.CAP)
        sections.append(Section(f"the mission goals hold ({ids}): the policy may declare the mission done", (
            Command("done", done_guard, (Update(Fraction(1), (("finished", lit(True)),)),)),)))
        if self.domain.agents_may_stop:
            sections.append(Section("the team may stop before completing the mission ('agents may stop')", (
                Command("stop", self.running(), (Update(Fraction(1), (("stopped", lit(True)),)),)),)))
        return sections

    def running(self) -> Expr:
        if self.domain.agents_may_stop:
            return and_(not_(var("finished")), not_(var("stopped")))
        return not_(var("finished"))

    def member_guard(self, g: Group, k: int, code: int) -> Expr:
        """Member k of a group is at `code` and is the first member there (one choice per situation); for a
        counted group, some member is there."""
        if g.counted:
            return ge(var(g.slots[code]), 1)
        here = eq(var(g.slots[k]), code)
        if k == 0:
            return here
        return and_(here, ne(var(g.slots[k - 1]), code))

    def reposition(self, g: Group, k: int, new_code: int, old_code: int | None = None) -> list[tuple[str, Expr]]:
        """Assignments that put member k at new_code and keep the group's variables sorted; for a counted
        group, one member from old_code to new_code."""
        if g.counted:
            if old_code == new_code:
                return []
            return [(g.slots[old_code], add(var(g.slots[old_code]), -1)),
                    (g.slots[new_code], add(var(g.slots[new_code]), 1))]
        if len(g.slots) == 1:
            return [(g.slots[0], lit(new_code))]
        others = [var(s) for i, s in enumerate(g.slots) if i != k]
        c = lit(new_code)
        out = []
        n = len(g.slots)
        for j in range(n):
            if j == 0:
                e = min_(c, others[0])
            elif j == n - 1:
                e = max_(others[-1], c)
            else:
                e = max_(others[j - 1], min_(c, others[j]))
            out.append((g.slots[j], e))
        return out

    def move_command(self, move: GroupMove, k: int) -> Command:
        """Member k of the move's group moves along its route."""
        g, src, dst, damage = move.group, move.route.source, move.route.target, move.attributes.damage
        guard = [self.running(), self.member_guard(g, k, self.code(src))]
        arrival: list[tuple[str, Expr]] = []
        counter = self.counters.get(dst)
        if counter is not None:
            name = counter.variable
            if counter.capped:
                guard.append(lt(var(name), self.bound(self.caps[dst])))
                arrival.append((name, add(var(name), 1)))
            else:
                arrival.append((name, min_(add(var(name), 1), self.bound(counter.high))))
        if dst in self.flag_vars:
            arrival.append((self.flag_vars[dst], lit(True)))
        if len(g.agents) == 1 and (g.agents[0].name, dst) in self.visit_bits:
            arrival.append((self.visit_bits[(g.agents[0].name, dst)], lit(True)))
        ok = self.reposition(g, k, self.code(dst), self.code(src)) + arrival
        updates = [Update(Fraction(1) - damage, tuple(ok))] if damage < 1 else []
        if damage > 0:
            hurt = self.reposition(g, k, self.code(dst, STATUS_DAMAGED), self.code(src)) + arrival
            updates.append(Update(damage, tuple(hurt)))
        return Command(move.action, and_(guard), tuple(updates))

    # --- labels and rewards -------------------------------------------------------------
    def labels(self) -> list[Named]:
        out = [
            Named("done", var("finished"), "the mission is complete"),
            Named("stuck", var("stuck"), "the mission is over and not complete"),
            Named("end", or_(var("finished"), var("stuck")), "the mission is over (done or stuck)"),
        ]
        seen = {"done", "stuck", "end"}
        for r in self.mission.requirements:
            for name, cond in r.labels:
                if name in seen:
                    continue
                seen.add(name)
                out.append(Named(name, self.lower(cond), f"{r.id}: {r.text}"))
        return out

    def rewards(self) -> list[RewardStructure]:
        d = self.domain
        out = []
        for cost in d.costs:
            items = tuple(RewardItem(m.action, TRUE, m.attributes.cost(cost)) for m in self.group_moves
                          if m.attributes.cost(cost) > 0)
            out.append(RewardStructure(cost, items, f"{cost} used per move"))
        risk_items = tuple(RewardItem(m.action, TRUE, m.attributes.risk) for m in self.group_moves
                           if m.attributes.risk > 0)
        out.append(RewardStructure("risk", risk_items, "additive risk per move"))
        goal_items = []
        for m in self.group_moves:
            if m.attributes.reward > 0:
                goal_items.append(RewardItem(m.action, TRUE, m.attributes.reward))
            target = m.route.target
            if target in self.flag_vars:
                goal_items.append(RewardItem(m.action, not_(var(self.flag_vars[target])),
                                             Fraction(len(d.flags_at(target)))))
        out.append(RewardStructure("goal", tuple(goal_items), "route rewards, and one per flag when it is collected"))
        if "flags_collected" in self.mission.state_rewards:
            items = tuple(RewardItem(None, var(v), Fraction(len(d.flags_at(loc)))) for loc, v in self.flag_vars.items())
            out.append(RewardStructure("flags_collected", items, "state reward: the number of flags collected so far"))
        return out

    # --- readability and safety ------------------------------------------------------------
    def header(self) -> list[str]:
        d = self.domain
        out = [f"domain: {d.name} ({d.file})", f"mission: {self.mission.file}", ""]
        out.append("locations: " + ", ".join(f"{loc.index} = {loc.name}" for loc in d.locations))
        if len(self.statuses) > 1:
            out.append("agent codes: location + " + str(self.L) + " * status, status " +
                       ", ".join(f"{i} = {s}" for i, s in enumerate(self.statuses)))
        for g in self.groups:
            if g.counted:
                out.append(f"agents {', '.join(a.name for a in g.agents)} (type {g.type.name}) are interchangeable: "
                           f"variables {g.name}_at_<location> count how many are at each location, and actions "
                           f"{g.name}_<from>_<to> move one of them")
            elif len(g.agents) > 1:
                out.append(f"agents {', '.join(a.name for a in g.agents)} (type {g.type.name}) are interchangeable: "
                           f"variables {', '.join(g.slots)} hold their locations in increasing order, and "
                           f"actions {g.name}_<from>_<to> move one of them")
        out.append("actions <agent>_<from>_<to> move one agent along a route; 'done' ends the mission"
                   + ("; 'stop' ends it unfinished" if self.domain.agents_may_stop else "")
                   + "; 'end' loops once it is over")
        return out

    def check_names(self, ir: ModelIR) -> None:
        """Generated identifiers must not clash with each other (JANI puts labels, variables and rewards
        in one namespace)."""
        seen: dict[str, str] = {}
        diags = []
        # formulas are inlined in JANI, so they only share PRISM's namespace of variables and constants
        entries = [(v.name, "variable") for v in ir.variables] + [(c.name, "constant") for c in ir.constants] + [
            (f.name, "formula") for f in ir.formulas]
        entries += [(l.name, "label") for l in ir.labels] + [(r.name, "reward structure") for r in ir.rewards]
        formula_names = {f.name for f in ir.formulas}
        for name, what in entries:
            if name in seen and not (name in formula_names and what == "label"):
                span = self.domain.spans.get(name) or self.mission.spans.get(name)
                diags.append(Diagnostic(
                    f"the name '{name}' is needed for a {what} of the generated model but is already a {seen[name]}",
                    span, hint="rename the declaration", code="E0701"))
            seen[name] = what
        if diags:
            raise AmarlcError(self.mission.lines.quote(diags))


def mission_conditions(mission: Mission) -> list[Cond]:
    """The done condition and every requirement's labelled condition: what a model must be able to tell."""
    conds = [mission.done_condition]
    for r in mission.requirements:
        conds.extend(c for _, c in r.labels)
    return conds


def mission_visit_needs(mission: Mission) -> dict[str, int]:
    """location -> the largest visit count any condition asks for, no more than its cap."""
    needs: dict[str, int] = {}
    for c in mission_conditions(mission):
        for loc, n in visit_needs(c).items():
            needs[loc] = max(needs.get(loc, 0), n)
    for loc, cap in mission.caps.items():  # a cap already bounds what can be counted
        if loc in needs:
            needs[loc] = min(needs[loc], cap)
    return needs


def mission_visit_pairs(mission: Mission) -> list[tuple[str, str]]:
    """(agent, location) pairs some condition asks about ("r1 has entered B"), in a fixed order."""
    index = {loc.name: loc.index for loc in mission.domain.locations}
    return sorted({(c.agent, c.location) for cond in mission_conditions(mission) for c in walk(cond)
                   if isinstance(c, AgentVisited)}, key=lambda p: (p[0], index[p[1]]))


def _check_caps_against_goals(mission: Mission) -> None:
    """A goal that needs more visits of a location than a cap allows can never be met."""
    needs = visit_needs(mission.done_condition)
    caps = mission.caps
    diags = []
    for loc, n in needs.items():
        cap = caps.get(loc)
        if cap is not None and cap < n:
            goal = next(g for g in mission.goals if g.kind != RequirementKind.CAP and loc in visit_needs(g.condition))
            capper = next(g for g in mission.goals if g.kind == RequirementKind.CAP and loc in dict(g.caps))
            diags.append(Diagnostic(
                f"goal {goal.id} needs '{loc}' visited {n} times but {capper.id} allows at most {cap}",
                goal.span, hint=f"raise the cap in {capper.id} or lower the count in {goal.id}", code="E0405"))
    if diags:
        raise AmarlcError(mission.lines.quote(diags))


def _parallel_pairs(routes) -> set[tuple[str, str]]:
    count: dict[tuple[str, str], int] = {}
    for r in routes:
        count[(r.source, r.target)] = count.get((r.source, r.target), 0) + 1
    return {k for k, n in count.items() if n > 1}
