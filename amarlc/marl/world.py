"""The learners' world: one table of low-level nodes per agent, built from the mission's domain.

Both kinds of world become the same arrays, so one compiled loop runs them all:

- **graph world** (patrol maps, any domain without a grid): every location is a node; a route
  whose (base) battery cost is c becomes c - 1 waypoints, so crossing it takes c low-level
  steps, as in the thesis's graph-based patrolling simulator. At a location the actions are
  0 = stay and 1.. = the routes leaving it (in the mask table's order); on a waypoint the only
  action is 0 = continue.
- **grid world** (domains whose routes come from an ASCII map): every floor cell is a node and
  a door cell is one node per move through its passage: entering a passage commits the move, as
  `amarlc.masks.GridMonitor` has it (the refinement rule, docs/masks.md), so a door node is that
  move under way (its location is the move's target) and leads only on into the target room.
  Actions: stay, up, down, left, right; walking into a wall changes nothing.

Per (agent, node, action) the tables say: the successor node (-1: not possible here), the
battery used, the abstract move it commits (the masks advance; damage is drawn; its risk and
costs are incurred), the abstract move it completes (a visit, flags and the visit reward are
counted; damage shows), and which abstract moves the mask must allow for it to be taken (any one
of them: the gates). An action with several gates (a step into a passage that joins three rooms
or more) commits the first its mask allows, the g-th gate, and leads to the successor node + g
(the door nodes of one cell and source room are consecutive, in gate order). Abstract moves are
the mask table's action indices, so a mask file applies as it is.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Mapping, Sequence

import numpy as np

from amarlc.diagnostics import UserError
from amarlc.ir.cond import AgentCount, Cond, FlagsCollected, Visited, visit_needs
from amarlc.ir.cond_program import (
    AT_COUNT_AT,
    AT_COUNT_DAMAGED,
    AT_FLAGS,
    AT_VISITED,
    COMPARISONS,
    OP_AND,
    OP_ATOM,
    CondProgram,
    Row,
    bitmask,
    compile_cond,
    flags_program,
)
from amarlc.marl.interface import MASK_MODES, MASK_NONE, MASK_STRICT, NO_MASKS
from amarlc.masks.ground import DELTAS, GRID_ACTIONS
from amarlc.masks.modes import MaskMode, no_budgets
from amarlc.masks.table import MaskTable
from amarlc.masks.trail import one_trail


class WorldError(UserError):
    """The mission cannot be turned into a learners' world (said in words a user can act on)."""

    code = "E0802"


class NoMasksError(UserError):
    """The mask table has no masks for the mode asked for (the code of every "no masks", docs/errors.md)."""

    code = "E0805"


@dataclass(frozen=True)
class CheckedBound:
    """An upper bound the loop checks in every episode: one of a mask table's verified bounds, or one of the
    mission's own (a run without masks); the value as the mask file states it."""

    requirement: str
    quantity: str  # a cost name, "risk", or "visits"
    op: str  # "<=" | "<"
    value: float
    location: str | None = None  # for visit caps

    @classmethod
    def of(cls, entry: Mapping) -> "CheckedBound":
        """A mask file's `bounds` entry."""
        return cls(entry["requirement"], entry["quantity"], entry["op"], float(entry["value"]), entry.get("location"))

    @property
    def name(self) -> str:
        where = " at " + self.location if self.location else ""
        return f"{self.requirement}: {self.quantity}{where} {self.op} {self.value:g}"


