"""Reading a policy back (the thesis's Algorithm 5, without its file juggling).

A policy of amarlc's MDP is a choice per state. Followed from the initial state it is a Markov
chain; without damage that chain is one path, which reads as each agent's ordered moves
(`r1: S -> D -> E -> F`); with damage it branches on each outcome, and the policy is the
automaton over those outcomes. Merged (interchangeable) agents are told apart again by following
them: a move "one of the robots at S goes to D" is given to the first such robot still active.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from amarlc.encode.mdp import STATUS_DAMAGED, EncodedModel
from amarlc.front.domain import Domain
from amarlc.storm import PolicyGraph

Value = float | bool | None  # what Storm answers for one requirement


class Rechecked:
    """A policy with `checks`, every requirement re-checked on the chain it induces (requirement -> (value,
    holds)): safe only on that evidence."""

    checks: Mapping[str, tuple[Value, bool | None]]

    @property
    def safe(self) -> bool:
        return all(ok is not False for _, ok in self.checks.values())

    @property
    def failed(self) -> list[str]:
        return [rid for rid, (_, ok) in self.checks.items() if ok is False]


@dataclass(frozen=True)
class PolicyChain:
    """The Markov chain a policy induces, as the states it reaches from `initial` (state -> valuation,
    action, [(probability, next state)])."""

    initial: int
    graph: PolicyGraph


@dataclass(frozen=True)
class Step:
    agent: str
    source: str
    target: str
    route: str
    costs: dict[str, float]
    risk: float
    damage: float
    damaged: bool = False  # this outcome: the agent arrived damaged


@dataclass(frozen=True)
class Branch:
    """What happens from a point on, along the most likely outcome, with the other outcomes as branches."""

    steps: tuple[Step, ...] = ()
    end: str = ""  # "done" | "stuck" | "stopped" | "cut"
    branches: tuple[tuple[int, float, str, "Branch"], ...] = ()  # (after step, p, outcome, rest)


@dataclass(frozen=True)
class ReadablePolicy:
    moves: dict[str, list[Step]]  # per agent, along the most likely run
    partition: dict[str, list[str]]  # per agent, the locations it enters (in order, once each)
    tree: Branch
    automaton: list[dict]
    deterministic_run: bool


def read_policy(chain: PolicyChain, encoded: EncodedModel, domain: Domain, max_branch_depth: int = 4) -> ReadablePolicy:
    agents = {a.name: a for a in domain.agents}
    ids = _Identities(encoded, domain)
    damaged_count = ids.damaged_count
    graph = chain.graph

    def follow(state: int, where: dict[str, tuple[str, bool]], depth: int, seen: set) -> Branch:
        steps: list[Step] = []
        branches: list[tuple[int, float, str, Branch]] = []
        while True:
            if state in seen:
                return Branch(tuple(steps), "cut", tuple(branches))
            seen = seen | {state}
            valuation, action, succ = graph[state]
            if action == "end":
                end = "done" if valuation.get("finished") else ("stopped" if valuation.get("stopped") else "stuck")
                return Branch(tuple(steps), end, tuple(branches))
            if action in ("done", "stop"):
                state = succ[0][1]
                continue
            move = encoded.moves[action]
            agent = ids.mover(move, where)
            attrs = domain.attributes_for(_route(domain, move.route), domain.type_of(agents[agent]))
            base = dict(agent=agent, source=move.source, target=move.target, route=move.route,
                        costs={c: float(v) for c, v in attrs.costs}, risk=float(attrs.risk),
                        damage=float(attrs.damage))
            outcomes = sorted(succ, key=lambda pt: -pt[0])
            before = damaged_count(valuation)
            main_p, main_next = outcomes[0]
            hurt = damaged_count(graph[main_next][0]) > before
            steps.append(Step(**base, damaged=hurt))
            for p, nxt in outcomes[1:]:
                other_hurt = damaged_count(graph[nxt][0]) > before
                rest_where = dict(where)
                rest_where[agent] = (move.target, other_hurt)
                label = f"{agent} {'damaged' if other_hurt else 'unharmed'} on {move.source} -> {move.target}"
                if depth < max_branch_depth:
                    branches.append((len(steps), p, label, follow(nxt, rest_where, depth + 1, seen)))
                else:
                    branches.append((len(steps), p, label, Branch(end="cut")))
            where = dict(where)
            where[agent] = (move.target, hurt)
            state = main_next

    start = {name: (a.start, False) for name, a in agents.items()}
    tree = follow(chain.initial, start, 0, set())
    moves: dict[str, list[Step]] = {name: [] for name in agents}
    for step in tree.steps:
        moves[step.agent].append(step)
    partition = {name: list(dict.fromkeys(s.target for s in steps)) for name, steps in moves.items()}
    automaton = [
        {"state": s, "action": action, "next": [{"probability": p, "state": t} for p, t in succ],
         "valuation": valuation}
        for s, (valuation, action, succ) in sorted(graph.items())
    ]
    deterministic = all(len(succ) == 1 for _, _, succ in graph.values())
    return ReadablePolicy(moves, partition, tree, automaton, deterministic)


class _Identities:
    """Telling merged agents apart again: the compact encoding keeps interchangeable agents as a
    sorted tuple, so a move says "one robot at S goes to D"; following the run says which."""

    def __init__(self, encoded: EncodedModel, domain: Domain):
        self.groups = encoded.groups
        self.group_agents = {g.name: g.agents for g in encoded.groups}
        self.L = len(domain.locations)
        codes = encoded.status_codes
        self.damaged_status = codes.index(STATUS_DAMAGED) if STATUS_DAMAGED in codes else None

    def damaged_count(self, valuation) -> int:
        if self.damaged_status is None:
            return 0
        n = 0
        for g in self.groups:
            if g.counted:  # variables[code]: how many members are at that code
                n += sum(int(valuation.get(v, 0)) for code, v in enumerate(g.variables)
                         if code // self.L == self.damaged_status)
            else:
                n += sum(1 for s in g.variables if valuation.get(s, 0) // self.L == self.damaged_status)
        return n

    def mover(self, move, where: dict[str, tuple[str, bool]]) -> str:
        """The first agent of the move's group standing, undamaged, where the move starts."""
        candidates = [a for a in self.group_agents[move.group] if where[a] == (move.source, False)]
        return candidates[0] if candidates else self.group_agents[move.group][0]


