"""The mission as the search engine sees it (for a mission with damage: its deterministic relaxation, damage
ignored, which the stochastic engine's heuristics read): its canonical graph as arrays (space.Space), conditions as
programs, and what each index means.

Why the canonical graph is exact for what the engine answers: in a deterministic domain a move
changes only its agent's location, adds a visit to its target and collects its flags; visit
counters only grow, so a cap that lets a set of moves through in one order lets it through in any
order. Any run can therefore be reordered so that agent 0 moves first, then agent 1, ..., with the
same final state and the same costs: the canonical graph reaches exactly the mission's states (a
frozen agent keeps the class of its location, all a condition can see of it), at exactly the same
least costs. What it does not keep is the order of the agents' moves, so it answers reachability
(`F`, `F<=k`), least expected costs until a state (`R min [F ...]`) and invariants (`G`), not
properties of the order of events.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from amarlc.diagnostics import UnsupportedError
from amarlc.encode.compact import compact_counters
from amarlc.encode.layout import EncodedModel, mission_conditions, mission_visit_needs, mission_visit_pairs
from amarlc.front.domain import Attributes
from amarlc.front.mission import Mission
from amarlc.ir.cond import (
    AgentCount,
    AgentVisited,
    And,
    Cond,
    FlagsCollected,
    MissionDone,
    ModelLabel,
    Not,
    Or,
    Truth,
    Visited,
    walk,
)
from amarlc.ir.cond_program import (
    AT_BIT,
    AT_COUNT_AT,
    AT_DONE,
    AT_VISITED,
    COMPARISONS,
    FALSE_ROW,
    FLAG_WORD,
    OP_AND,
    OP_NOT,
    OP_OR,
    TRUE_ROW,
    CondProgram,
    ProgramBuilder,
    Row,
    bitmask,
    flags_program,
)
from amarlc.ir.formula import And as FAnd
from amarlc.ir.formula import Atom, Const, Formula, Implies
from amarlc.ir.formula import Not as FNot
from amarlc.ir.formula import Or as FOr
from amarlc.search.space import Space

MAX_AGENTS = 64  # agents and location classes are bit masks of one uint64
KEY_BITS = 63  # a state key; the all-ones word marks an empty hash slot


@dataclass(frozen=True)
class MoveInfo:
    """Move index -> one agent taking one route, and the model's action for it."""

    agent: int
    source: str
    target: str
    route: str
    attributes: Attributes
    action: str


def conjunctive_needs(c: Cond) -> dict[str, int]:
    """Visits per location that every state satisfying c has (an Or keeps the least of its branches)."""
    if isinstance(c, Visited):
        return {c.location: c.at_least}
    if isinstance(c, And):
        out: dict[str, int] = {}
        for a in c.args:
            for loc, n in conjunctive_needs(a).items():
                out[loc] = max(out.get(loc, 0), n)
        return out
    if isinstance(c, Or):
        parts = [conjunctive_needs(a) for a in c.args]
        common = set.intersection(*(set(p) for p in parts)) if parts else set()
        return {loc: min(p[loc] for p in parts) for loc in common}
    return {}


@dataclass(frozen=True, eq=False)
class Program:
    """A condition compiled for the kernel (a program of `amarlc.ir.cond_program` over the search's state),
    with the visits per counter that every state satisfying it has (the kernel rejects most states on
    those before running the program)."""

    ops: np.ndarray
    atoms: np.ndarray
    need: np.ndarray

    @staticmethod
    def of(program: CondProgram, need: np.ndarray) -> Program:
        return Program(program.ops, program.atoms, need)

    @property
    def program(self) -> CondProgram:
        return CondProgram(self.ops, self.atoms)