@dataclass(frozen=True)
class World:
    """All arrays the training loop reads (saved as world.npz beside a run, so `evaluate` needs nothing else).
    Frozen: masks are put on a world by `attach_masks`, which returns another."""

    kind: str  # "graph" | "grid"
    agents: list[str]
    locations: list[str]
    quantities: list[str]  # costs..., "risk" (the mask table's order)
    action_names: list[list[str]]  # per agent: the abstract moves (table order; 0 = stay)
    node_names: list[list[str]]  # per agent: readable node names
    start: np.ndarray  # (n,) node
    node_count: np.ndarray  # (n,)
    node_loc: np.ndarray  # (n, N) location of each node (a waypoint: its route's source; a door: its move's target)
    node_flags: np.ndarray  # (n, N) int64 bitmask of flags collected on entering the node
    succ: np.ndarray  # (n, N, K) next node (+ g for the g-th gate), -1 where the action is not possible
    battery: np.ndarray  # (n, N, K) battery used by the step
    commit: np.ndarray  # (n, N, K) abstract move committed (0: none; several gates: the first allowed)
    arrive: np.ndarray  # (n, N, K) abstract move completed (0: none)
    gate: np.ndarray  # (n, N, K, G) abstract moves of which the mask must allow one (-1 padding)
    route_source: np.ndarray  # (n, A) source location of each abstract move (-1: stay)
    route_target: np.ndarray  # (n, A) target location of each abstract move
    route_quantity: np.ndarray  # (n, A, Q) costs and risk of each abstract move
    route_damage: np.ndarray  # (n, A) probability of arriving damaged
    need: np.ndarray  # (L,) visits the mission asks for per location (0: none)
    flag_names: list[str]
    cond_ops: np.ndarray  # (P, 2) postfix program: (op, argument)
    atoms: np.ndarray  # (T, 5) int64: kind, a, b, cmp, n
    bound_quantity: np.ndarray  # (B,) quantity index, -1 for a visit cap
    bound_location: np.ndarray  # (B,) location for visit caps, else -1
    bound_value: np.ndarray  # (B,) float
    bound_strict: np.ndarray  # (B,) 1 for "<"
    bound_names: list[str]
    risk_bound: float  # the tightest bound on risk (inf when none)
    must_move: int  # the domain's "agents must move": no staying where a move is allowed
    # masks (mode "none": everything allowed)
    mask_mode: int = MASK_NONE
    comp_of: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    col_of: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    comp_initial: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int32))
    comp_states: np.ndarray = field(default_factory=lambda: np.ones(1, np.int64))
    allowed: np.ndarray = field(default_factory=lambda: np.ones((1, 1, 1, 1), np.int8))
    nxt: np.ndarray = field(default_factory=lambda: np.zeros((1, 1, 1, 1, 2), np.int32))
    budget: np.ndarray = field(default_factory=lambda: np.zeros((1, 1), np.int32))
    live: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int64))  # any-order: the check applies

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    @property
    def n_actions(self) -> int:
        return int(self.succ.shape[2])

    # -- saving ----------------------------------------------------------------------------------
    _LISTS = ("agents", "locations", "quantities", "flag_names", "bound_names")

    def arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("action_names", "node_names"):
                width = max(len(x) for x in v)
                out[f.name] = np.array([list(x) + [""] * (width - len(x)) for x in v], dtype=str)
                out[f.name + "_count"] = np.array([len(x) for x in v], dtype=np.int64)
            elif f.name in self._LISTS:
                out[f.name] = np.array(v, dtype=str)
            else:
                out[f.name] = np.asarray(v)
        return out

    @classmethod
    def from_arrays(cls, a) -> "World":
        kw = {}
        for f in fields(cls):
            v = a[f.name]
            if f.name in ("action_names", "node_names"):
                counts = a[f.name + "_count"]
                kw[f.name] = [[str(x) for x in row[:c]] for row, c in zip(v, counts)]
            elif f.name in cls._LISTS:
                kw[f.name] = [str(x) for x in v]
            elif f.name == "kind":
                kw[f.name] = str(v)
            elif f.name in ("risk_bound",):
                kw[f.name] = float(v)
            elif f.name in ("mask_mode", "must_move"):
                kw[f.name] = int(v)
            else:
                kw[f.name] = np.array(v)
        return cls(**kw)


# --- building ------------------------------------------------------------------------------------