@dataclass(frozen=True)
class TeamNode:
    """A state of the policy's Markov chain, with every agent's identity resolved.

    `kind` is "move" (agent `agent` takes route `route`; `outcomes` are (probability, damaged,
    next node)), or "final" (the policy declared the mission done or stopped, or nothing is left
    to do: no agent moves again)."""

    id: int
    where: tuple[tuple[str, bool], ...]  # per agent (in domain order): location, damaged
    kind: str
    agent: str | None = None
    route: str | None = None
    outcomes: tuple[tuple[float, bool, int], ...] = ()
    end: str = ""


def team_chain(chain: PolicyChain, encoded: EncodedModel, domain: Domain) -> list[TeamNode]:
    """The induced chain as a graph over (model state, who is where): node 0 is the start.

    The model's states do not tell merged agents apart; pairing each state with the agents'
    identities (as the run so far determines them) gives a chain whose moves each belong to one
    named agent, which is what per-agent masks are made from."""
    ids = _Identities(encoded, domain)
    graph = chain.graph
    names = [a.name for a in domain.agents]
    index: dict[tuple, int] = {}
    nodes: list[TeamNode | None] = []

    def node_id(state: int, where: dict) -> tuple[int, bool]:
        key = (state, tuple(where[a] for a in names))
        if key in index:
            return index[key], False
        index[key] = len(nodes)
        nodes.append(None)
        return index[key], True

    start = {a.name: (a.start, False) for a in domain.agents}
    first, _ = node_id(chain.initial, start)
    todo = [(chain.initial, start, first)]
    while todo:
        state, where, nid = todo.pop()
        valuation, action, succ = graph[state]
        frozen = tuple(where[a] for a in names)
        if action in ("", "end", "done", "stop"):
            end = "done" if action == "done" or valuation.get("finished") else (
                "stopped" if action == "stop" or valuation.get("stopped") else "stuck")
            nodes[nid] = TeamNode(nid, frozen, "final", end=end)
            continue
        move = encoded.moves[action]
        agent = ids.mover(move, where)
        before = ids.damaged_count(valuation)
        outcomes = []
        for p, nxt in sorted(succ, key=lambda pt: (-pt[0], pt[1])):
            hurt = ids.damaged_count(graph[nxt][0]) > before
            after = dict(where)
            after[agent] = (move.target, hurt)
            child, new = node_id(nxt, after)
            outcomes.append((p, hurt, child))
            if new:
                todo.append((nxt, after, child))
        nodes[nid] = TeamNode(nid, frozen, "move", agent, move.route, tuple(outcomes))
    return nodes


