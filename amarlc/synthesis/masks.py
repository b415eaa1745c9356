"""Stage four: from the selected policy to the masks learners explore inside (`amarlc-masks/1`).

A static "allowed rooms per agent" table is not sound: crossing a risky route twice doubles
the risk. So masks are stateful, in two modes:

- **strict**: each agent follows the policy's own moves, in the policy's order for that agent,
  at its own pace. Per agent it is a small automaton over that agent's own history (its moves
  and whether it was damaged), read off the policy's induced Markov chain. When an agent's next
  move depends on what happened to another agent, no per-agent automata are exact; the masks
  are then one team automaton, turn by turn (only the agent the policy moves next may cross),
  and the document says so.
- **permissive**: per agent and route, a crossing budget (the most crossings of that route the
  policy makes for the agent); any order within the budgets. It keeps every upper bound (risk,
  costs, visit caps) on every episode, and is offered only when that was checked here.

Within a location an agent is free; masks only restrict crossings. "stay" is always allowed, so
no mask is ever empty.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Mapping

from amarlc import __version__
from amarlc.diagnostics import InternalError, UserError
from amarlc.encode.mdp import EncodedModel
from amarlc.front.domain import Action, Domain
from amarlc.front.mission import Mission, RequirementKind
from amarlc.ir.cond import AgentCount, And, Cond, FlagsCollected, Not, Or, Truth, Visited, visit_needs
from amarlc.ir.formula import Reward
from amarlc.masks import MaskTable
from amarlc.masks.ground import GRID_ACTIONS
from amarlc.masks.table import FORMAT
from amarlc.output import dumps, npz_bytes
from amarlc.synthesis.front import Front, Vertex
from amarlc.synthesis.policy import PolicyChain, TeamNode, team_chain

TREE_LIMIT = 200_000  # unfolded-history nodes before per-agent automata are given up for a team one


class MaskError(UserError):
    """The selected policy cannot be turned into masks (said to the user; `amarlc masks` exits 1)."""

    code = "E0805"


@dataclass(frozen=True)
class MaskBound:
    """An upper bound of the mission that masks can keep: an expected cost or risk, or a visit cap."""

    requirement: str
    quantity: str  # a cost name, "risk", or "visits"
    op: str  # "<=" | "<"
    value: Fraction
    location: str | None = None  # for visit caps
    policy_value: float | None = None  # the verified expected value of the selected policy

    def holds(self, x: Fraction | float) -> bool:
        return x <= self.value if self.op == "<=" else x < self.value

    def document(self) -> dict:
        """The bound as masks.json states it (what a learner's monitor checks)."""
        return {"requirement": self.requirement, "quantity": self.quantity, "op": self.op, "value": float(self.value),
                **({"location": self.location} if self.location else {})}


@dataclass(frozen=True)
class Automaton:
    """States 0..n-1; per state and agent (of `agents`), the allowed action and its successors."""

    agents: tuple[str, ...]
    allowed: tuple[dict[str, list[str]], ...]
    next: tuple[dict[str, dict[str, dict[str, int]]], ...]  # per agent: action -> {"ok"/"damaged": state}
    initial: int = 0


def _empty_states(agents, n: int) -> tuple[list[dict], list[dict]]:
    """`allowed` and `next` of an automaton of n states that allows nothing yet."""
    return [{a: [] for a in agents} for _ in range(n)], [{a: {} for a in agents} for _ in range(n)]


@dataclass(frozen=True)
class Masks:
    domain: Domain
    policy_id: str
    policy_values: Mapping[str, float]
    actions: dict[str, list[Action]]
    strict: tuple[Automaton, ...]
    factored: bool
    joint_reason: str | None
    budgets: dict[str, dict[str, int]] | None  # agent -> route -> crossings; None: permissive unavailable
    permissive_reason: str | None
    bounds: list[MaskBound]
    worst: dict[str, dict[tuple, Fraction | None]]  # mode -> (quantity, location) -> worst case per episode
    not_kept: list[dict]
    mission_name: str
    mission_file: str
    requirement_ids: list[str]
    task: dict | None = None  # the mask file's task section (what the rewards of external learners need)

    def verdict(self, mode: str, b: MaskBound) -> str:
        w = self.worst.get(mode, {}).get((b.quantity, b.location))
        if w is not None and b.holds(w):
            return "every episode"
        if mode == "strict" and b.quantity != "visits" and b.policy_value is not None:
            return "in expectation"
        return "not kept"


# --- from the chain to automata -------------------------------------------------------------------


def factored_automata(nodes: list[TeamNode], agents: list[str]) -> tuple[list[Automaton] | None, str | None]:
    """Per-agent automata over each agent's own history, if the policy's choices for every agent
    depend on that agent's history only; else (None, why)."""
    nxt: dict[str, dict[tuple, str | None]] = {a: {} for a in agents}  # history -> next route (None: no more)
    outcomes: dict[str, dict[tuple, set[bool]]] = {a: {} for a in agents}
    count = 0
    # depth-first over paths; a history is a tuple of (route, damaged)
    stack = [(0, {a: () for a in agents}, frozenset())]
    while stack:
        nid, hist, on_path = stack.pop()
        count += 1
        if count > TREE_LIMIT:
            return None, f"the policy's runs branch into more than {TREE_LIMIT:,} histories"
        if nid in on_path:
            return None, "the policy's chain has a cycle, so an agent's history is unbounded"
        node = nodes[nid]
        if node.kind == "final":
            for a in agents:
                if nxt[a].setdefault(hist[a], None) is not None:
                    return None, (f"whether {a} moves again depends on the other agents "
                                  f"(after {_history_text(hist[a])})")
            continue
        a = node.agent
        if nxt[a].setdefault(hist[a], node.route) != node.route:
            other = nxt[a][hist[a]]
            return None, (f"{a}'s next move after {_history_text(hist[a])} depends on the other agents "
                          f"({other or 'none'} in one run, {node.route} in another)")
        for _, hurt, child in node.outcomes:
            outcomes[a].setdefault(hist[a] + ((node.route, hurt),), set())
            h = dict(hist)
            h[a] = hist[a] + ((node.route, hurt),)
            stack.append((child, h, on_path | {nid}))
    automata = []
    for a in agents:
        order = sorted(nxt[a], key=lambda h: (len(h), h))
        ids = {h: s for s, h in enumerate(order)}
        allowed, succ = _empty_states([a], len(order))
        for h in order:
            route = nxt[a][h]
            if route is None:
                continue
            s = ids[h]
            allowed[s][a] = [route]
            succ[s][a][route] = {("damaged" if hurt else "ok"): ids[h + ((route, hurt),)]
                                 for hurt in (False, True) if h + ((route, hurt),) in ids}
        automata.append(Automaton((a,), tuple(allowed), tuple(succ)))
    return automata, None


def _history_text(h: tuple) -> str:
    if not h:
        return "its start"
    return "its moves " + ", ".join(r + (" (damaged)" if hurt else "") for r, hurt in h)


def team_automaton(nodes: list[TeamNode], agents: list[str]) -> Automaton:
    """One automaton for the team: at each state only the agent the policy moves next may cross."""
    allowed, succ = _empty_states(agents, len(nodes))
    for node in nodes:
        if node.kind != "move":
            continue
        allowed[node.id][node.agent] = [node.route]
        succ[node.id][node.agent][node.route] = {("damaged" if hurt else "ok"): child
                                                 for _, hurt, child in node.outcomes}
    return Automaton(tuple(agents), tuple(allowed), tuple(succ))


# --- worst cases and budgets ----------------------------------------------------------------------


def _longest(auto: Automaton, weight) -> Fraction | None:
    """The largest sum of weight(agent, action) along any run of the automaton (None: unbounded)."""
    memo: dict[int, Fraction] = {}
    active: set[int] = set()

    def best(s: int) -> Fraction | None:
        if s in memo:
            return memo[s]
        if s in active:
            return None
        active.add(s)
        top = Fraction(0)
        for a in auto.agents:
            for act, succ in auto.next[s][a].items():
                for t in succ.values():
                    rest = best(t)
                    if rest is None:
                        return None
                    top = max(top, weight(a, act) + rest)
        active.discard(s)
        memo[s] = top
        return top

    import sys

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10 * len(auto.allowed) + 1000))
    try:
        return best(auto.initial)
    finally:
        sys.setrecursionlimit(limit)