def build_world(mission, table: MaskTable | None, mask_mode: str, bounds: Sequence[CheckedBound]) -> World:
    """The learners' world of a mission; `table` gives the masks (and must match the domain), `mask_mode` how
    they apply (a MaskMode, or "none"), `bounds` what every episode is checked against."""
    domain = mission.domain
    if domain is None:
        raise WorldError("the mission uses an existing model, not a domain: the runner needs a domain to build "
                         "the learners' world")
    actions = domain.actions()
    agents = [a.name for a in domain.agents]
    locations = list(domain.location_names)
    loc = {n: i for i, n in enumerate(locations)}
    quantities = list(table.quantities) if table is not None else sorted([*domain.costs, "risk"])
    if table is not None:
        _check_table(table, agents, locations, actions)
    n = len(agents)
    flag_names = [f.name for f in domain.flags]
    if len(flag_names) > 62 or len(locations) > 62 or n > 62:
        raise WorldError("the runner handles at most 62 flags, locations and agents")
    if domain.grid is not None:
        kind, nodes = "grid", _grid_nodes(domain, actions, agents, loc, flag_names)
    else:
        kind, nodes = "graph", _graph_nodes(domain, actions, agents, loc, flag_names)
    done = mission.done_condition
    needs = visit_needs(done)
    need = np.array([needs.get(x, 0) for x in locations], np.int64)
    ops, atoms = completion_program(done, agents, loc, flag_names)
    risk_bounds = [b.value for b in bounds if b.quantity == "risk"]
    w = World(kind=kind, agents=agents, locations=locations, quantities=quantities,
              action_names=[[a.name for a in actions[x]] for x in agents], **_routes(actions, agents, loc, quantities),
              need=need, flag_names=flag_names, cond_ops=ops, atoms=atoms, **_bounds(bounds, loc, quantities),
              risk_bound=min(risk_bounds) if risk_bounds else math.inf, must_move=0 if domain.agents_may_stop else 1,
              live=np.zeros(n, np.int64), **nodes)
    if mask_mode != NO_MASKS:
        w = attach_masks(w, table, mask_mode)
    return w


def _check_table(table: MaskTable, agents: list[str], locations: list[str], actions) -> None:
    """A WorldError unless the mask table is for this domain (its agents, locations and every agent's moves)."""
    if table.agents != agents or table.locations != locations:
        raise WorldError("the mask file is for another domain (its agents or locations differ from the mission's)")
    for name in agents:
        mine = [a.name for a in actions[name]]
        if table.actions[name] != mine:
            raise WorldError(f"the mask file's moves for {name} differ from the mission's domain "
                             "(was the domain changed after the masks were written?)")


def _routes(actions, agents: list[str], loc: dict[str, int], quantities: list[str]) -> dict[str, np.ndarray]:
    """Per agent and abstract move: its source and target locations, costs and risk, damage probability."""
    A = max(len(v) for v in actions.values())
    n = len(agents)
    route_source = np.full((n, A), -1, np.int64)
    route_target = np.full((n, A), -1, np.int64)
    route_quantity = np.zeros((n, A, len(quantities)))
    route_damage = np.zeros((n, A))
    for i, name in enumerate(agents):
        for j, act in enumerate(actions[name]):
            if act.route is None:
                continue
            route_source[i, j] = loc[act.source]
            route_target[i, j] = loc[act.target]
            route_damage[i, j] = float(act.damage)
            for q, qn in enumerate(quantities):
                route_quantity[i, j, q] = float(act.quantity(qn))
    return {"route_source": route_source, "route_target": route_target, "route_quantity": route_quantity,
            "route_damage": route_damage}


def _bounds(bounds: Sequence[CheckedBound], loc: dict[str, int], quantities: list[str]) -> dict:
    """The bounds as the loop reads them (those on a quantity the world does not count are left out)."""
    bq, bl, bv, bs, bn = [], [], [], [], []
    for b in bounds:
        if b.quantity == "visits":
            bq.append(-1)
            bl.append(loc[b.location])
        elif b.quantity in quantities:
            bq.append(quantities.index(b.quantity))
            bl.append(-1)
        else:
            continue
        bv.append(b.value)
        bs.append(1 if b.op == "<" else 0)
        bn.append(b.name)
    return {"bound_quantity": np.array(bq, np.int64), "bound_location": np.array(bl, np.int64),
            "bound_value": np.array(bv, float), "bound_strict": np.array(bs, np.int64), "bound_names": bn}