@dataclass(frozen=True)
class Problem:
    """The canonical graph of one mission and one encoding's action names."""

    mission: Mission
    space: Space
    start_key: int
    agents: tuple[str, ...]
    locations: tuple[str, ...]
    moves: tuple[MoveInfo, ...]
    counters: tuple[str, ...]  # counter index -> its location
    counter_high: tuple[int, ...]
    flags: tuple[str, ...]  # flag variable index -> its location
    bits: tuple[tuple[str, str], ...]  # visit bit index -> (agent, location)
    classes: tuple[frozenset[str], ...]  # the location sets conditions ask about (a class is a membership mask)
    key_bits: int
    done: Program  # the mission's done condition
    labels: dict[str, Program]  # requirement label -> its condition (labels the engine can evaluate)
    conditions: dict[str, Cond]  # requirement label -> its condition, "done" -> the done condition
    encoded: EncodedModel | None = None  # the generated model (the stochastic engine searches it)

    @property
    def damage(self) -> bool:
        """Routes can damage an agent: the canonical graph is only the mission's deterministic relaxation, and
        requirements are answered by the stochastic engine (amarlc.search.stochastic) on the model itself."""
        return self.mission.domain.has_damage

    def target(self, f: Formula) -> Program:
        """A state formula over the model's labels as a program; UnsupportedError for labels the engine does not
        evaluate ("stuck", "end", a user's expression)."""
        b = ProgramBuilder()
        self._target(f, b)
        return Program.of(b.program(), self.needs_vector(self.target_condition(f)))

    def needs_vector(self, c: Cond) -> np.ndarray:
        """Per counter, the visits every state satisfying c has."""
        needs = conjunctive_needs(c)
        return np.array([min(needs.get(loc, 0), high + 1) for loc, high in zip(self.counters, self.counter_high)],
                        np.int64)

    def _target(self, f: Formula, b: ProgramBuilder) -> None:
        if isinstance(f, Const):
            b.atom(TRUE_ROW if f.value else FALSE_ROW)
        elif isinstance(f, Atom):
            if f.label == "done":
                b.atom((AT_DONE, 0, 0, 0, 0))
            elif f.label in self.labels:
                b.splice(self.labels[f.label].program)
            else:
                raise UnsupportedError(f'the label "{f.label}"')
        elif isinstance(f, FNot):
            self._target(f.arg, b)
            b.op(OP_NOT, 1)
        elif isinstance(f, (FAnd, FOr)):
            for a in f.args:
                self._target(a, b)
            b.op(OP_AND if isinstance(f, FAnd) else OP_OR, len(f.args))
        elif isinstance(f, Implies):
            self._target(f.left, b)
            b.op(OP_NOT, 1)
            self._target(f.right, b)
            b.op(OP_OR, 2)
        else:
            raise UnsupportedError(f"the state formula {type(f).__name__}")

    def target_condition(self, f: Formula) -> Cond:
        """The same formula as a condition on the mission state (for the heuristic's visit needs)."""
        if isinstance(f, Const):
            return Truth(f.value)
        if isinstance(f, Atom):
            return self.conditions.get(f.label, Truth(True))
        if isinstance(f, FNot):
            return Not(self.target_condition(f.arg))
        if isinstance(f, FAnd):
            return And(tuple(self.target_condition(a) for a in f.args))
        if isinstance(f, FOr):
            return Or(tuple(self.target_condition(a) for a in f.args))
        if isinstance(f, Implies):
            return Or((Not(self.target_condition(f.left)), self.target_condition(f.right)))
        return Truth(True)

    @property
    def cost_names(self) -> tuple[str, ...]:
        return self.mission.domain.costs

    def quantity(self, move: MoveInfo, name: str) -> Fraction:
        """A move's reward in the structure `name` ("risk", "goal" without its flags, or a cost)."""
        a = move.attributes
        if name == "risk":
            return a.risk
        if name == "goal":
            return a.reward
        return a.cost(name)

    def flags_at(self, location: str) -> int:
        return len(self.mission.domain.flags_at(location))


def applicable(mission: Mission) -> str | None:
    """Why the search engine cannot take this mission at all (None: it can)."""
    d = mission.domain
    if d is None:
        return "the mission uses its own model"
    if len(d.agents) > MAX_AGENTS:
        return f"more than {MAX_AGENTS} agents"
    return None