def worst_cases(automata: list[Automaton], actions: dict[str, list[Action]], quantities: list[tuple]) -> dict:
    """Per (quantity, location): the most any episode inside the strict masks can accumulate."""
    by_name = {a: {act.name: act for act in acts} for a, acts in actions.items()}
    out = {}
    for q, loc in quantities:
        def weight(agent, act, q=q, loc=loc):
            action = by_name[agent][act]
            if q == "visits":
                return Fraction(1) if action.target == loc else Fraction(0)
            return action.quantity(q)

        total: Fraction | None = Fraction(0)
        for auto in automata:
            w = _longest(auto, weight)
            total = None if (w is None or total is None) else total + w
        out[(q, loc)] = total
    return out


def crossing_budgets(automata: list[Automaton], actions: dict[str, list[Action]]) -> dict[str, dict[str, int]] | None:
    """Per agent and route: the most times any run of the policy crosses it (None: unbounded)."""
    out: dict[str, dict[str, int]] = {}
    for agent, acts in actions.items():
        auto = next(x for x in automata if agent in x.agents)
        out[agent] = {}
        for act in acts[1:]:
            n = _longest(auto, lambda a, name, act=act, agent=agent: Fraction(int(a == agent and name == act.name)))
            if n is None:
                return None
            if n:
                out[agent][act.name] = int(n)
    return out