class _Nodes:
    """Per-agent node tables while they are built."""

    def __init__(self, K: int, G: int):
        self.K, self.G = K, G
        self.names: list[str] = []
        self.loc: list[int] = []
        self.flags: list[int] = []
        self.succ: list[list[int]] = []
        self.battery: list[list[float]] = []
        self.commit: list[list[int]] = []
        self.arrive: list[list[int]] = []
        self.gate: list[list[list[int]]] = []

    def add(self, name: str, location: int, flags: int = 0) -> int:
        self.names.append(name)
        self.loc.append(location)
        self.flags.append(flags)
        self.succ.append([-1] * self.K)
        self.battery.append([0.0] * self.K)
        self.commit.append([0] * self.K)
        self.arrive.append([0] * self.K)
        self.gate.append([[-1] * self.G for _ in range(self.K)])
        return len(self.names) - 1

    def set(self, node, k, succ, battery=0.0, commit=0, arrive=0, gate=()):
        self.succ[node][k] = succ
        self.battery[node][k] = battery
        self.commit[node][k] = commit
        self.arrive[node][k] = arrive
        for g, j in enumerate(gate):
            self.gate[node][k][g] = j


def _stack(per_agent: list[_Nodes], starts: list[int]) -> dict:
    N = max(len(p.names) for p in per_agent)
    K, G = per_agent[0].K, max(p.G for p in per_agent)

    def grab(attr, fill, dtype, shape_tail):
        out = np.full((len(per_agent), N, *shape_tail), fill, dtype=dtype)
        for i, p in enumerate(per_agent):
            v = np.array(getattr(p, attr), dtype=dtype)
            if v.size:
                out[i, : len(p.names)] = v.reshape(len(p.names), *shape_tail)
        return out

    return {
        "node_names": [p.names for p in per_agent],
        "start": np.array(starts, np.int64),
        "node_count": np.array([len(p.names) for p in per_agent], np.int64),
        "node_loc": grab("loc", -1, np.int64, ()),
        "node_flags": grab("flags", 0, np.int64, ()),
        "succ": grab("succ", -1, np.int64, (K,)),
        "battery": grab("battery", 0.0, np.float64, (K,)),
        "commit": grab("commit", 0, np.int64, (K,)),
        "arrive": grab("arrive", 0, np.int64, (K,)),
        "gate": grab("gate", -1, np.int64, (K, G)),
    }


def _flag_bits(domain, flag_names, location: str) -> int:
    bits = 0
    for f in domain.flags_at(location):
        bits |= 1 << flag_names.index(f.name)
    return bits


def battery_cost(domain) -> str | None:
    """The cost that drains batteries: the one named "battery", else the domain's first cost."""
    if "battery" in domain.costs:
        return "battery"
    return domain.costs[0] if domain.costs else None


def _graph_nodes(domain, actions, agents, loc, flag_names) -> dict:
    """Locations and waypoints: a route of base battery cost c takes max(1, ceil(c)) steps."""
    first_cost = battery_cost(domain)
    out_routes = {name: {x: [j for j, a in enumerate(actions[name]) if a.source == x] for x in loc} for name in agents}
    K = 1 + max(len(v) for per in out_routes.values() for v in per.values())
    per_agent, starts = [], []
    for name in agents:
        nodes = _Nodes(K, 1)
        for x in loc:  # location nodes first: node index = location index
            nodes.add(x, loc[x], _flag_bits(domain, flag_names, x))
        for x, i in loc.items():
            nodes.set(i, 0, i)  # stay
            for k, j in enumerate(out_routes[name][x], start=1):
                act = actions[name][j]
                base = float(act.route.attributes.cost(first_cost)) if first_cost else 1.0
                steps = max(1, math.ceil(base - 1e-9))
                battery = float(act.costs.get(first_cost, 0)) / steps if first_cost else 0.0
                target = loc[act.target]
                # a chain of waypoints; the last step arrives
                prev, prev_k = i, k
                for s in range(1, steps):
                    w = nodes.add(f"{act.name}~{s}", i)
                    if prev == i:
                        nodes.set(prev, prev_k, w, battery, commit=j, gate=(j,))
                    else:
                        nodes.set(prev, prev_k, w, battery)
                    prev, prev_k = w, 0
                if prev == i:
                    nodes.set(i, k, target, battery, commit=j, arrive=j, gate=(j,))
                else:
                    nodes.set(prev, 0, target, battery, arrive=j)
        per_agent.append(nodes)
        starts.append(loc[domain.agents[agents.index(name)].start])
    return _stack(per_agent, starts)