def _route(domain: Domain, key: str):
    return next(r for r in domain.routes if r.key == key)


def after_damage(policy: ReadablePolicy, most: int = 4) -> list[str]:
    """Who takes over when an agent is damaged, one line per damage outcome off the most likely run (the first
    `most`): "if r1 is damaged on S -> A (p 0.2): r2: A -> C; then the mission is complete". Empty when the
    policy's run does not branch on damage."""
    out: list[str] = []

    def walk(branch: Branch) -> None:
        for _, p, label, rest in branch.branches:
            if len(out) >= most:
                return
            if " damaged on " not in label:
                walk(rest)
                continue
            agent, _, move = label.partition(" damaged on ")
            moves: dict[str, list[Step]] = {}
            for step in rest.steps:
                moves.setdefault(step.agent, []).append(step)
            then = "; ".join(f"{a}: " + " -> ".join([steps[0].source] + [x.target for x in steps])
                             for a, steps in moves.items()) or "nobody moves on"
            end = {"done": "the mission is complete", "stopped": "the team stops", "stuck": "the mission cannot be "
                   "completed", "cut": "..."}.get(rest.end, rest.end)
            out.append(f"if {agent} is damaged on {move} (p {p:.3g}): {then}; then {end}")
        for _, _, label, rest in branch.branches:
            if " damaged on " in label:
                walk(rest)

    walk(policy.tree)
    return out[:most]


def describe(policy: ReadablePolicy) -> list[str]:
    """One line per agent: r1: S -> D -> E -> F  (battery 25, risk 0.2)."""
    lines = []
    for agent, steps in policy.moves.items():
        if not steps:
            lines.append(f"{agent}: stays at its start")
            continue
        path = " -> ".join([steps[0].source] + [s.target + (" (damaged)" if s.damaged else "") for s in steps])
        totals: dict[str, float] = {}
        for s in steps:
            for c, v in s.costs.items():
                totals[c] = totals.get(c, 0.0) + v
        risk = sum(s.risk for s in steps)
        bits = [f"{c} {v:g}" for c, v in sorted(totals.items())] + ([f"risk {risk:g}"] if risk else [])
        lines.append(f"{agent}: {path}" + (f"  ({', '.join(bits)})" if bits else ""))
    return lines


def policy_document(policy: ReadablePolicy) -> dict:
    def branch_doc(b: Branch) -> dict:
        return {
            "steps": [step_doc(s) for s in b.steps],
            "end": b.end,
            "branches": [{"after_step": i, "probability": p, "outcome": label, "then": branch_doc(rest)}
                         for i, p, label, rest in b.branches],
        }

    return {
        "moves": {a: [step_doc(s) for s in steps] for a, steps in policy.moves.items()},
        "readable": describe(policy),
        "partition": policy.partition,
        "deterministic_run": policy.deterministic_run,
        "run": branch_doc(policy.tree),
        "automaton": policy.automaton,
    }


def step_doc(s: Step) -> dict:
    out = {"agent": s.agent, "from": s.source, "to": s.target, "route": s.route, "costs": s.costs, "risk": s.risk}
    if s.damage:
        out["damage"] = s.damage
    if s.damaged:
        out["damaged"] = True
    return out