def budget_worst_cases(budgets: dict[str, dict[str, int]], actions: dict[str, list[Action]],
                       quantities: list[tuple]) -> dict:
    out = {}
    for q, loc in quantities:
        total = Fraction(0)
        for agent, acts in actions.items():
            for act in acts[1:]:
                n = budgets[agent].get(act.name, 0)
                if q == "visits":
                    total += n if act.target == loc else 0
                else:
                    total += n * act.quantity(q)
        out[(q, loc)] = total
    return out


# --- the mission's bounds ------------------------------------------------------------------------


def mission_bounds(mission: Mission, vertex: Vertex | None = None) -> tuple[list[MaskBound], list[dict]]:
    """The upper bounds masks keep, and the requirements they cannot keep alone (with why). With a
    vertex, each bound carries that policy's verified value."""
    quantities = set(mission.domain.costs) | {"risk"}
    bounds: list[MaskBound] = []
    not_kept: list[dict] = []
    for req in mission.requirements:
        f = req.ir
        value = vertex.checks.get(req.id, (None, None))[0] if vertex is not None else None
        if (isinstance(f, Reward) and f.kind == "reach" and f.structure in quantities and req.bound is not None
                and req.bound.op in ("<=", "<")):
            bounds.append(MaskBound(req.id, f.structure, req.bound.op, Fraction(req.bound.value),
                                policy_value=float(value) if isinstance(value, (int, float)) else None))
        elif req.kind == RequirementKind.CAP:
            continue  # caps come from the goals, below
        elif req.kind in (RequirementKind.TRADEOFF, RequirementKind.SELECTION, RequirementKind.QUESTION,
                          RequirementKind.OBJECTIVE):
            continue
        elif req.kind in (RequirementKind.MISSION, RequirementKind.FLAGS, RequirementKind.VISITS, RequirementKind.END):
            sure = not isinstance(value, float) or value >= 1 - 1e-9
            achieve = "which achieve it" if sure else f"which achieve it with probability {value:.6g} (damage)"
            not_kept.append({"requirement": req.id, "why": "a goal: the strict masks allow exactly the policy's "
                             f"moves, {achieve}, but masks cannot make the learners take them"})
        else:
            not_kept.append({"requirement": req.id, "why": "not an upper bound on costs, risk or visits: it depends on "
                             "what the learners do, not only on what they are allowed to do"})
    for goal in mission.goals:
        for loc, n in goal.caps:
            bounds.append(MaskBound(goal.id, "visits", "<=", Fraction(n), location=loc))
    selecting = next((r for r in mission.requirements if r.selection is not None), None)
    for c in selecting.selection.constraints if selecting is not None else ():
        if c.name in quantities and c.op in ("<=", "<"):
            value = vertex.values.get(c.name) if vertex is not None else None
            bounds.append(MaskBound(selecting.id, c.name, c.op, Fraction(c.value), policy_value=value))
    return bounds, not_kept


# --- building --------------------------------------------------------------------------------------