def _grid_nodes(domain, actions, agents, loc, flag_names) -> dict:
    """Floor cells, and door cells once per move through their passage (entering a passage commits its move:
    docs/masks.md, "Ground level")."""
    grid = domain.grid
    passage_of = {cell: k for k, p in enumerate(grid.passages) for cell in p.cells}
    flag_of = {cell: flag_names.index(name) for name, cell in grid.flags if name in flag_names}
    per_step = {k: float(v) for k, v in grid.per_step.items()}
    first_cost = battery_cost(domain)
    K = len(GRID_ACTIONS)
    G = max([len(p.rooms) for p in grid.passages] + [1])
    per_agent, starts = [], []
    for number, agent in enumerate(domain.agents, start=1):
        name = agent.name
        atype = domain.type_of(agent)
        step_battery = per_step.get(first_cost, 0.0) * float(atype.factors.get(first_cost, 1)) if first_cost else 0.0
        through: dict[tuple[int, int], list[int]] = {}  # (from room, passage) -> its moves, in the table's order
        for j, act in enumerate(actions[name]):
            if act.route is not None:
                p = domain.passage_of(act.route)
                if p is not None:
                    through.setdefault((loc[act.source], p), []).append(j)
        nodes = _Nodes(K, G)
        index: dict[tuple, int] = {}  # (cell, None): a floor cell; (cell, move): a door cell, that move committed
        for cell in sorted(grid.room_of):
            if domain.may_enter(atype, grid.room_of[cell]):
                index[(cell, None)] = nodes.add(f"{grid.room_of[cell]}{cell}", loc[grid.room_of[cell]],
                                                1 << flag_of[cell] if cell in flag_of else 0)
        for cell in sorted(passage_of):
            p = passage_of[cell]
            for room in sorted(loc[r] for r in grid.passages[p].rooms):
                for j in through.get((room, p), ()):  # consecutive, in gate order (the loop relies on it)
                    act = actions[name][j]
                    index[(cell, j)] = nodes.add(f"door{p}{cell}<{act.source}>{act.target}", loc[act.target])
        for (cell, j), node in index.items():
            in_door = j is not None
            room_here = loc[grid.room_of[cell]] if not in_door else None
            nodes.set(node, 0, node)
            for k, (dr, dc) in enumerate(DELTAS[1:], start=1):
                nb = (cell[0] + dr, cell[1] + dc)
                if nb in grid.room_of:
                    r = loc[grid.room_of[nb]]
                    if not in_door:
                        if r == room_here and (nb, None) in index:
                            nodes.set(node, k, index[(nb, None)], step_battery)
                        # else: another room right beside this one, with no door: not a move (GridMonitor
                        # forbids it too), so the action stays impossible here
                    elif r == loc[actions[name][j].target] and (nb, None) in index:
                        nodes.set(node, k, index[(nb, None)], step_battery, arrive=j)
                    # else: back into the room it came from, or into another: a crossing once begun goes on
                elif nb in passage_of:
                    p = passage_of[nb]
                    if in_door:
                        if (nb, j) in index:
                            nodes.set(node, k, index[(nb, j)], step_battery)
                        continue
                    # into a door from a room: allowed when the mask allows a move from here through that passage;
                    # it commits the first such move (the door node of the g-th gate is the first one's + g)
                    gates = through.get((room_here, p), [])
                    if gates:
                        nodes.set(node, k, index[(nb, gates[0])], step_battery, commit=gates[0], gate=gates)
                    else:
                        nodes.set(node, k, node, step_battery)  # no move of this agent there: like a wall
                else:
                    nodes.set(node, k, node, step_battery)  # a wall: bump, stay put
        per_agent.append(nodes)
        starts.append(index[(grid.start_cell(agent, number), None)])
    return _stack(per_agent, starts)


