"""The worst any ground trace inside the masks can incur on a grid, found exactly (no sampling).

The product of the grid, the `GridMonitor` and the masks is finite: per agent its cell (every cell of a
room is one place, since inside a room an agent is free and incurs nothing), the room it was last in
(what the rule charges on entering a passage, `rule.GridLedger`), and the monitor's state (its move in a
passage, its location, whether it is damaged, and its automaton's state or remaining budgets). Agents
whose masks do not depend on each other (per-agent automata, budgets) are explored one by one and their
worst cases add up; agents of a turn-by-turn team automaton together. Every step's charge is the rule's,
not the monitor's, so a monitor that lets a trace incur more than the abstract model shows here: a
charge on a cycle of the product is unbounded (the trace says which), otherwise the worst is the longest
path. `explore_ground(table, mode)` is what `amarlc masks OUT --check-ground grid` prints.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from amarlc.masks.ground import DELTAS, GRID_ACTIONS, WALL, GridMonitor
from amarlc.masks.modes import MaskMode, mask_mode, no_budgets
from amarlc.masks.rule import GridLedger
from amarlc.masks.table import MaskTable, MaskViolation

TOLERANCE = 1e-9


@dataclass
class Worst:
    """The most a ground trace inside the masks incurs of one quantity (inf: unbounded), and such a trace."""

    quantity: str  # a cost name, "risk", or "visits"
    value: float
    location: str | None = None  # for visits
    trace: list[str] = field(default_factory=list)


@dataclass
class GroundExploration:
    mode: MaskMode
    states: int  # product states explored, over every group of agents
    worst: dict[str, Worst]  # per quantity
    visits: dict[str, Worst]  # per location
    problems: list[str]  # reachable steps the monitor refused (it cannot follow them)

    def most(self, quantity: str) -> float:
        return self.worst[quantity].value

    def most_visits(self, location: str) -> float:
        return self.visits[location].value

    def bounds(self, table: MaskTable) -> list[tuple[dict, Worst, bool]]:
        """Each bound the table's file says the masks keep every episode in this mode, the ground's worst of its
        quantity, and whether the worst is within it."""
        key = MaskMode.strict if self.mode is MaskMode.strict else MaskMode.permissive
        out = []
        for b in (table.document or {}).get("bounds", []):
            if b.get("kept", {}).get(key) != "every episode":
                continue
            if b["quantity"] == "visits":
                w = self.visits.get(b["location"])
            else:
                w = self.worst.get(b["quantity"])
            if w is None:
                continue
            value = float(b["value"])
            out.append((b, w, w.value < value - TOLERANCE if b["op"] == "<" else w.value <= value + TOLERANCE))
        return out

    def text(self, table: MaskTable) -> str:
        """The report `amarlc masks --check-ground grid` prints."""
        fmt = _number
        lines = [f"{self.mode}: the most any ground trace inside the masks incurs (every trace of the grid, "
                 f"{self.states:,} states; a passage's attributes on entering it):",
                 "  " + ", ".join(f"{q} {fmt(w.value)}" for q, w in self.worst.items())
                 + "; visits " + ", ".join(f"{x} {fmt(w.value)}" for x, w in self.visits.items())]
        groups: dict[tuple, list] = {}
        for b, w, ok in self.bounds(table):
            groups.setdefault((b["requirement"], b["quantity"], b["op"], b["value"]), []).append((b, w, ok))
        for (rid, quantity, op, value), rows in groups.items():
            worst = max(rows, key=lambda r: r[1].value)
            where = " at each of " + ", ".join(r[0]["location"] for r in rows) if quantity == "visits" else ""
            ok = all(r[2] for r in rows)
            lines.append(f"  {rid}: {quantity}{where} {op} {value:g}: most {fmt(worst[1].value)}, "
                         + ("kept" if ok else "NOT KEPT"))
            if not ok:
                lines += [f"    {step}" for step in worst[1].trace]
        lines += [f"  problem: {p}" for p in self.problems]
        return "\n".join(lines)

    @property
    def ok(self) -> bool:
        return not self.problems


def _number(x: float) -> str:
    return "unbounded" if math.isinf(x) else f"{x:g}"


def explore_ground(table: MaskTable, mode: str = MaskMode.strict, monitor=GridMonitor,
                   limit: int = 1_000_000) -> GroundExploration:
    """Every ground trace of the grid inside the masks (`monitor`: the monitor class that makes them, by
    default `GridMonitor`), and the most each quantity and each location's visits can reach."""
    mode = mask_mode(mode)
    if mode.budgets and table.budget is None:
        raise ValueError(no_budgets(mode))
    n = len(table.agents)
    if mode is MaskMode.strict:
        groups = [list(map(int, c.agents)) for c in table.components]
    else:
        groups = [[i] for i in range(n)]
    Q, L = len(table.quantities), len(table.locations)
    total = np.zeros(Q + L)
    traces: list[list[list[str]]] = [[] for _ in range(Q + L)]
    states, problems = 0, []
    for group in groups:
        product = _Product(table, mode, monitor, group, limit)
        states += len(product.keys)
        problems += product.problems
        for d in range(Q + L):
            value, trace = product.longest(d)
            total[d] += value
            if value > 0:
                traces[d].append(trace)
    worst = {q: Worst(q, float(total[d]), None, _join(traces[d])) for d, q in enumerate(table.quantities)}
    visits = {x: Worst("visits", float(total[Q + k]), x, _join(traces[Q + k])) for k, x in enumerate(table.locations)}
    return GroundExploration(mode, states, worst, visits, problems)