def build_masks(mission: Mission, encoded: EncodedModel, front: Front, chains: Mapping[str, PolicyChain],
                vertex_id: str | None = None) -> Masks:
    """The masks of the front's selected policy (or of `vertex_id`), from the chain it induces."""
    vid = vertex_id or front.selected
    if vid is None:
        raise MaskError("the verdict is 'do not deploy': no policy meets the requirements, so there are no masks")
    if vid not in chains:
        known = ", ".join(v.id for v in front.vertices)
        raise MaskError(f"there is no policy {vid!r} (the front's policies: {known})")
    vertex = front.vertex(vid)
    domain = mission.domain
    nodes = team_chain(chains[vid], encoded, domain)
    agents = [a.name for a in domain.agents]
    actions = domain.actions()
    automata, reason = factored_automata(nodes, agents)
    factored = automata is not None
    if not factored:
        automata = [team_automaton(nodes, agents)]
    bounds, not_kept = mission_bounds(mission, vertex)
    quantities = sorted({(b.quantity, b.location) for b in bounds} | {(q, None) for q in [*domain.costs, "risk"]},
                        key=lambda q: (q[0], q[1] or ""))
    worst = {"strict": worst_cases(automata, actions, quantities)}
    budgets = crossing_budgets(automata, actions)
    permissive_reason = None
    if budgets is None:
        permissive_reason = "the policy's chain has a cycle, so no finite crossing budget covers it"
    else:
        worst["permissive"] = budget_worst_cases(budgets, actions, quantities)
        broken = [b for b in bounds if not b.holds(worst["permissive"][(b.quantity, b.location)])]
        if broken:
            permissive_reason = "budgets taken from different runs add up past " + "; ".join(
                f"{b.requirement} ({b.quantity}{' at ' + b.location if b.location else ''} {b.op} "
                f"{float(b.value):g}: up to {float(worst['permissive'][(b.quantity, b.location)]):g})" for b in broken)
            budgets = None
    for b in bounds:
        w = worst["strict"][(b.quantity, b.location)]
        if b.quantity == "visits" and (w is None or not b.holds(w)):
            raise InternalError(f"internal error: the strict masks would allow {w} visits to {b.location} "
                            f"({b.requirement} caps them at {b.value})")
    return Masks(domain, vid, dict(vertex.values), actions, tuple(automata), factored, reason, budgets,
                 permissive_reason, bounds, worst, not_kept, mission.name, mission.file,
                 [r.id for r in mission.requirements], task_document(mission))


# --- the document -----------------------------------------------------------------------------------


def _num(x: Fraction | float | None):
    if x is None:
        return None
    return float(x)


def ground_document(domain: Domain) -> dict | None:
    """For a domain whose routes come from a grid map: the cells, so ground masks need no parser."""
    grid = domain.grid
    if grid is None:
        return None
    loc_index = {name: i for i, name in enumerate(domain.location_names)}
    passage_of = {cell: k for k, p in enumerate(grid.passages) for cell in p.cells}
    cells = []
    for r in range(grid.height):
        row = []
        for c in range(grid.width):
            if (r, c) in grid.room_of:
                row.append(loc_index[grid.room_of[(r, c)]])
            elif (r, c) in passage_of:
                row.append(-2 - passage_of[(r, c)])
            else:
                row.append(-1)
        cells.append(row)
    return {
        "kind": "grid",
        "actions": list(GRID_ACTIONS),
        "height": grid.height,
        "width": grid.width,
        "cells": cells,
        "passages": [{"rooms": list(p.rooms), "cells": [list(c) for c in p.cells],
                      "risk": [_num(grid.doors[c].risk) for c in p.cells]} for p in grid.passages],
        "starts": {a.name: list(grid.start_cell(a, k)) for k, a in enumerate(domain.agents, start=1)},
        "flags": [{"name": name, "cell": list(cell)} for name, cell in grid.flags],
        "per_step": {k: _num(v) for k, v in sorted(grid.per_step.items())},
    }


