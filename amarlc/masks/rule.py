"""The refinement rule as a simulator applies it: what a ground trace costs, accounted without the masks.

docs/masks.md, "Ground level": a passage's attributes (its route's costs, risk and damage) are incurred when
an agent enters it from a room; a room is visited when an agent enters it from another room. A simulator
that charges so (as one of unstable ground would: risk on stepping onto the door) charges what these
ledgers charge; `ground_test` and `explore_ground` check that, inside the masks, no ledger goes beyond what
the masks' abstract trace accumulates, and hence beyond a bound the masks keep.

The ledgers know the map and the routes (a passage's attributes are its routes'), not the masks: where an
agent may enter a passage towards several rooms, the most of each quantity over those routes is charged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from amarlc.masks.table import MaskTable

WALL = -1


@dataclass
class Charge:
    """What one step of one agent incurred: each quantity (the table's order), a damage draw's probability
    (0: none), the passage entered (-1: none) and the room visited (-1: none)."""

    quantities: np.ndarray
    damage: float = 0.0
    passage: int = -1
    visited: int = -1

    @property
    def any(self) -> bool:
        return bool(self.quantities.any()) or self.damage > 0 or self.visited >= 0


class GridLedger:
    """One episode's charges on the grid, by the rule, per agent's cells (`step(agent, cell)` after every step)."""

    def __init__(self, table: MaskTable):
        if table.ground_cells is None:
            raise ValueError("this mask table has no grid (its domain's routes do not come from a map)")
        self.table = table
        self.cells = table.ground_cells
        Q = len(table.quantities)
        # (agent, room, passage) -> the most of each quantity, and of damage, over the routes from the room
        # through the passage; (agent, passage) -> the same over every route through it
        self.through: dict[tuple[int, int, int], tuple[np.ndarray, float]] = {}
        self.any_route: dict[tuple[int, int], tuple[np.ndarray, float]] = {}
        for i in range(len(table.agents)):
            for j in range(1, table.action_count[i]):
                p = int(table.action_passage[i, j])
                if p < 0:
                    continue
                for key, book in (((i, int(table.action_source[i, j]), p), self.through), ((i, p), self.any_route)):
                    q, d = book.get(key, (np.zeros(Q), 0.0))
                    book[key] = (np.maximum(q, table.action_quantity[i, j]), max(d, float(table.action_damage[i, j])))
        starts = ((table.document or {}).get("ground") or {}).get("starts", {})
        self.reset({a: tuple(c) for a, c in starts.items()})

    def code(self, cell) -> int:
        r, c = cell
        if not (0 <= r < self.cells.shape[0] and 0 <= c < self.cells.shape[1]):
            return WALL
        return int(self.cells[r, c])

    def reset(self, cells: dict[str, tuple[int, int]]) -> None:
        self.cell = {a: tuple(int(x) for x in c) for a, c in cells.items()}
        self.room = {a: self.code(c) for a, c in self.cell.items()}  # the room each agent was last in
        self.totals = np.zeros(len(self.table.quantities))
        self.visits = np.zeros(len(self.table.locations), dtype=int)
        self.draws = 0  # damage draws (entries into a passage with a damage probability)

    def charge(self, agent: str, room: int, before: int, after: int) -> Charge:
        """What stepping from a cell of code `before` onto one of code `after` incurs, the agent having been last
        in `room` (pure: nothing is recorded)."""
        i = self.table.agent_index(agent)
        out = Charge(np.zeros(len(self.table.quantities)))
        if after <= -2 and after != before:
            p = -2 - after
            q, d = self.through.get((i, room, p)) or self.any_route.get((i, p)) or (out.quantities, 0.0)
            out.quantities, out.damage, out.passage = q.copy(), d, p
        elif after >= 0 and after != room:
            out.visited = after
        return out

    def step(self, agent: str, cell) -> Charge:
        cell = tuple(int(x) for x in cell)
        after = self.code(cell)
        got = self.charge(agent, self.room[agent], self.code(self.cell[agent]), after)
        self.totals += got.quantities
        self.draws += got.damage > 0
        if got.visited >= 0:
            self.visits[got.visited] += 1
        if after >= 0:
            self.room[agent] = after
        self.cell[agent] = cell
        return got


class AbstractLedger:
    """One episode's charges at the abstract level: a change of location is the move of the action taken (or,
    when it does not lead there, the one route between the two locations)."""

    def __init__(self, table: MaskTable):
        self.table = table

    def reset(self, locations: dict[str, str]) -> None:
        self.location = dict(locations)
        self.totals = np.zeros(len(self.table.quantities))
        self.visits = np.zeros(len(self.table.locations), dtype=int)
        self.draws = 0

    def step(self, agent: str, location: str, action: int | str | None = None) -> Charge:
        t = self.table
        out = Charge(np.zeros(len(t.quantities)))
        here = self.location[agent]
        if location == here:
            return out
        i = t.agent_index(agent)
        j = None
        if action is not None:
            j = t.action_index(agent, action)
            leads = j and (t.locations[t.action_source[i, j]], t.locations[t.action_target[i, j]]) == (here, location)
            if not leads:
                j = None
        if j is None:
            hits = t.routes(agent, here, location)
            j = max(hits, key=lambda x: tuple(t.action_quantity[i, x])) if hits else None
        if j is not None:
            out.quantities, out.damage = t.action_quantity[i, j].copy(), float(t.action_damage[i, j])
        out.visited = t.locations.index(location)
        self.totals += out.quantities
        self.draws += out.damage > 0
        self.visits[out.visited] += 1
        self.location[agent] = location
        return out