class Layout:
    """How the search's state holds what conditions ask about (`Space`'s docstring): the leaves of a condition
    as atoms of `amarlc.ir.cond_program` over it, constant-folded as the encodings lower them. `flags`: the
    domain's flags in its order; `counters`: each counted location's counter (`highs`: the most it counts);
    `bits`: each (agent, location) visit bit; `class_of`: each location's class."""

    def __init__(self, flags: list[str], agents: list[str], counters: dict[str, int], highs: list[int],
                 bits: dict[tuple[str, str], int], class_of: dict[str, int]):
        self.flags = flags
        self.agents = {a: i for i, a in enumerate(agents)}
        self.counters = counters
        self.highs = highs
        self.bits = bits
        self.class_of = class_of

    def compile(self, c: Cond) -> CondProgram:
        b = ProgramBuilder()
        b.cond(c, self.leaf)
        return b.program()

    def leaf(self, c: Cond) -> Row | Cond | CondProgram:
        if isinstance(c, MissionDone) or (isinstance(c, ModelLabel) and c.label == "done"):
            return (AT_DONE, 0, 0, 0, 0)
        if isinstance(c, Visited):
            k = self.counters.get(c.location)
            if k is None or c.at_least > self.highs[k]:
                # as the encodings lower it: more visits than the counter holds can never be seen
                return Truth(c.at_least <= 0)
            return (AT_VISITED, k, 0, 0, c.at_least)
        if isinstance(c, AgentVisited):
            return (AT_BIT, self.bits[(c.agent, c.location)], 0, 0, 0)
        if isinstance(c, FlagsCollected):
            return flags_program([i for i, f in enumerate(self.flags) if f in c.flags], c.at_least)
        if isinstance(c, AgentCount):
            if c.what == "damaged":  # deterministic: nobody is ever damaged
                return Truth({">=": 0 >= c.n, "<=": 0 <= c.n, "=": c.n == 0}[c.op])
            if c.what != "at":
                raise UnsupportedError(f"the condition '{c.what}'")
            wanted = frozenset(c.locations)
            classes = bitmask(k for loc, k in self.class_of.items() if loc in wanted)
            return (AT_COUNT_AT, bitmask(self.agents[a] for a in c.agents), classes, COMPARISONS[c.op], c.n)
        raise UnsupportedError(f"conditions like {type(c).__name__} (the mission being over, or a model's own "
                               "expression)")


def bits_for(n: int) -> int:
    """Bits for values 0..n."""
    return max(1, int(n).bit_length())


def build_problem(mission: Mission, encoded: EncodedModel) -> Problem:
    """The canonical graph; raises UnsupportedError when the mission is out of the engine's reach."""
    why = applicable(mission)
    if why is not None:
        raise UnsupportedError(why)
    d = mission.domain
    locations = d.location_names
    L = len(locations)
    loc_index = {name: i for i, name in enumerate(locations)}
    agents = [a.name for a in d.agents]
    A = len(agents)
    sets, classes, class_of = location_classes(mission_conditions(mission), locations)
    counters = compact_counters(mission, mission_visit_needs(mission))
    counter_locs = list(counters)
    counter_index = {loc: i for i, loc in enumerate(counter_locs)}
    highs = [counters[loc].high for loc in counter_locs]
    flag_locs = list(d.flag_locations)
    pairs = mission_visit_pairs(mission)
    bit_index = {p: i for i, p in enumerate(pairs)}

    def needs_vector(c: Cond) -> np.ndarray:
        needs = conjunctive_needs(c)
        return np.array([min(needs.get(loc, 0), h + 1) for loc, h in zip(counter_locs, highs)], np.int64)

    layout = Layout([f.name for f in d.flags], agents, counter_index, highs, bit_index, class_of)
    done = Program.of(layout.compile(mission.done_condition), needs_vector(mission.done_condition))
    programs = {}
    for r in mission.requirements:
        for name, cond in r.labels:
            try:
                programs[name] = Program.of(layout.compile(cond), needs_vector(cond))
            except UnsupportedError:
                continue  # a label the engine cannot evaluate: requirements using it go to Storm
    moves, ptr, move_dst = _moves(mission, encoded, loc_index)

    # the state layout
    widths = [bits_for(A), bits_for(L - 1)] + [bits_for(classes - 1)] * A
    widths += [bits_for(h) for h in highs] + [1] * len(flag_locs) + [1] * len(pairs) + [1]
    total = sum(widths)
    if total > KEY_BITS:
        raise UnsupportedError(f"a state needs {total} bits (more than {KEY_BITS}): too many agents, counted locations "
                          "or flags for one search key")
    shifts = np.cumsum([0] + widths[:-1]).astype(np.uint64)
    masks = np.array([(1 << w) - 1 for w in widths], np.uint64)
    off_cls = 2
    off_cnt = off_cls + A
    off_flag = off_cnt + len(highs)
    off_bit = off_flag + len(flag_locs)
    off_fin = off_bit + len(pairs)
    bit_of = np.full(A * L, -1, np.int64)
    for (agent, loc), i in bit_index.items():
        bit_of[agents.index(agent) * L + loc_index[loc]] = i
    space = Space(
        n_agents=A, n_locs=L,
        starts=np.array([loc_index[a.start] for a in d.agents], np.int64),
        loc_class=np.array([class_of[loc] for loc in locations], np.int64),
        move_ptr=ptr, move_dst=move_dst,
        counter_of=np.array([counter_index.get(loc, -1) for loc in locations], np.int64),
        counter_high=np.array(highs, np.int64),
        counter_capped=np.array([1 if counters[loc].capped else 0 for loc in counter_locs], np.int64),
        flag_of=np.array([flag_locs.index(loc) if loc in flag_locs else -1 for loc in locations], np.int64),
        flag_count=np.array([len(d.flags_at(loc)) for loc in flag_locs], np.int64),
        bit_of=bit_of,
        off_cls=off_cls, off_cnt=off_cnt, off_flag=off_flag, off_bit=off_bit, off_fin=off_fin,
        shifts=shifts, masks=masks, flag_bits=flag_bits(d, flag_locs),
        done_ops=done.ops, done_atoms=done.atoms, done_need=done.need,
    )
    start = [0] * len(widths)
    start[1] = loc_index[d.agents[0].start]
    key = sum(v << int(s) for v, s in zip(start, shifts))
    conds = {name: cond for r in mission.requirements for name, cond in r.labels}
    conds["done"] = And((MissionDone(), mission.done_condition))
    return Problem(mission, space, key, tuple(agents), tuple(locations), tuple(moves), tuple(counter_locs),
                   tuple(highs), tuple(flag_locs), tuple(pairs), tuple(sets), total, done, programs, conds, encoded)