def completion_program(cond: Cond, agents, loc, flag_names) -> tuple[np.ndarray, np.ndarray]:
    """The mission's completion condition as a program (`amarlc.ir.cond_program`) over the runner's state:
    visits per location, flags collected (a bitmask in `flag_names` order), agents' locations and damage."""
    agent_index = {a: i for i, a in enumerate(agents)}
    flag_index = {f: i for i, f in enumerate(flag_names)}

    def leaf(c: Cond) -> Row | CondProgram:
        if isinstance(c, Visited):
            return (AT_VISITED, loc[c.location], 0, 0, c.at_least)
        if isinstance(c, FlagsCollected):
            return flags_program([flag_index[f] for f in c.flags], c.at_least)
        if isinstance(c, AgentCount) and c.what == "at":
            return (AT_COUNT_AT, bitmask(agent_index[a] for a in c.agents), bitmask(loc[x] for x in c.locations),
                    COMPARISONS[c.op], c.n)
        if isinstance(c, AgentCount) and c.what == "damaged":
            return (AT_COUNT_DAMAGED, bitmask(agent_index[a] for a in c.agents), 0, COMPARISONS[c.op], c.n)
        raise WorldError(f"the runner cannot follow this mission condition yet: {c!r}")

    program = compile_cond(cond, leaf)
    return program.ops, program.atoms


def attach_masks(w: World, table: MaskTable, mode: str, moves: dict[str, np.ndarray] | None = None,
                 roles: dict[str, str] | None = None) -> World:
    """The world with a mask table's masks on it, in mode `mode`. `moves` maps, per agent of the table, each
    of its actions to the world's (-1: the world has no such move): the masks of a believed domain on the true
    world (adaptive runs); None when the table is the world's own domain's. `roles`: which of the table's
    agents each world agent follows (interchangeable agents may swap roles); by default its namesake."""
    if table is None:
        raise WorldError("masks were asked for but there is no mask table")
    mode = MaskMode(mode)
    n, A = len(w.agents), w.route_target.shape[1]
    order = [table.agent_index((roles or {}).get(a, a)) for a in w.agents]
    comps = table.components
    S = max(len(c.allowed) for c in comps)
    C = max(c.allowed.shape[1] for c in comps)
    allowed = np.zeros((len(comps), S, C, A), np.int8)
    nxt = np.full((len(comps), S, C, A, 2), -1, np.int64)
    for k, c in enumerate(comps):
        s, cc, a = c.allowed.shape
        if moves is None:
            allowed[k, :s, :cc, :a] = c.allowed
            nxt[k, :s, :cc, :a] = c.next
            continue
        for col, agent in enumerate(c.agents):
            to = moves[table.agents[int(agent)]]
            for jt in np.flatnonzero(to[:a] >= 0):
                allowed[k, :s, col, to[jt]] = c.allowed[:, col, jt]
                nxt[k, :s, col, to[jt]] = c.next[:, col, jt]
    if mode.budgets and moves is not None:
        raise WorldError("the masks of a believed domain apply on another world in strict mode only")
    budget, live = np.zeros((n, A), np.int64), w.live
    if mode.budgets:
        if table.budget is None:
            raise NoMasksError(no_budgets(mode, (table.document or {}).get("permissive", {}).get("reason", "")))
        budget[:, : table.budget.shape[1]] = table.budget
        if mode is MaskMode.any_order:
            # the check applies to an agent whose budgets are one trail from its start (the policy's
            # crossings, when its runs do not branch); otherwise its budgets alone
            live = np.array([int(one_trail(w.route_source[i], w.route_target[i], budget[i],
                                           int(w.node_loc[i, w.start[i]]), len(w.locations))) for i in range(n)],
                            np.int64)
    return dataclasses.replace(
        w, mask_mode=MASK_MODES[mode], comp_of=np.asarray(table.component_of, np.int64)[order],
        col_of=np.asarray(table.column_of, np.int64)[order],
        comp_initial=np.array([c.initial for c in comps], np.int64),
        comp_states=np.array([len(c.allowed) for c in comps], np.int64), allowed=allowed, nxt=nxt, budget=budget,
        live=live)