def condition_document(c: Cond) -> dict:
    """A mission condition as the task section writes it (docs/masks.md, "The task section")."""
    if isinstance(c, Truth):
        return {"true": bool(c.value)}
    if isinstance(c, Visited):
        return {"visited": c.location, "at_least": int(c.at_least)}
    if isinstance(c, FlagsCollected):
        return {"flags": list(c.flags), "at_least": int(c.at_least)}
    if isinstance(c, AgentCount) and c.what == "at":
        return {"agents": list(c.agents), "at": list(c.locations), "op": c.op, "n": int(c.n)}
    if isinstance(c, AgentCount) and c.what == "damaged":
        return {"agents": list(c.agents), "damaged": True, "op": c.op, "n": int(c.n)}
    if isinstance(c, Not):
        return {"not": condition_document(c.arg)}
    if isinstance(c, (And, Or)):
        return {"all" if isinstance(c, And) else "any": [condition_document(x) for x in c.args]}
    raise ValueError(f"no task form for the condition {c!r}")


def task_document(mission: Mission) -> dict:
    """What external learners' rewards need and the arrays lack: each flag's location, the visits the
    completion condition asks for, and that condition (null when it has no task form)."""
    done = mission.done_condition
    try:
        complete = condition_document(done)
    except ValueError:
        complete = None
    return {"flags": {f.name: f.location for f in mission.domain.flags},
            "visits": dict(sorted(visit_needs(done).items())), "complete": complete}


def masks_document(m: Masks) -> dict:
    domain = m.domain
    agents = []
    for agent in domain.agents:
        acts = []
        for act in m.actions[agent.name]:
            entry = {"name": act.name}
            if act.route is not None:
                entry.update({"from": act.source, "to": act.target,
                              "costs": {c: _num(v) for c, v in sorted(act.costs.items())},
                              "risk": _num(act.risk)})
                if act.damage:
                    entry["damage"] = _num(act.damage)
                p = domain.passage_of(act.route)
                if p is not None:
                    entry["passage"] = p
            acts.append(entry)
        agents.append({"name": agent.name, "type": agent.type, "start": agent.start, "actions": acts})
    components = []
    for auto in m.strict:
        components.append({
            "agents": list(auto.agents),
            "initial": auto.initial,
            "states": [{"allowed": auto.allowed[s], "next": auto.next[s]} for s in range(len(auto.allowed))],
        })
    strict = {"factored": m.factored, "components": components,
              "guarantee": ("each agent makes only the policy's moves for it, in the policy's order, at its own pace; "
                            "every episode stays within what some run of the policy accumulates, and expected "
                            "values stay within the verified ones")}
    if not m.factored:
        strict["joint"] = ("turn-by-turn: " + (m.joint_reason or "") +
                           "; so only the agent the policy moves next may cross (one team automaton)")
    if m.budgets is not None:
        permissive = {"available": True, "budgets": m.budgets,
                      "guarantee": ("any order of moves within per-agent route budgets; every episode keeps every "
                                    "upper bound listed (costs, risk, visit caps); goals and end positions are not "
                                    "guaranteed")}
    else:
        permissive = {"available": False, "reason": m.permissive_reason}

    limits = {mode: {q: _num(w[(q, None)]) for q in [*domain.costs, "risk"]} for mode, w in sorted(m.worst.items())}

    def bound_doc(b: MaskBound) -> dict:
        key = (b.quantity, b.location)
        return {**b.document(), "policy": b.policy_value,
                "worst_case": {mode: _num(w.get(key)) for mode, w in sorted(m.worst.items())},
                "kept": {mode: m.verdict(mode, b) for mode in ("strict", "permissive") if mode in m.worst}}

    return {
        "format": FORMAT,
        "amarlc": __version__,
        "mission": {"name": m.mission_name, "file": m.mission_file, "domain": domain.file},
        "policy": {"id": m.policy_id, "values": dict(m.policy_values), "requirements": m.requirement_ids},
        "locations": list(domain.location_names),
        "quantities": list(domain.costs) + ["risk"],
        "agents": agents,
        "strict": strict,
        "permissive": permissive,
        "bounds": [bound_doc(b) for b in m.bounds],
        "not_kept": m.not_kept,
        "worst_case": limits,
        "ground": ground_document(domain),
        "task": m.task,
    }


def mask_files(m: Masks) -> dict[str, bytes | str]:
    doc = masks_document(m)
    table = MaskTable.from_document(doc)
    return {"masks/masks.json": dumps(doc), "masks/masks.npz": npz_bytes(table.arrays())}