def location_classes(conditions, locations) -> tuple[list[frozenset[str]], int, dict[str, int]]:
    """The location sets the conditions count agents in, how many classes of location they tell apart (which
    of the sets a location is in), and each location's class."""
    sets: list[frozenset[str]] = []
    for cond in conditions:
        for c in walk(cond):
            if isinstance(c, AgentCount) and c.what == "at" and frozenset(c.locations) not in sets:
                sets.append(frozenset(c.locations))
    signature = {loc: tuple(loc in s for s in sets) for loc in locations}
    distinct = list(dict.fromkeys(signature[loc] for loc in locations))
    if len(distinct) > MAX_AGENTS:
        raise UnsupportedError(f"the requirements tell more than {MAX_AGENTS} kinds of location apart")
    return sets, len(distinct), {loc: distinct.index(signature[loc]) for loc in locations}


def _moves(mission: Mission, encoded: EncodedModel, loc_index: dict[str, int]
           ) -> tuple[list[MoveInfo], np.ndarray, np.ndarray]:
    """Every agent's moves, grouped by (agent, source): the moves, where each group starts, their targets."""
    d = mission.domain
    L = len(loc_index)
    action_of = {(agent, m.route): action for action, m in encoded.moves.items() for agent in m.agents}
    per: dict[tuple[int, int], list[MoveInfo]] = {}
    for ai, agent in enumerate(d.agents):
        t = d.type_of(agent)
        for r in d.usable_routes(t):
            info = MoveInfo(ai, r.source, r.target, r.key, d.attributes_for(r, t), action_of[(agent.name, r.key)])
            per.setdefault((ai, loc_index[r.source]), []).append(info)
    moves: list[MoveInfo] = []
    ptr = np.zeros(len(d.agents) * L + 1, np.int64)
    for ai in range(len(d.agents)):
        for u in range(L):
            moves.extend(per.get((ai, u), []))
            ptr[ai * L + u + 1] = len(moves)
    return moves, ptr, np.array([loc_index[m.target] for m in moves], np.int64)


def flag_bits(domain, flag_locs: list[str]) -> np.ndarray:
    """Per flag variable (a location with flags: entering it collects them all), its flags as the bitmasks of
    AT_FLAGS atoms, one column per word of FLAG_WORD flags (the domain's order)."""
    words = max(1, -(-len(domain.flags) // FLAG_WORD))
    out = np.zeros((len(flag_locs), words), np.int64)
    var = {loc: k for k, loc in enumerate(flag_locs)}
    for i, f in enumerate(domain.flags):
        out[var[f.location], i // FLAG_WORD] |= 1 << (i % FLAG_WORD)
    return out


__all__ = ["Layout", "MoveInfo", "Problem", "Program", "UnsupportedError", "applicable", "bits_for", "build_problem",
           "conjunctive_needs", "flag_bits", "location_classes"]