# --- what the policy does, and what nodes are -------------------------------------------------------------


def strict_reach(w: World, i: int) -> list[tuple[int, int]]:
    """(mask state, move) pairs agent i's strict automaton allows, from its initial state on, breadth
    first in move order: the order in which the policy makes its moves (a move made twice appears twice)."""
    c, col = int(w.comp_of[i]), int(w.col_of[i])
    seen, order, out = {int(w.comp_initial[c])}, [int(w.comp_initial[c])], []
    for q in order:
        for j in np.flatnonzero(w.allowed[c, q, col, 1:]) + 1:  # moves; staying is always allowed
            out.append((q, int(j)))
            for q2 in w.nxt[c, q, col, j]:
                if q2 >= 0 and int(q2) not in seen:
                    seen.add(int(q2))
                    order.append(int(q2))
    return out


def policy_locations(w: World) -> set[int]:
    """Locations the masks let some agent reach: its start, and the target of every move its strict
    automaton allows (or its crossing budgets leave); none without masks."""
    if w.mask_mode == MASK_NONE:
        return set()
    out = {int(w.node_loc[i, w.start[i]]) for i in range(w.n_agents)}
    for i in range(w.n_agents):
        if w.mask_mode == MASK_STRICT:
            moves = {j for _, j in strict_reach(w, i)}
        else:
            moves = set(np.flatnonzero(w.budget[i] > 0).tolist())
        out |= {int(w.route_target[i, j]) for j in moves if j > 0}
    return out


def policy_flag_bits(w: World) -> int:
    """The flags lying in locations the policy visits, as a bitmask over w.flag_names."""
    places = policy_locations(w)
    bits = 0
    for i in range(w.n_agents):
        for u in range(int(w.node_count[i])):
            if int(w.node_loc[i, u]) in places:
                bits |= int(w.node_flags[i, u])
    return bits


def with_policy_flags(w: World) -> tuple[np.ndarray, np.ndarray]:
    """The completion program, and also every flag in a location the policy visits collected
    (TrainConfig.policy_flags): episodes then run until the learners have the policy's goals."""
    bits = policy_flag_bits(w)
    if not bits:
        return w.cond_ops, w.atoms
    atoms = np.vstack([w.atoms, [[AT_FLAGS, bits, 0, 0, bin(bits).count("1")]]]).astype(np.int64)
    ops = np.vstack([w.cond_ops, [[OP_ATOM, len(w.atoms)], [OP_AND, 2]]]).astype(np.int64)
    return ops, atoms


def node_identity(w: World, i: int, u: int) -> tuple:
    """What a node of agent i is, in terms that mean the same in another world of the same place: on a
    grid its cell, the room it counts as and whether it is a door; in a graph world its location, or its
    step along a route (by the route's key)."""
    name = w.node_names[i][u]
    room = w.locations[int(w.node_loc[i, u])]
    if w.kind == "grid":
        cell = name[name.index("("): name.index(")") + 1]
        if ")<" in name:  # a door cell with its move: from its source into its target (the node's room)
            return ("door", cell, room, name[name.index(")<") + 2: name.rindex(">")])
        return ("cell", cell, room)
    if u < len(w.locations):
        return ("at", room)
    key, step = name.rsplit("~", 1)
    return ("on", key, int(step))