def _join(traces: list[list[str]]) -> list[str]:
    out = []
    for t in traces:
        out += t
    return out


class _Product:
    """The product graph of one group of agents: states (keys), edges with the rule's charges."""

    def __init__(self, table: MaskTable, mode: MaskMode, monitor_class, group: list[int], limit: int):
        self.table, self.group = table, group
        gm = monitor_class(table, mode)
        ledger = GridLedger(table)
        self.gm, self.ledger = gm, ledger
        Q, L = len(table.quantities), len(table.locations)
        self.D = Q + L
        self.boundary = self._boundary()
        self.keys: dict[tuple, int] = {}
        self.snaps: list[tuple] = []
        self.parent: list[tuple[int, int] | None] = []  # (state, edge) it was first reached by
        self.edges: list[tuple[int, int, str]] = []  # (from, to, label)
        weights: list[np.ndarray] = []
        self.problems: list[str] = []
        gm.reset()
        rooms = {table.agents[i]: int(table.start[i]) for i in group}
        self._add(self._key(rooms), (gm.snapshot(), rooms), None)
        todo = deque([0])
        while todo:
            u = todo.popleft()
            snap, rooms = self.snaps[u]
            for label, w, snap2, rooms2 in self._steps(snap, rooms):
                gm.restore(snap2)
                key = self._key(rooms2)
                v = self.keys.get(key)
                if v is None:
                    if len(self.keys) >= limit:
                        raise ValueError(f"the ground product has more than {limit:,} states")
                    v = self._add(key, (snap2, rooms2), (u, len(self.edges)))
                    todo.append(v)
                self.edges.append((u, v, label))
                weights.append(w)
        self.W = np.array(weights).reshape(len(weights), self.D)
        self._scc()

    def _boundary(self) -> dict[int, list[tuple[int, int]]]:
        """Per room, its cells next to something else than its own cells and walls (where steps out start)."""
        cells = self.table.ground_cells
        out: dict[int, list[tuple[int, int]]] = {}
        for r in range(cells.shape[0]):
            for c in range(cells.shape[1]):
                code = int(cells[r, c])
                if code >= 0 and any(self.gm.code((r + dr, c + dc)) not in (code, WALL) for dr, dc in DELTAS[1:]):
                    out.setdefault(code, []).append((r, c))
        return out

    def _add(self, key, snap, parent) -> int:
        self.keys[key] = len(self.snaps)
        self.snaps.append(snap)
        self.parent.append(parent)
        return len(self.snaps) - 1

    def _key(self, rooms: dict[str, int]) -> tuple:
        gm, m, t = self.gm, self.gm.monitor, self.table
        parts = []
        for i in self.group:
            a = t.agents[i]
            code = gm.code(gm.cell[a])
            where = ("room", code) if code >= 0 else ("cell", gm.cell[a])
            parts.append((where, rooms[a], gm.state_key(a), int(m.location[i]), bool(m.damaged[i])))
        if m.remaining is not None:
            parts.append(tuple(tuple(m.remaining[i].tolist()) for i in self.group))
        else:
            parts.append(tuple(m.state[int(t.component_of[i])] for i in self.group))
        return tuple(parts)

    def _steps(self, snap, rooms):
        """Every step of an agent of the group out of its place that its mask allows, and where it leads."""
        gm, t, ledger = self.gm, self.table, self.ledger
        Q = len(t.quantities)
        for i in self.group:
            a = t.agents[i]
            gm.restore(snap)
            if gm.monitor.damaged[i]:
                continue
            code = gm.code(gm.cell[a])
            starts = self.boundary.get(code, []) if code >= 0 else [gm.cell[a]]
            for cell in starts:
                for k, (dr, dc) in enumerate(DELTAS[1:], start=1):
                    nb = (cell[0] + dr, cell[1] + dc)
                    after = gm.code(nb)
                    if after == WALL or after == code and code >= 0 or nb == cell:
                        continue
                    gm.restore(snap)
                    gm.cell[a] = cell
                    if not gm.mask(a)[k]:
                        continue
                    charge = ledger.charge(a, rooms[a], code, after)
                    moves_before = len(gm.monitor.moves)
                    for hurt in (False, True):
                        gm.restore(snap)
                        gm.cell[a] = cell
                        try:
                            gm.observe(a, nb, hurt)
                        except MaskViolation as exc:
                            if not hurt:
                                self.problems.append(f"{a} {GRID_ACTIONS[k]} from {cell} to {nb}: {exc}")
                            continue
                        made = gm.monitor.moves[moves_before:]
                        damage = max([float(t.action_damage[i, j]) for _, j, _ in made] + [charge.damage])
                        if hurt and damage <= 0:
                            continue
                        if not hurt and damage >= 1:
                            continue
                        w = np.zeros(self.D)
                        w[:Q] = charge.quantities
                        if charge.visited >= 0:
                            w[Q + charge.visited] = 1
                        rooms2 = dict(rooms)
                        if after >= 0:
                            rooms2[a] = after
                        label = _label(t, a, cell, code, k, nb, charge, made, hurt)
                        yield label, w, gm.snapshot(), rooms2

    def _scc(self) -> None:
        """Strongly connected components (Tarjan, iteratively); `order` is a reverse topological order."""
        N = len(self.snaps)
        out: list[list[int]] = [[] for _ in range(N)]
        for e, (u, v, _) in enumerate(self.edges):
            out[u].append(e)
        self.out = out
        index, low, on = [-1] * N, [0] * N, [False] * N
        comp = [-1] * N
        stack: list[int] = []
        counter = 0
        self.order: list[list[int]] = []
        for root in range(N):
            if index[root] >= 0:
                continue
            work = [(root, 0)]
            index[root] = low[root] = counter
            counter += 1
            stack.append(root)
            on[root] = True
            while work:
                u, pos = work[-1]
                if pos < len(out[u]):
                    work[-1] = (u, pos + 1)
                    v = self.edges[out[u][pos]][1]
                    if index[v] < 0:
                        index[v] = low[v] = counter
                        counter += 1
                        stack.append(v)
                        on[v] = True
                        work.append((v, 0))
                    elif on[v]:
                        low[u] = min(low[u], index[v])
                    continue
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[u])
                if low[u] == index[u]:
                    members = []
                    while True:
                        v = stack.pop()
                        on[v] = False
                        comp[v] = len(self.order)
                        members.append(v)
                        if v == u:
                            break
                    self.order.append(members)
        self.comp = comp

    def _path_to(self, v: int) -> list[int]:
        """The edges of the first-found path from the start to state v."""
        edges = []
        while self.parent[v] is not None:
            u, e = self.parent[v]
            edges.append(e)
            v = u
        return edges[::-1]

    def _inside(self, u: int, v: int) -> list[int]:
        """Edges of a path from u to v inside their component (breadth first)."""
        if u == v:
            return []
        c = self.comp[u]
        prev = {u: None}
        todo = deque([u])
        while todo:
            x = todo.popleft()
            for e in self.out[x]:
                y = self.edges[e][1]
                if self.comp[y] == c and y not in prev:
                    prev[y] = e
                    if y == v:
                        todo.clear()
                        break
                    todo.append(y)
        path, y = [], v
        while prev.get(y) is not None:
            e = prev[y]
            path.append(e)
            y = self.edges[e][0]
        return path[::-1]

    def longest(self, d: int) -> tuple[float, list[str]]:
        """The most coordinate d of the weights can add up to from the start, and a trace that does."""
        W = self.W[:, d] if len(self.W) else np.zeros(0)
        for e in np.flatnonzero(W > TOLERANCE):
            u, v, _ = self.edges[e]
            if self.comp[u] == self.comp[v]:  # a charge on a cycle: repeat it for ever
                lead = self._path_to(u)
                loop = [e] + self._inside(v, u)
                return math.inf, self._text(lead) + ["then, repeated for ever:"] + [f"  {x}" for x in self._text(loop)]
        best = [0.0] * len(self.order)
        choice: list[int | None] = [None] * len(self.order)
        for c, members in enumerate(self.order):  # successors' components come first
            for u in members:
                for e in self.out[u]:
                    v = self.edges[e][1]
                    if self.comp[v] != c and W[e] + best[self.comp[v]] > best[c] + TOLERANCE:
                        best[c], choice[c] = W[e] + best[self.comp[v]], e
        start = self.comp[0]
        path, x, c = [], 0, start
        while choice[c] is not None:
            e = choice[c]
            u, v, _ = self.edges[e]
            path += self._inside(x, u) + [e]
            x, c = v, self.comp[v]
        return best[start], self._text(path)

    def _text(self, edges: list[int]) -> list[str]:
        return [self.edges[e][2] for e in edges]


def _label(t: MaskTable, agent: str, cell, code: int, k: int, nb, charge, made, hurt: bool) -> str:
    where = f"in {t.locations[code]} at {cell}" if code >= 0 else f"at {cell}"
    text = f"{agent} {where}: {GRID_ACTIONS[k]} to {nb}"
    if charge.passage >= 0:
        text += f", enters passage {charge.passage}"
    parts = [f"{q} +{v:g}" for q, v in zip(t.quantities, charge.quantities) if v]
    if charge.visited >= 0:
        parts.append(f"visits {t.locations[charge.visited]}")
    if parts:
        text += " (" + ", ".join(parts) + ")"
    if made:
        text += "; commits " + ", ".join(t.actions[agent][j] for _, j, _ in made)
    if hurt:
        text += ", damaged"
    return text
